#include "common/detection/needle_detector.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "common/detection/ball_locator.h"
#include "common/detection/grown_segmentation.h"
#include "common/detection/lattice_clusters.h"
#include "common/detection/pcl_clusters.h"
#include "common/detection/segmentation.h"
#include "common/detection/tip_locators.h"
#include "common/detection/tip_plausibility.h"

namespace octcal {

bool NeedleDetectorOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  if (method == TipMethod::kPaper && !ball && !insertion_direction) {
    why << "the paper's tip method needs the insertion direction (+x, -x, +y or -y)";
  } else if (!(needle_diameter_mm > 0.0 && needle_diameter_mm < 5.0)) {
    why << "needle_diameter_mm = " << needle_diameter_mm << " is outside (0, 5)";
  } else if (!(threshold_k >= 0.0 && threshold_k < 20.0)) {
    why << "threshold_k = " << threshold_k << " is outside [0, 20)";
  } else if (median_kernel_px < 1 || median_kernel_px % 2 == 0 || median_kernel_px > 15 || gaussian_kernel_px < 1 ||
             gaussian_kernel_px % 2 == 0 || gaussian_kernel_px > 15) {
    why << "filter kernels must be odd sizes in [1, 15] px";
  } else if (!(voxel_leaf_mm > 0.0 && voxel_leaf_mm < 0.5)) {
    why << "voxel_leaf_mm = " << voxel_leaf_mm << " is outside (0, 0.5)";
  } else if (!(cluster_tolerance_mm >= 0.0 && cluster_tolerance_mm < 1.0)) {
    why << "cluster_tolerance_mm = " << cluster_tolerance_mm << " is outside [0, 1) (0 = automatic)";
  } else if (!(taper_fit_length_mm > 0.0)) {
    why << "taper_fit_length_mm must be positive";
  } else if (!(end_window_mm > 0.0 && end_window_mm < 5.0)) {
    why << "end_window_mm = " << end_window_mm << " is outside (0, 5)";
  } else if (!(end_max_growth >= 1.0)) {
    why << "end_max_growth = " << end_max_growth << " must be ≥ 1";
  } else if (!(artifact_row_fraction >= 0.0 && artifact_row_fraction <= 1.0)) {
    why << "artifact_row_fraction must be in [0, 1]";
  } else if (!(ball_radius_mm > 0.0 && ball_radius_tolerance_mm >= 0.0)) {
    why << "ball radius must be positive";
  } else if (threads < 1 || threads > 256) {
    why << "threads = " << threads << " is outside [1, 256]";
  } else if (min_run_points < 5) {
    why << "min_run_points must be ≥ 5 (an ellipse needs five points)";
  } else if (std::string detail; !plausibility.IsValid(&detail)) {
    why << detail;
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

namespace {

using detection::Clock;
using detection::Seconds;

// The quality figures of the segmentation and the clusters, for reports and overlays.
void ReportSegmentation(const detection::Segmentation& seg, NeedleDetection* r) {
  r->artifact_rows = static_cast<int>(std::count(seg.artifact_row.begin(), seg.artifact_row.end(), true));
  r->ellipses_fitted = seg.ellipses.fitted;
  r->needle_ellipses = seg.ellipses.needle;
  r->needle_ellipse_list = seg.ellipses.list;
  r->ellipse_rms_residual_mm =
      seg.ellipses.residual_count > 0 ? std::sqrt(seg.ellipses.sq_residual_sum / seg.ellipses.residual_count) : 0.0;
  r->clusters = static_cast<int>(seg.cluster_votes.size());
  for (std::size_t n = 0; n < seg.grid.size(); ++n) {
    const detection::GridPoint& q = seg.grid[n];
    r->cloud.push_back({Eigen::Vector3f(q.x, q.y, q.z), seg.grid_cluster[n], q.voted});
  }
}

// Algorithm 1: the needle is the cluster with most votes — unless it has too few, a second
// cluster rivals it, or it has merged with other structures. Returns the cluster, or −1 with
// r's status set.
int ChooseNeedle(const detection::Segmentation& seg, const NeedleDetectorOptions& o, NeedleDetection* r) {
  int needle = -1;
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (needle < 0 || seg.cluster_votes[c] > seg.cluster_votes[static_cast<std::size_t>(needle)])
      needle = static_cast<int>(c);
  }
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (static_cast<int>(c) != needle)
      r->second_cluster_votes = std::max(r->second_cluster_votes, seg.cluster_votes[c]);
  }
  if (needle >= 0) {
    r->needle_votes = seg.cluster_votes[static_cast<std::size_t>(needle)];
    r->needle_cluster_points = seg.cluster_points[static_cast<std::size_t>(needle)];
  }
  if (needle < 0 || r->needle_votes < o.min_needle_votes) {
    r->status = DetectionStatus::kNoNeedle;
    r->message = "no cluster has at least " + std::to_string(o.min_needle_votes) +
                 " needle votes (best: " + std::to_string(r->needle_votes) + ")";
  } else if (r->second_cluster_votes >= o.ambiguous_vote_ratio * r->needle_votes) {
    r->status = DetectionStatus::kTwoNeedles;
    r->message = "clusters with " + std::to_string(r->needle_votes) + " and " +
                 std::to_string(r->second_cluster_votes) + " votes";
  } else if (r->needle_votes < o.min_voted_fraction * r->needle_cluster_points) {
    r->status = DetectionStatus::kTouchesTissue;
    r->message = "only " + std::to_string(r->needle_votes) + " of the needle cluster's " +
                 std::to_string(r->needle_cluster_points) +
                 " voxels look like needle: it has merged with other structures";
  } else if (const double width = detection::LateralWidth(seg, needle);
             width > o.max_width_diameters * o.needle_diameter_mm) {
    r->status = DetectionStatus::kTouchesTissue;
    r->message = "the needle's cluster spreads " + std::to_string(width) +
                 " mm across its axis: it has merged with other structures";
  } else {
    return needle;
  }
  return -1;
}

// The ball's centre, or the tip by the options' method.
void LocateTip(const Volume& volume, const detection::Segmentation& seg, int needle, const NeedleDetectorOptions& o,
               const std::optional<FanModel>& distortion, NeedleDetection* r) {
  if (o.ball) return detection::LocateBall(volume, seg, needle, o, distortion, r);
  switch (o.method) {
    case TipMethod::kPaper:
      return detection::LocateTipPaper(volume, seg, needle, o, distortion, r);
    case TipMethod::kEnd:
      return detection::LocateTipEnd(volume, seg, needle, o, distortion, r);
    case TipMethod::kAxis:
      return detection::LocateTipAxis(volume, seg, needle, o, distortion, r);
  }
}

}  // namespace

NeedleDetector::NeedleDetector(const NeedleDetectorOptions& options)
    : options_(options), workspace_(std::make_unique<detection::GrownWorkspace>()) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("needle detector: " + error);
}

NeedleDetector::~NeedleDetector() = default;
NeedleDetector::NeedleDetector(NeedleDetector&&) noexcept = default;
NeedleDetector& NeedleDetector::operator=(NeedleDetector&&) noexcept = default;

NeedleDetection NeedleDetector::Detect(const Volume& volume, const std::optional<FanModel>& distortion) {
  if (volume.type() != VoxelType::kUint8) {
    throw std::invalid_argument("needle detector: volume is " + ToString(volume.type()) +
                                "; convert it to uint8 first");
  }
  std::string error;
  if (distortion && !distortion->IsValid(&error)) throw std::invalid_argument("distortion: " + error);
  const NeedleDetectorOptions& o = options_;
  const auto start = Clock::now();
  const VolumeGeometry& g = volume.geometry();
  NeedleDetection r;
  detection::Segmentation seg;
  seg.bscan_threshold.assign(static_cast<std::size_t>(g.ny), 0.0);
  if (o.clustering == Clustering::kGrown && detection::GrownPipelineApplies(o, g)) {
    detection::SegmentAndGrow(volume, o, workspace_.get(), &seg, &r.timings);
  } else {
    detection::SegmentVolume(volume, o, &seg, &r.timings);
    if (!seg.pixels.empty()) {
      if (o.clustering == Clustering::kPcl)
        detection::ClusterPixelsPcl(volume, o, &seg, &r.timings);
      else
        detection::ClusterPixelsGrid(volume, o, &seg, &r.timings);
    }
  }
  ReportSegmentation(seg, &r);

  const auto tip_start = Clock::now();
  if (const int needle = ChooseNeedle(seg, o, &r); needle >= 0) {
    LocateTip(volume, seg, needle, o, distortion, &r);
    detection::CheckTipPlausibility(volume, seg.bscan_threshold, seg.artifact_row, distortion, o, &r);
  }
  const auto end = Clock::now();
  r.timings.tip_s = Seconds(tip_start, end);
  r.timings.total_s = Seconds(start, end);
  return r;
}

NeedleDetection DetectNeedle(const Volume& volume, const std::optional<FanModel>& distortion,
                             const NeedleDetectorOptions& options) {
  return NeedleDetector(options).Detect(volume, distortion);
}

}  // namespace octcal
