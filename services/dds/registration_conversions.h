#pragma once

/// @file
/// Robot states and registrations ↔ samples (see conversions.h for the rest).

#include "common/registration/registration.h"
#include "octcal.h"

namespace octcal::dds {

/// Robot state → the robot side of a pair (tool point, or flange position and rotation).
void FillRobotSide(const msg::RobotState& state, PointPair* pair);

msg::HandEyeCalibration ToMsg(const RegistrationSummary& summary, bool complete, const msg::SampleHeader& header);

}  // namespace octcal::dds
