#include "common/detection/needle_geometry.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

#include "common/volume/surface_peak.h"

namespace octcal::detection {

// Top surface of every A-scan of the needle's footprint, to a fraction of a sample.
std::vector<SurfaceSample> NeedleSurface(const Volume& volume, const Segmentation& seg, int needle,
                                         const std::optional<FanModel>& fan) {
  const VolumeGeometry& g = volume.geometry();
  // The topmost needle pixel of every A-scan, in (i, j) order. Every pipeline lists the pixels
  // in (j, i, k) order, so an A-scan's needle pixels are consecutive and its first is its topmost.
  std::vector<std::array<int, 3>> top;  // (i, j, k)
  int last_i = -1, last_j = -1;
  for (std::size_t n = 0; n < seg.pixels.size(); ++n) {
    if (seg.pixel_cluster[n] != needle) continue;
    const ForegroundPixel& p = seg.pixels[n];
    if (p.i == last_i && p.j == last_j) continue;
    top.push_back({p.i, p.j, p.k});
    last_i = p.i;
    last_j = p.j;
  }
  std::sort(top.begin(), top.end());
  std::vector<SurfaceSample> out;
  out.reserve(top.size());
  for (const auto& [i, j, k_top] : top) {
    const std::uint8_t* a = volume.data<std::uint8_t>() + volume.Offset(i, j, 0);
    const double threshold = seg.bscan_threshold[static_cast<std::size_t>(j)];
    // The filtered mask may sit a sample off the raw threshold crossing.
    int k = std::max(1, k_top - 3);
    while (k < std::min(g.nz - 1, k_top + 4) && (a[k] <= threshold || seg.artifact_row[static_cast<std::size_t>(k)]))
      ++k;
    const std::optional<double> depth = SurfacePeakDepth(a, g.nz, k);
    if (!depth) continue;
    SurfaceSample s{i, j, g.RawPoint_mm(i, j, *depth), Eigen::Vector3d::Zero()};
    s.p = fan ? fan->Correct(s.p_raw) : s.p_raw;
    out.push_back(s);
  }
  return out;
}

// Principal direction and centroid of points.
void FitLine(const std::vector<Eigen::Vector3d>& points, Eigen::Vector3d* centroid, Eigen::Vector3d* direction,
             double* rms) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p;
  c /= static_cast<double>(points.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const auto& p : points) scatter += (p - c) * (p - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(scatter);
  *centroid = c;
  *direction = eig.eigenvectors().col(2);
  double sum = 0.0;
  for (const auto& p : points) {
    const Eigen::Vector3d d = p - c;
    sum += (d - d.dot(*direction) * *direction).squaredNorm();
  }
  *rms = std::sqrt(sum / static_cast<double>(points.size()));
}

Eigen::Vector3d DirectionVector(InsertionDirection d) {
  switch (d) {
    case InsertionDirection::kPlusX:
      return Eigen::Vector3d::UnitX();
    case InsertionDirection::kMinusX:
      return -Eigen::Vector3d::UnitX();
    case InsertionDirection::kPlusY:
      return Eigen::Vector3d::UnitY();
    case InsertionDirection::kMinusY:
      return -Eigen::Vector3d::UnitY();
  }
  return Eigen::Vector3d::UnitY();
}

// Distance of a raw point to the nearest face of the scanned box (lateral or depth).
double EdgeDistance(const VolumeGeometry& g, const Eigen::Vector3d& p_raw) {
  const Eigen::Vector3d e = g.Extent_mm();
  return std::min({p_raw.x(), e.x() - p_raw.x(), p_raw.y(), e.y() - p_raw.y(), p_raw.z(), e.z() - p_raw.z()});
}

// Turns `axis` (a fitted needle direction, corrected mm) to point at the tip: the end of the
// needle that does not reach the field's edge, or, when both ends are inside, the end the
// insertion direction names. `points` are the needle's points the axis was fitted to. Returns
// false with r's status set when the tip cannot be told (needle too steep, crossing the field,
// ambiguous).
bool OrientTowardsTip(const VolumeGeometry& g, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                      const std::optional<FanModel>& fan, const std::vector<Eigen::Vector3d>& points,
                      Eigen::Vector3d* axis, NeedleDetection* r) {
  Eigen::Vector2d axis_xy(axis->x(), axis->y());
  if (axis_xy.norm() < 0.5) {
    r->status = DetectionStatus::kTooSteep;
    r->message = "the needle points within 60° of the beam; its tip cannot be told from its footprint";
    return false;
  }
  axis_xy.normalize();
  auto s_of = [&](const Eigen::Vector3d& p) { return Eigen::Vector2d(p.x(), p.y()).dot(axis_xy); };
  double s_min = std::numeric_limits<double>::infinity(), s_max = -s_min;
  for (const auto& p : points) {
    s_min = std::min(s_min, s_of(p));
    s_max = std::max(s_max, s_of(p));
  }
  // An end reaches the edge if the needle's voxels touch a face of the scanned box there.
  bool min_end_at_edge = false, max_end_at_edge = false;
  for (std::size_t n = 0; n < seg.pixels.size(); ++n) {
    if (seg.pixel_cluster[n] != needle) continue;
    const ForegroundPixel& q = seg.pixels[n];
    const Eigen::Vector3d raw = g.RawPoint_mm(q.i, q.j, q.k);
    if (EdgeDistance(g, raw) > o.edge_margin_mm) continue;
    const double sp = s_of(fan ? fan->Correct(raw) : raw);
    (sp - s_min < s_max - sp ? min_end_at_edge : max_end_at_edge) = true;
  }
  bool flip = false;
  if (min_end_at_edge && max_end_at_edge) {
    r->status = DetectionStatus::kTipOutOfView;
    r->message = "the needle crosses the field from edge to edge";
    return false;
  } else if (max_end_at_edge) {
    flip = true;
  } else if (!min_end_at_edge) {
    if (!o.insertion_direction) {
      r->status = DetectionStatus::kTipAmbiguous;
      r->message = "both needle ends are inside the field; give the insertion direction";
      return false;
    }
    const Eigen::Vector3d d = DirectionVector(*o.insertion_direction);
    flip = Eigen::Vector2d(d.x(), d.y()).dot(axis_xy) < 0.0;
  }
  if (flip) *axis = -*axis;
  return true;
}

// The lateral axis closest to the needle's en-face direction.
InsertionDirection NearestInsertionDirection(const Eigen::Vector3d& axis) {
  return std::abs(axis.x()) > std::abs(axis.y())
             ? (axis.x() > 0 ? InsertionDirection::kPlusX : InsertionDirection::kMinusX)
             : (axis.y() > 0 ? InsertionDirection::kPlusY : InsertionDirection::kMinusY);
}

}  // namespace octcal::detection
