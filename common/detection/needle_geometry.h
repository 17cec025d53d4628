#pragma once

/// @file
/// What the tip locators and the ball share about the needle's cluster: its top surface to a
/// fraction of a sample, straight-line fits, the distance to the scanned box's faces, and which
/// end of the needle is its tip.

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "common/detection/needle_detector.h"
#include "common/detection/segmentation.h"
#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"

namespace octcal::detection {

/// A point of the needle's top surface in A-scan (i, j).
struct SurfaceSample {
  int i, j;
  Eigen::Vector3d p_raw;  ///< mm
  Eigen::Vector3d p;      ///< corrected mm (= raw without a model)
};

/// Top surface of every A-scan of the needle's footprint, to a fraction of a sample.
std::vector<SurfaceSample> NeedleSurface(const Volume& volume, const Segmentation& seg, int needle,
                                         const std::optional<FanModel>& fan);

/// Principal direction and centroid of points.
void FitLine(const std::vector<Eigen::Vector3d>& points, Eigen::Vector3d* centroid, Eigen::Vector3d* direction,
             double* rms);

/// The unit vector of an insertion direction.
Eigen::Vector3d DirectionVector(InsertionDirection d);

/// Distance of a raw point to the nearest face of the scanned box (lateral or depth).
double EdgeDistance(const VolumeGeometry& g, const Eigen::Vector3d& p_raw);

/// Turns `axis` (a fitted needle direction, corrected mm) to point at the tip: the end of the
/// needle that does not reach the field's edge, or, when both ends are inside, the end the
/// insertion direction names. `points` are the needle's points the axis was fitted to. Returns
/// false with r's status set when the tip cannot be told (needle too steep, crossing the field,
/// ambiguous).
bool OrientTowardsTip(const VolumeGeometry& g, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                      const std::optional<FanModel>& fan, const std::vector<Eigen::Vector3d>& points,
                      Eigen::Vector3d* axis, NeedleDetection* r);

/// The lateral axis closest to the needle's en-face direction.
InsertionDirection NearestInsertionDirection(const Eigen::Vector3d& axis);

}  // namespace octcal::detection
