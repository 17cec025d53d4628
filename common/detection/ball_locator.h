#pragma once

/// @file
/// The reference ball's centre (paper §IV): PCL's RANSAC sphere model with the radius prior
/// finds the ball's cap — in a cluster's voxel-grid points (method `paper`), or in its
/// sub-sample, corrected top-surface points (octcal), whose inliers within
/// `ball_cap_max_angle_deg` of the beam are then fitted by robust least squares with a free
/// radius. A sphere must lie under its cap and its inliers must cover `ball_min_cap_coverage`
/// of the A-scans over the cap, or the status is "no ball".

#include <optional>

#include "common/detection/needle_detector.h"
#include "common/detection/segmentation.h"
#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"

namespace octcal::detection {

void LocateBall(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                const std::optional<FanModel>& fan, NeedleDetection* r);

}  // namespace octcal::detection
