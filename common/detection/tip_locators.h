#pragma once

/// @file
/// The tip of the needle's cluster, by the three methods (needle_detector.h says what each
/// does): `paper` (first-slice centroid), `axis` (sub-slice, from the footprint's end) and `end`
/// (centroid of the needle's last `end_window_mm`). Each sets the tip, its quality figures and
/// the status in *r.

#include <optional>

#include "common/detection/needle_detector.h"
#include "common/detection/segmentation.h"
#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"

namespace octcal::detection {

void LocateTipPaper(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                    const std::optional<FanModel>& fan, NeedleDetection* r);
void LocateTipAxis(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                   const std::optional<FanModel>& fan, NeedleDetection* r);
void LocateTipEnd(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                  const std::optional<FanModel>& fan, NeedleDetection* r);

}  // namespace octcal::detection
