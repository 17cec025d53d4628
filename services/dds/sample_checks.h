#pragma once

/// @file
/// What a reader checks in a sample before it acts on it (issue #18: any device on the segment
/// can send anything). Each check says why a sample is refused in *why and returns false; the
/// reader logs that and drops the sample, never passes it on. Volumes are checked where they are
/// made into a Volume (dds::FromMsg, dds::ViewOf, ParseInPlace: sizes, spacings, voxel type and
/// sizes × voxel type = payload), distortion models by dds::FromMsg (FanModel::IsValid), the
/// estimator's robot states, tips and controls by dds::FromMsg in estimation_conversions.h;
/// bounded strings and sequences by the IDL types themselves (Fast DDS refuses a longer one
/// when it deserialises). docs/faults.md lists every kind with what the services do.

#include <string>

#include "octcal.h"

namespace octcal::dds {

/// The farthest a tip may lie from the OCT's origin: an OCT field is a few mm, a robot's
/// workspace under a microscope well under a metre; beyond this a coordinate is garbage.
inline constexpr double kMaxCoordinateMm = 1e4;

/// A tip observation: a run id, a known status, and for a tip found, finite tip and raw tip
/// within kMaxCoordinateMm.
bool IsValidSample(const msg::TipObservation& tip, std::string* why);

/// A hand-eye calibration: a run id; matrix, quaternion, translation and scale finite; the
/// matrix's last row (0, 0, 0, 1); a unit quaternion (to 1e-6); each scale in [1e-3, 1e3] in
/// magnitude (a mirrored axis has a negative one); the translation within kMaxCoordinateMm.
bool IsValidSample(const msg::HandEyeCalibration& calibration, std::string* why);

}  // namespace octcal::dds
