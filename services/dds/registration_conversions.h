#pragma once

/// @file
/// Registrations → calibration samples (see conversions.h for the rest).

#include "common/registration/registration.h"
#include "octcal.h"

namespace octcal::dds {

msg::HandEyeCalibration ToMsg(const RegistrationSummary& summary, bool complete, const msg::SampleHeader& header);

}  // namespace octcal::dds
