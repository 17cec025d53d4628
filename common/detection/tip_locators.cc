#include "common/detection/tip_locators.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/QR>

#include "common/detection/footprint_fit.h"
#include "common/detection/needle_geometry.h"

namespace octcal::detection {
namespace {

// The needle's voxels for the end method: its cluster's pixels grown, 26-connected, over the raw
// voxels above their B-scan's threshold (outside artefact rows). The median filter erodes
// structures under its kernel's width, and at coarse lateral spacings (47 µm on the real data)
// the tip's last A-scans are that thin. Empty if the growth runs into more than
// `max_growth` × the cluster's pixels (the needle then touches something).
std::vector<std::array<int, 3>> GrownNeedleVoxels(const Volume& volume, const Segmentation& seg, int needle,
                                                  double max_growth) {
  const VolumeGeometry& g = volume.geometry();
  const std::uint8_t* data = volume.data<std::uint8_t>();
  std::vector<bool> seen(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny) *
                         static_cast<std::size_t>(g.nz));
  std::vector<std::array<int, 3>> voxels;
  for (std::size_t n = 0; n < seg.pixels.size(); ++n) {
    if (seg.pixel_cluster[n] != needle) continue;
    const ForegroundPixel& q = seg.pixels[n];
    seen[volume.Offset(q.i, q.j, q.k)] = true;
    voxels.push_back({q.i, q.j, q.k});
  }
  const std::size_t limit = static_cast<std::size_t>(max_growth * static_cast<double>(voxels.size()));
  for (std::size_t head = 0; head < voxels.size(); ++head) {
    const auto [i0, j0, k0] = voxels[head];
    for (int dj = -1; dj <= 1; ++dj) {
      for (int di = -1; di <= 1; ++di) {
        for (int dk = -1; dk <= 1; ++dk) {
          const int i = i0 + di, j = j0 + dj, k = k0 + dk;
          if (i < 0 || j < 0 || k < 0 || i >= g.nx || j >= g.ny || k >= g.nz) continue;
          const std::size_t offset = volume.Offset(i, j, k);
          if (seen[offset]) continue;
          seen[offset] = true;
          if (seg.artifact_row[static_cast<std::size_t>(k)] ||
              data[offset] <= seg.bscan_threshold[static_cast<std::size_t>(j)]) {
            continue;
          }
          voxels.push_back({i, j, k});
        }
      }
    }
    if (voxels.size() > limit) return {};
  }
  return voxels;
}

}  // namespace

void LocateTipPaper(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                    const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  const InsertionDirection d = *o.insertion_direction;
  const bool along_y = d == InsertionDirection::kPlusY || d == InsertionDirection::kMinusY;
  const bool positive = d == InsertionDirection::kPlusY || d == InsertionDirection::kPlusX;
  // The needle's first B-scan (slice) for the insertion direction, on the voxel grid.
  int best_slice = positive ? std::numeric_limits<int>::min() : std::numeric_limits<int>::max();
  auto slice_of = [&](const GridPoint& q) {
    return static_cast<int>(std::lround(along_y ? q.y / g.dy_mm : q.x / g.dx_mm));
  };
  for (std::size_t n = 0; n < seg.grid.size(); ++n) {
    if (seg.grid_cluster[n] != needle) continue;
    const int s = slice_of(seg.grid[n]);
    best_slice = positive ? std::max(best_slice, s) : std::min(best_slice, s);
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (std::size_t n = 0; n < seg.grid.size(); ++n) {
    if (seg.grid_cluster[n] != needle || slice_of(seg.grid[n]) != best_slice) continue;
    const GridPoint& q = seg.grid[n];
    sum += Eigen::Vector3d(q.x, q.y, q.z);
    ++count;
  }
  r->tip_raw_mm = sum / std::max(1, count);
  r->tip_mm = fan ? fan->Correct(r->tip_raw_mm) : r->tip_raw_mm;
  r->insertion_direction = d;
  r->edge_distance_mm = EdgeDistance(g, r->tip_raw_mm);
  const int last = along_y ? g.ny - 1 : g.nx - 1;
  if ((positive && best_slice >= last) || (!positive && best_slice <= 0)) {
    r->status = DetectionStatus::kTipOutOfView;
    r->message = "the needle reaches the field's edge in the insertion direction";
    return;
  }
  r->status = DetectionStatus::kOk;
}

void LocateTipAxis(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                   const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  const std::vector<SurfaceSample> surface = NeedleSurface(volume, seg, needle, fan);
  r->footprint_a_scans = static_cast<int>(surface.size());
  if (surface.size() < 20) {
    r->status = DetectionStatus::kNoNeedle;
    r->message = "the needle's surface was found in only " + std::to_string(surface.size()) + " A-scans";
    return;
  }
  std::vector<Eigen::Vector3d> points;
  for (const SurfaceSample& s : surface) points.push_back(s.p);
  Eigen::Vector3d centroid, axis;
  double rms = 0.0;
  FitLine(points, &centroid, &axis, &rms);
  r->axis_rms_residual_mm = rms;
  if (!OrientTowardsTip(g, seg, needle, o, fan, points, &axis, r)) return;
  const Eigen::Vector2d axis_xy = Eigen::Vector2d(axis.x(), axis.y()).normalized();
  auto s_of = [&](const Eigen::Vector3d& p) { return Eigen::Vector2d(p.x(), p.y()).dot(axis_xy); };
  double s_max = -std::numeric_limits<double>::infinity();
  for (const auto& p : points) s_max = std::max(s_max, s_of(p));
  const Eigen::Vector2d across(-axis_xy.y(), axis_xy.x());
  auto v_of = [&](const Eigen::Vector3d& p) { return Eigen::Vector2d(p.x(), p.y()).dot(across); };

  // The window near the tip: every A-scan within taper_fit_length behind the distal end and a
  // little beyond it, in or out of the footprint, at the tip region's mean depth.
  double z_ref = 0.0, v_lo = std::numeric_limits<double>::infinity(), v_hi = -v_lo;
  int n_ref = 0;
  std::set<std::pair<int, int>> footprint;
  for (const SurfaceSample& s : surface) {
    footprint.insert({s.i, s.j});
    if (s_of(s.p) < s_max - o.taper_fit_length_mm) continue;
    z_ref += s.p_raw.z();
    ++n_ref;
    v_lo = std::min(v_lo, v_of(s.p));
    v_hi = std::max(v_hi, v_of(s.p));
  }
  z_ref /= std::max(1, n_ref);
  const double spacing = std::max(g.dx_mm, g.dy_mm);
  // The window is the rectangle s ∈ [s_max − L, s_max + 3h], v ∈ [v_lo − 3h, v_hi + 3h] of
  // corrected mm: only the raw A-scans in the bounding box of its corners (mapped back through
  // the model at the window's depth, with two A-scans of margin for the model's curvature,
  // < 1 µm over a window) need the test.
  const double z_window =
      fan ? fan->Correct(g.RawPoint_mm(0.5 * (g.nx - 1), 0.5 * (g.ny - 1), z_ref / g.dz_mm)).z() : z_ref;
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const double sc : {s_max - o.taper_fit_length_mm, s_max + 3.0 * spacing}) {
    for (const double vc : {v_lo - 3.0 * spacing, v_hi + 3.0 * spacing}) {
      const Eigen::Vector2d xy = sc * axis_xy + vc * across;
      const Eigen::Vector3d corner(xy.x(), xy.y(), z_window);
      const Eigen::Vector3d raw = fan ? fan->Distort(corner) : corner;
      const Eigen::Vector2d ij(raw.x() / g.dx_mm, raw.y() / g.dy_mm);
      lo = lo.cwiseMin(ij);
      hi = hi.cwiseMax(ij);
    }
  }
  const int i_lo = std::max(0, static_cast<int>(std::floor(lo.x())) - 2),
            i_hi = std::min(g.nx - 1, static_cast<int>(std::ceil(hi.x())) + 2);
  const int j_lo = std::max(0, static_cast<int>(std::floor(lo.y())) - 2),
            j_hi = std::min(g.ny - 1, static_cast<int>(std::ceil(hi.y())) + 2);
  std::vector<WindowSample> window;
  for (int j = j_lo; j <= j_hi; ++j) {
    for (int i = i_lo; i <= i_hi; ++i) {
      const Eigen::Vector3d raw = g.RawPoint_mm(i, j, z_ref / g.dz_mm);
      const Eigen::Vector3d p = fan ? fan->Correct(raw) : raw;
      const double sp = s_of(p), vp = v_of(p);
      if (sp < s_max - o.taper_fit_length_mm || sp > s_max + 3.0 * spacing) continue;
      if (vp < v_lo - 3.0 * spacing || vp > v_hi + 3.0 * spacing) continue;
      window.push_back({sp, vp, footprint.count({i, j}) > 0});
    }
  }
  // The A-scan spacing across the needle: the lattice's spacings projected on the en-face
  // direction across it.
  const double across_spacing = std::hypot(across.x() * g.dx_mm, across.y() * g.dy_mm);
  const FootprintFit fit = FitFootprint(window, s_max, 0.3 * std::min(g.dx_mm, g.dy_mm), o.taper_fit_length_mm,
                                        0.5 * o.needle_diameter_mm, across_spacing, o.fit_bevel_roll);
  if (!fit.ok) {
    r->status = DetectionStatus::kNoNeedle;
    r->message = "too few footprint A-scans near the needle's end to fit its shape";
    return;
  }
  r->taper_slope = fit.slope;
  r->taper_rms_residual_mm = fit.rms;
  r->bevel_roll_deg = fit.roll_rad * 180.0 / M_PI;

  // Depth at the tip: a plane z = z₀ + g_s (s − s₀) + g_v (v − v_t) through the surface points
  // of the window, evaluated at the sharp point (s₀, v_t), v_t = v_c − R sin φ: the point the
  // silhouette pins down (its closing point), where v_c and φ trade against each other (on the
  // sweep's side rolls reporting (s₀, v_c) scattered 5–48 µm across the needle, v_t 1.7–9 µm).
  std::vector<Eigen::Vector3d> local;
  for (const auto& p : points) {
    if (s_of(p) >= s_max - o.taper_fit_length_mm) local.push_back(p);
  }
  Eigen::MatrixXd A(static_cast<Eigen::Index>(local.size()), 3);
  Eigen::VectorXd z(static_cast<Eigen::Index>(local.size()));
  for (std::size_t n = 0; n < local.size(); ++n) {
    const auto row = static_cast<Eigen::Index>(n);
    A(row, 0) = 1.0;
    A(row, 1) = s_of(local[n]) - fit.s0;
    A(row, 2) = v_of(local[n]) - fit.tip_v;
    z(row) = local[n].z();
  }
  const Eigen::Vector3d plane = A.colPivHouseholderQr().solve(z);
  const Eigen::Vector2d tip_xy = fit.s0 * axis_xy + fit.tip_v * across;
  const Eigen::Vector3d tip(tip_xy.x(), tip_xy.y(), plane[0]);
  r->axis = axis;
  r->tip_mm = tip;
  r->tip_raw_mm = fan ? fan->Distort(tip) : tip;
  r->edge_distance_mm = EdgeDistance(g, r->tip_raw_mm);
  if (r->edge_distance_mm < o.edge_margin_mm) {
    r->status = DetectionStatus::kTipOutOfView;
    r->message = "the tip is within " + std::to_string(o.edge_margin_mm) + " mm of the field's edge";
    return;
  }
  // Report the insertion direction found: the lateral axis closest to the needle's.
  r->insertion_direction = NearestInsertionDirection(axis);
  r->status = DetectionStatus::kOk;
}

// Tip, method `end`: no surface or footprint model, for scanners whose needle image is not the
// simulator's clean top surface (the real hexapod data: a bright arc, a second band and 47 µm
// lateral voxels). With the needle's voxels p (corrected mm) and their principal direction a
// turned towards the tip, t = (p − p̄)·a; the reported point is the centroid of the voxels with
// t ≥ max t − L (L = end_window_mm). It is fixed on the needle as long as the needle's image is,
// so it serves the hand-eye calibration as the tip does (design.md §2); averaging a length L of
// needle rather than its last slice makes it steady to a fraction of a lateral voxel.
void LocateTipEnd(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                  const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  const std::vector<std::array<int, 3>> voxels = GrownNeedleVoxels(volume, seg, needle, o.end_max_growth);
  if (voxels.empty()) {
    r->status = DetectionStatus::kTouchesTissue;
    r->message = "the needle's voxels connect to more than end_max_growth × their number of bright voxels";
    return;
  }
  std::vector<Eigen::Vector3d> points, raw_points;
  for (const auto& [i, j, k] : voxels) {
    raw_points.push_back(g.RawPoint_mm(i, j, k));
    points.push_back(fan ? fan->Correct(raw_points.back()) : raw_points.back());
  }
  Eigen::Vector3d centroid, axis;
  double rms = 0.0;
  FitLine(points, &centroid, &axis, &rms);
  r->axis_rms_residual_mm = rms;
  if (!OrientTowardsTip(g, seg, needle, o, fan, points, &axis, r)) return;
  double t_max = -std::numeric_limits<double>::infinity();
  for (const auto& p : points) t_max = std::max(t_max, (p - centroid).dot(axis));
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  double edge = std::numeric_limits<double>::infinity();
  for (std::size_t n = 0; n < points.size(); ++n) {
    if ((points[n] - centroid).dot(axis) < t_max - o.end_window_mm) continue;
    sum += points[n];
    ++count;
    edge = std::min(edge, EdgeDistance(g, raw_points[n]));
  }
  r->axis = axis;
  r->footprint_a_scans = count;
  r->tip_mm = sum / count;
  r->tip_raw_mm = fan ? fan->Distort(r->tip_mm) : r->tip_mm;
  r->edge_distance_mm = edge;
  r->insertion_direction = NearestInsertionDirection(axis);
  if (edge < o.edge_margin_mm) {
    r->status = DetectionStatus::kTipOutOfView;
    r->message = "the needle's last " + std::to_string(o.end_window_mm) + " mm reach the field's edge";
    return;
  }
  r->status = DetectionStatus::kOk;
}

}  // namespace octcal::detection
