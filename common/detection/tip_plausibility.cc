#include "common/detection/tip_plausibility.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "common/detection/needle_detector.h"
#include "common/detection/needle_geometry.h"

namespace octcal {

bool TipPlausibilityOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!(max_axis_rms_diameters > 0.0)) {
    why << "plausibility max_axis_rms_diameters = " << max_axis_rms_diameters << " must be positive";
  } else if (!(min_bevel_deg > 0.0 && min_bevel_deg < max_bevel_deg && max_bevel_deg < 90.0)) {
    why << "plausibility bevel range [" << min_bevel_deg << ", " << max_bevel_deg << "]° is not within (0, 90)";
  } else if (!(max_footprint_rms > 0.0 && max_footprint_rms <= 1.0)) {
    why << "plausibility max_footprint_rms = " << max_footprint_rms << " is outside (0, 1]";
  } else if (!(look_ahead_mm > 0.0 && look_ahead_mm < 10.0)) {
    why << "plausibility look_ahead_mm = " << look_ahead_mm << " is outside (0, 10)";
  } else if (!(corridor_radii > 0.0 && corridor_radii < 10.0)) {
    why << "plausibility corridor_radii = " << corridor_radii << " is outside (0, 10)";
  } else if (!(gap_voxels >= 1.0 && gap_voxels < 20.0)) {
    why << "plausibility gap_voxels = " << gap_voxels << " is outside [1, 20)";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

namespace detection {

TipEndEvidence MeasureTipEnd(const Volume& volume, const std::vector<double>& bscan_threshold,
                             const std::vector<bool>& artifact_row, const Eigen::Vector3d& tip_raw_mm,
                             const Eigen::Vector3d& axis_raw, double needle_diameter_mm,
                             const TipPlausibilityOptions& options) {
  const VolumeGeometry& g = volume.geometry();
  if (volume.type() != VoxelType::kUint8) throw std::invalid_argument("tip plausibility: the volume must be uint8");
  if (bscan_threshold.size() != static_cast<std::size_t>(g.ny) ||
      artifact_row.size() != static_cast<std::size_t>(g.nz)) {
    throw std::invalid_argument("tip plausibility: thresholds or artefact rows do not match the volume");
  }
  const Eigen::Vector3d a = axis_raw.normalized();
  const double lateral_voxel = std::max(g.dx_mm, g.dy_mm);
  // At least one lateral voxel: a corridor thinner than the sampling would miss the needle.
  const double radius = std::max(0.5 * options.corridor_radii * needle_diameter_mm, lateral_voxel);
  const double gap = options.gap_voxels * lateral_voxel;
  const Eigen::Vector3d far = tip_raw_mm + options.look_ahead_mm * a;
  // The A-scans whose en-face position is within the radius of the segment's en-face shadow,
  // and the depth range of the corridor's bounding box.
  const Eigen::Vector3d lo = tip_raw_mm.cwiseMin(far) - Eigen::Vector3d::Constant(radius);
  const Eigen::Vector3d hi = tip_raw_mm.cwiseMax(far) + Eigen::Vector3d::Constant(radius);
  const int i0 = std::max(0, static_cast<int>(std::floor(lo.x() / g.dx_mm)));
  const int i1 = std::min(g.nx - 1, static_cast<int>(std::ceil(hi.x() / g.dx_mm)));
  const int j0 = std::max(0, static_cast<int>(std::floor(lo.y() / g.dy_mm)));
  const int j1 = std::min(g.ny - 1, static_cast<int>(std::ceil(hi.y() / g.dy_mm)));
  const int k0 = std::max(0, static_cast<int>(std::floor(lo.z() / g.dz_mm)));
  const int k1 = std::min(g.nz - 1, static_cast<int>(std::ceil(hi.z() / g.dz_mm)));
  const std::uint8_t* data = volume.data<std::uint8_t>();
  const Eigen::Vector2d a_xy(a.x(), a.y());
  const double a_xy2 = a_xy.squaredNorm();
  struct Hit {
    double t;
    bool at_face;
  };
  std::vector<Hit> hits;
  for (int j = j0; j <= j1; ++j) {
    const double threshold = bscan_threshold[static_cast<std::size_t>(j)];
    for (int i = i0; i <= i1; ++i) {
      // En-face distance from the segment's shadow: a point whose shadow is farther than the
      // radius from it is farther than the radius from the segment.
      const Eigen::Vector2d q(i * g.dx_mm - tip_raw_mm.x(), j * g.dy_mm - tip_raw_mm.y());
      const double s = a_xy2 > 1e-12 ? std::clamp(q.dot(a_xy) / a_xy2, 0.0, options.look_ahead_mm) : 0.0;
      if ((q - s * a_xy).norm() > radius) continue;
      const std::uint8_t* scan = data + volume.Offset(i, j, 0);
      for (int k = k0; k <= k1; ++k) {
        if (scan[k] <= threshold || artifact_row[static_cast<std::size_t>(k)]) continue;
        const Eigen::Vector3d d = g.RawPoint_mm(i, j, k) - tip_raw_mm;
        const double t = d.dot(a);
        if (t < 0.0 || t > options.look_ahead_mm || (d - t * a).norm() > radius) continue;
        const bool at_face = i == 0 || j == 0 || i == g.nx - 1 || j == g.ny - 1 || k == 0 || k == g.nz - 1;
        hits.push_back({t, at_face});
      }
    }
  }
  std::sort(hits.begin(), hits.end(), [](const Hit& x, const Hit& y) { return x.t < y.t; });
  TipEndEvidence e;
  e.corridor_voxels = static_cast<int>(hits.size());
  // The run from the tip: every step shorter than the gap.
  double reached = 0.0;
  for (const Hit& h : hits) {
    if (h.t - reached > gap) break;
    reached = std::max(reached, h.t);
    e.reaches_edge = e.reaches_edge || h.at_face;
  }
  e.end_distance_mm = reached;
  if (reached >= options.look_ahead_mm - gap) e.reaches_edge = true;  // runs on past the search
  return e;
}

bool BevelsDistinguishable(double k1, double k2, double radius_mm, double length_mm, double across_mm,
                           double along_mm) {
  auto half_width = [&](double k, double behind) {
    const double u = std::min(radius_mm, k * behind);
    return std::sqrt(std::max(0.0, 2.0 * radius_mm * u - u * u));
  };
  constexpr int kSteps = 1000;
  const double step = length_mm / kSteps;
  double run = 0.0;
  for (int n = 0; n <= kSteps; ++n) {
    const double behind = n * step;
    if (2.0 * std::abs(half_width(k1, behind) - half_width(k2, behind)) >= across_mm) {
      run += step;
      if (run >= along_mm) return true;
    } else {
      run = 0.0;
    }
  }
  return false;
}

double EndDistanceAllowance(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  if (o.method == TipMethod::kEnd) return o.end_window_mm;
  return std::max(o.needle_diameter_mm, 3.0 * std::max(g.dx_mm, g.dy_mm));
}

void CheckTipPlausibility(const Volume& volume, const std::vector<double>& bscan_threshold,
                          const std::vector<bool>& artifact_row, const std::optional<FanModel>& distortion,
                          const NeedleDetectorOptions& options, NeedleDetection* r) {
  const TipPlausibilityOptions& p = options.plausibility;
  if (!p.enabled || options.ball || !r->ok()) return;
  const VolumeGeometry& g = volume.geometry();
  std::ostringstream m;
  m.precision(3);
  auto refuse = [&](DetectionStatus status) {
    r->status = status;
    r->message = m.str();
  };
  // 1. Bounds.
  if (const double edge = EdgeDistance(g, r->tip_raw_mm); edge < options.edge_margin_mm) {
    m << "the tip (raw " << r->tip_raw_mm.transpose() << " mm) is " << edge << " mm from the scanned box's faces, "
      << "less than edge_margin_mm = " << options.edge_margin_mm;
    return refuse(DetectionStatus::kTipOutOfView);
  }
  if (r->axis.squaredNorm() < 0.5) return;  // the paper's method fits no axis: checks 2–4 need one
  // 2. Straightness.
  const double max_rms = p.max_axis_rms_diameters * options.needle_diameter_mm;
  if (r->axis_rms_residual_mm > max_rms) {
    m << "the needle's points lie " << r->axis_rms_residual_mm << " mm RMS about their axis, more than "
      << p.max_axis_rms_diameters << " needle diameter(s) (" << max_rms << " mm): not one straight needle";
    return refuse(DetectionStatus::kTipImplausible);
  }
  // 3. Footprint.
  if (options.method == TipMethod::kAxis) {
    const double bevel_deg = std::atan(r->taper_slope) * 180.0 / M_PI;
    const double bound_deg = std::clamp(bevel_deg, p.min_bevel_deg, p.max_bevel_deg);
    // The A-scan spacings along and across the needle's en-face direction.
    const Eigen::Vector2d a_xy = Eigen::Vector2d(r->axis.x(), r->axis.y()).normalized();
    const double along = std::hypot(a_xy.x() * g.dx_mm, a_xy.y() * g.dy_mm);
    const double across = std::hypot(a_xy.y() * g.dx_mm, a_xy.x() * g.dy_mm);
    if (bound_deg != bevel_deg &&
        BevelsDistinguishable(r->taper_slope, std::tan(bound_deg * M_PI / 180.0), 0.5 * options.needle_diameter_mm,
                              options.taper_fit_length_mm, across, along)) {
      m << "the footprint narrows to the tip like a " << bevel_deg << "° bevel, outside the " << p.min_bevel_deg << "–"
        << p.max_bevel_deg << "° a needle's bevel has (and told apart from a " << bound_deg
        << "° one at this sampling): the end found is not a needle's tip";
      return refuse(DetectionStatus::kTipImplausible);
    }
    if (r->taper_rms_residual_mm > p.max_footprint_rms) {
      m << "the footprint's silhouette fits its A-scans with a label RMS of " << r->taper_rms_residual_mm
        << ", more than " << p.max_footprint_rms << ": the end found does not look like a bevelled tube";
      return refuse(DetectionStatus::kTipImplausible);
    }
  }
  // 4. The end, for `end` only: the other methods model the tip's shape (the footprint's checks
  // above), and under the paper's σ 40 speckle the corridor's bright voxels bridge every gap.
  if (options.method != TipMethod::kEnd) return;
  // The axis in raw coordinates: the fan model bends lines by < 1 µm over a corridor's length.
  const Eigen::Vector3d axis_raw =
      distortion ? Eigen::Vector3d(distortion->Distort(r->tip_mm + 0.1 * r->axis) - r->tip_raw_mm) : r->axis;
  const TipEndEvidence e =
      MeasureTipEnd(volume, bscan_threshold, artifact_row, r->tip_raw_mm, axis_raw, options.needle_diameter_mm, p);
  r->end_distance_mm = e.end_distance_mm;
  const double allowance = EndDistanceAllowance(options, g);
  if (e.end_distance_mm <= allowance) return;
  if (e.reaches_edge) {
    m << "the needle's image runs on along its axis from the tip to the field's edge (" << e.end_distance_mm
      << " mm): its end is not in view";
    return refuse(DetectionStatus::kTipOutOfView);
  }
  {
    m << "bright structure continues " << e.end_distance_mm << " mm along the needle's axis beyond the tip, where the "
      << ToString(options.method) << " method allows " << allowance
      << " mm: the needle's image has a gap or something touches it in line";
    return refuse(DetectionStatus::kTipNotAtNeedleEnd);
  }
}

}  // namespace detection
}  // namespace octcal
