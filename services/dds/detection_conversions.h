#pragma once

/// @file
/// Needle detections → tip observations (see conversions.h for the rest).

#include <cstdint>

#include "common/detection/needle_detector.h"
#include "octcal.h"

namespace octcal::dds {

/// The raw observation of a detection (tip_mm = tip_raw_mm, not yet corrected).
/// `volume_time_ns`: the source time of the volume the detection ran on.
msg::TipObservation ToMsg(const NeedleDetection& detection, bool ball, bool fitted_with_model,
                          std::uint64_t volume_time_ns, const msg::SampleHeader& header);

}  // namespace octcal::dds
