#pragma once

/// @file
/// The outcome of detecting the needle in one volume, apart from the detector so that what
/// carries it (DDS samples, the estimator, files) needs no detector.

#include <ostream>
#include <string>

#include "common/base/enum_names.h"

namespace octcal {

/// A detection's outcome: a tip (kOk), or why there is none. A failed or doubtful detection
/// is one of these, never a point.
enum class DetectionStatus {
  kOk,
  kNoNeedle,           ///< No cluster with enough needle votes (or too little of its surface).
  kTwoNeedles,         ///< A second cluster rivals the needle's votes.
  kTouchesTissue,      ///< The needle's cluster has merged with other structures.
  kTipOutOfView,       ///< The tip is at (or beyond) the field's edge.
  kTipAmbiguous,       ///< Both ends inside the field and no insertion direction given.
  kTooSteep,           ///< The needle points within 60° of the beam.
  kNoBall,             ///< No sphere of the ball's radius under a visible cap.
  kBadVolume,          ///< A volume the detector cannot read (services: not uint8, bad sizes).
  kVolumeOverwritten,  ///< Services: the shared slot was reused while the volume was read.
  kTipNotAtNeedleEnd,  ///< The needle's image runs on beyond the tip found (tip_plausibility.h).
  kTipImplausible,     ///< The tip's needle is not a straight bevelled tube (tip_plausibility.h).
};
inline constexpr EnumNames<DetectionStatus, 12> kDetectionStatusNames{{
    {DetectionStatus::kOk, "ok"},
    {DetectionStatus::kNoNeedle, "no needle"},
    {DetectionStatus::kTwoNeedles, "two needle-like clusters"},
    {DetectionStatus::kTouchesTissue, "needle touches tissue"},
    {DetectionStatus::kTipOutOfView, "tip out of view"},
    {DetectionStatus::kTipAmbiguous, "tip ambiguous"},
    {DetectionStatus::kTooSteep, "needle too steep"},
    {DetectionStatus::kNoBall, "no ball"},
    {DetectionStatus::kBadVolume, "bad volume"},
    {DetectionStatus::kVolumeOverwritten, "volume overwritten"},
    {DetectionStatus::kTipNotAtNeedleEnd, "tip not at the needle's end"},
    {DetectionStatus::kTipImplausible, "tip implausible"},
}};
inline std::string ToString(DetectionStatus status) { return NameOf(kDetectionStatusNames, status); }
inline std::ostream& operator<<(std::ostream& out, DetectionStatus status) { return out << ToString(status); }

}  // namespace octcal
