#pragma once

/// @file
/// Needle tip (and reference ball) detection in one raw OCT volume — paper §III-B and §IV,
/// then beyond them.
///
/// Segmentation (the paper's pipeline, OpenCV + PCL; steps 3–5 are also run across the B-scans,
/// on the sections of fixed i, so that no alignment of the needle is needed), per B-scan j:
///   1. threshold T_j = mean_j + k·std_j of the B-scan (adaptive, after Roodaki et al.),
///      never below `min_threshold_grey`;
///   2. median filter, then Gaussian filter, of the binary image (kernels ≪ the needle);
///   3. topmost contours: the first foreground pixel of every A-scan, grouped into runs of
///      neighbouring A-scans whose depths differ by less than `contour_max_jump_mm`;
///   4. an ellipse fitted to every run (cv::fitEllipse's least squares by FitEllipse, in mm;
///      a run on one line has none); it is a needle cross-section
///      if its minor axis is at most m_e (`ellipse_max_minor_mm`) — and, beyond the paper,
///      at least half the diameter, the run at least `min_run_width_fraction` of the
///      diameter wide and fitted to `ellipse_max_rms_mm` (speckled tissue makes short,
///      jagged runs that an unconstrained ellipse fits with any minor axis);
///   5. votes: a foreground pixel votes "needle" if it lies within `vote_tolerance_mm` of a
///      needle ellipse.
/// Then over the volume: the point cloud of foreground pixels (x, y, z mm, vote), a voxel grid
/// of leaf 0.02 mm, Euclidean clusters with tolerance t over a kd-tree, and the needle = the
/// cluster with most votes (Algorithm 1). The voxel grid and the clusters are PCL's
/// (`Clustering::kPcl`, the paper's), the same ones as connected components on the voxel
/// lattice (`kGrid`: one array read per neighbour test instead of kd-tree searches), or — the
/// default, `kGrown` — the same clusters for those that hold votes, grown from the voted voxels:
/// the volume is read once for the thresholds, and steps 2–5 run only on the A-scans' first
/// foreground samples, the needle ellipses' boxes and the cells the clusters reach
/// (foreground.h; bit-for-bit the OpenCV filters). It needs the 3×3 kernels; with others the
/// detector runs `kGrid`.
///
/// Tip, method `paper`: the centroid of the needle cluster in its first B-scan for the
/// insertion direction (+y: the largest j), corrected by the distortion model.
/// Tip, method `axis` (octcal's default; no alignment or insertion direction needed):
///   a. surface: for every A-scan of the needle's footprint, the sub-sample depth of its top
///      surface (surface_peak.h), corrected by the distortion model;
///   b. axis: the principal direction a of these points; the tip is at the end of the needle
///      away from the field's edge;
///   c. the footprint's end: in en-face coordinates (s along a, v across) a cylinder of
///      radius R cut by a bevel of slope k whose face is rolled by φ about the axis is seen from
///      above as the horizontal extent of the cut cross-section (footprint_fit.h: a chord that
///      is horizontal only for a bevel facing up or down). s₀, k, v_c, R and φ are fitted to
///      every A-scan within `taper_fit_length_mm` of the end, in the footprint or not — which
///      locates the tip between B-scans, since every A-scan contributes, not only the last slice;
///   d. depth: a plane through the surface points of that window, evaluated at the sharp point
///      (s₀, v_c − R sin φ).
/// Tip, method `end` (no image model; for scanners unlike the simulator, e.g. the real hexapod
///   data): the centroid of the needle's voxels within `end_window_mm` of its distal end along
///   their principal axis.
/// Every step translates with the needle, so a constant offset between this "visible tip"
/// and the physical point cancels in the hand-eye calibration (design.md §2).
///
/// Ball (`--ball`): PCL's RANSAC sphere model with the radius prior finds the ball's cap — in the
/// needle cluster's voxel-grid points (paper), or in its sub-sample, corrected top-surface
/// points (octcal), whose inliers are then fitted by robust least squares with a free radius.
/// The result is the centre.
///
/// Failures are statuses, never a wrong point: no needle; two needle-like clusters; the needle
/// touching tissue (its cluster is mostly unvoted); the tip out of view (at the field's edge);
/// no ball; a tip the plausibility checks refuse (tip_plausibility.h: out of the box, not a
/// straight bevelled needle, or not at the needle's end).

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/base/enum_names.h"
#include "common/detection/detection_status.h"
#include "common/detection/tip_plausibility.h"
#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"

namespace octcal {

namespace detection {
struct GrownWorkspace;
}  // namespace detection

enum class TipMethod { kPaper, kAxis, kEnd };
inline constexpr EnumNames<TipMethod, 3> kTipMethodNames{
    {{TipMethod::kAxis, "axis"}, {TipMethod::kEnd, "end"}, {TipMethod::kPaper, "paper"}}};
/// Volume-level clustering: PCL's VoxelGrid + EuclideanClusterExtraction over every foreground
/// pixel (the paper's), the same clusters by connected components on the voxel lattice, or the
/// same clusters, those that hold votes, grown from the voted voxels over a foreground filtered
/// only where they reach (octcal's default; reads the volume about once).
enum class Clustering { kGrown, kGrid, kPcl };
inline constexpr EnumNames<Clustering, 3> kClusteringNames{
    {{Clustering::kGrown, "grown"}, {Clustering::kGrid, "grid"}, {Clustering::kPcl, "pcl"}}};
enum class InsertionDirection { kPlusX, kMinusX, kPlusY, kMinusY };
inline constexpr EnumNames<InsertionDirection, 4> kInsertionDirectionNames{{{InsertionDirection::kPlusX, "+x"},
                                                                            {InsertionDirection::kMinusX, "-x"},
                                                                            {InsertionDirection::kPlusY, "+y"},
                                                                            {InsertionDirection::kMinusY, "-y"}}};

inline std::string ToString(TipMethod method) { return NameOf(kTipMethodNames, method); }
inline std::string ToString(Clustering clustering) { return NameOf(kClusteringNames, clustering); }
inline std::string ToString(InsertionDirection direction) { return NameOf(kInsertionDirectionNames, direction); }

struct NeedleDetectorOptions {
  TipMethod method = TipMethod::kAxis;
  /// Required by the paper method; optional for the axis method (which then finds it).
  std::optional<InsertionDirection> insertion_direction;
  bool ball = false;  ///< Locate the reference ball's centre instead of the needle tip.

  double needle_diameter_mm = 0.31;
  // Per-B-scan segmentation.
  double threshold_k = 2.0;
  double min_threshold_grey = 20.0;
  int median_kernel_px = 3;
  int gaussian_kernel_px = 3;
  double contour_max_jump_mm = 0.03;
  int min_run_points = 5;
  /// m_e: largest minor axis of a needle ellipse; 0 = 1.25 × needle diameter. (A cylinder's
  /// section has the diameter as its minor axis; sections with a minor axis below half the
  /// diameter are not needle either.)
  double ellipse_max_minor_mm = 0.0;
  /// Largest major/minor ratio: a needle crossing the B-scan plane at ≥ 14.5° (4); long flat
  /// tissue arcs fit far thinner ellipses.
  double ellipse_max_axis_ratio = 4.0;
  /// Runs narrower than this fraction of the diameter are not fitted (speckle on tissue).
  double min_run_width_fraction = 0.4;
  /// A needle ellipse fits its run to this RMS distance (mm); jagged tissue contours do not.
  double ellipse_max_rms_mm = 0.008;
  double vote_tolerance_mm = 0.012;
  /// Depth rows bright in more than this fraction of all A-scans are fixed-pattern artefacts
  /// (reflections inside the scanner) and ignored; 0 disables.
  double artifact_row_fraction = 0.9;
  /// Threads for the per-B-scan steps (threshold, filters, votes); the result does not depend
  /// on it.
  int threads = 1;
  // Volume-level clustering.
  Clustering clustering = Clustering::kGrown;
  double voxel_leaf_mm = 0.02;
  /// Euclidean cluster tolerance t; 0 = max(0.05 mm, 1.6 × the coarser lateral spacing), so
  /// that neighbouring B-scans of one object always connect.
  double cluster_tolerance_mm = 0.0;
  int min_cluster_points = 20;
  int min_needle_votes = 10;
  /// A second cluster with at least this fraction of the needle's votes makes it ambiguous.
  double ambiguous_vote_ratio = 0.5;
  /// The needle's cluster has merged with other structures (the needle touches tissue) when
  /// fewer than this fraction of its voxels voted, or when it spreads across its axis over
  /// more than `max_width_diameters` needle diameters (4σ of its second principal axis).
  double min_voted_fraction = 0.01;
  double max_width_diameters = 4.0;
  // Tip localisation (axis method).
  double taper_fit_length_mm = 0.3;
  /// Whether the footprint fit may take a rolled bevel (footprint_fit.h). Off by default: on the
  /// simulated rolls of 120° and 240° (bevel 20°, small size) the rolled fit's tips scattered
  /// 2.5× more than the symmetric ones (mean e_i 28.2 and 25.5 µm against 10.9 and 10.2), at 30°
  /// 2.2× less (5.6 against 12.1 µm) — docs/real-data.md.
  bool fit_bevel_roll = false;
  /// Tip method `end`: the length L of needle (mm) behind its distal end whose voxels'
  /// centroid is reported.
  double end_window_mm = 0.5;
  /// Tip method `end`: the needle's voxels may grow over the raw volume to this many times its
  /// cluster's pixels before it counts as touching something.
  double end_max_growth = 10.0;
  /// The tip must be at least this far from the faces of the scanned box.
  double edge_margin_mm = 0.05;
  // Ball.
  double ball_radius_mm = 0.25;
  double ball_radius_tolerance_mm = 0.03;
  double ransac_distance_mm = 0.008;
  /// Fraction of the A-scans over the cap (within 45° of the beam) that the sphere's inliers
  /// must cover.
  double ball_min_cap_coverage = 0.6;
  /// The least-squares refinement uses the cap within this angle of the beam.
  double ball_cap_max_angle_deg = 45.0;

  /// Whether a located tip is plausible (tip_plausibility.h).
  TipPlausibilityOptions plausibility;

  bool IsValid(std::string* error) const;
};

/// Wall time of each stage, seconds. With Clustering::kGrown the filters run inside the later
/// stages, where their words are first needed.
struct DetectionTimings {
  double threshold_filter_s = 0.0;   ///< Steps 1–2 (kGrown: the pass over the volume).
  double contours_ellipses_s = 0.0;  ///< Steps 3–5: contours, ellipses, votes.
  double cloud_voxel_grid_s = 0.0;   ///< Voxel grid (kGrown: the clusters' cells and pixels listed).
  double clustering_s = 0.0;         ///< Euclidean clusters (kGrown: grown from the voted voxels).
  double tip_s = 0.0;
  double total_s = 0.0;
};

struct NeedleDetection {
  DetectionStatus status = DetectionStatus::kNoNeedle;
  bool ok() const { return status == DetectionStatus::kOk; }
  std::string message;  ///< Detail for humans: what was seen, why there is no tip.

  Eigen::Vector3d tip_mm = Eigen::Vector3d::Zero();       ///< Corrected OCT frame (or raw if no model).
  Eigen::Vector3d tip_raw_mm = Eigen::Vector3d::Zero();   ///< Raw OCT coordinates.
  Eigen::Vector3d axis = Eigen::Vector3d::Zero();         ///< Unit, towards the tip (axis method).
  std::optional<InsertionDirection> insertion_direction;  ///< Used or found.

  // Quality figures.
  int needle_votes = 0;
  int needle_cluster_points = 0;
  int second_cluster_votes = 0;
  int clusters = 0;  ///< Clusters found (with Clustering::kGrown: those holding votes).
  int ellipses_fitted = 0;
  int needle_ellipses = 0;
  double ellipse_rms_residual_mm = 0.0;  ///< Of the needle ellipses' contour points.
  int footprint_a_scans = 0;
  double taper_slope = 0.0;  ///< k of the footprint fit (tan of the bevel angle).
  double taper_rms_residual_mm = 0.0;
  double bevel_roll_deg = 0.0;        ///< φ of the footprint fit ([−90°, 90°]; 0 = facing up or down).
  double axis_rms_residual_mm = 0.0;  ///< Of the surface points about the fitted line.
  double edge_distance_mm = 0.0;      ///< Tip's distance to the scanned box's faces.
  /// How far the needle's image runs on along its axis beyond the tip (tip_plausibility.h).
  double end_distance_mm = 0.0;
  // Ball.
  double ball_radius_mm = 0.0;
  double ball_inlier_ratio = 0.0;
  double ball_rms_residual_mm = 0.0;
  int artifact_rows = 0;

  DetectionTimings timings;

  /// For overlays and PLY export: the clusters (voxel-grid points, raw mm) with their votes.
  struct ClusterPoint {
    Eigen::Vector3f p_raw_mm;
    int cluster;  ///< −1 = no cluster
    bool voted;
  };
  std::vector<ClusterPoint> cloud;
  /// Needle ellipses (centre: lateral, depth mm; full axes mm; angle deg), for overlays.
  /// slice ≥ 0: the X B-scan j = slice (lateral = x); slice < 0: the Y section i = −1 − slice
  /// (lateral = y).
  struct Ellipse {
    int j;
    double centre_x_mm, centre_z_mm, width_mm, height_mm, angle_deg;
  };
  std::vector<Ellipse> needle_ellipse_list;
};

/// The detector: the pipeline over its stages (segmentation.h or grown_segmentation.h, then
/// lattice_clusters.h or pcl_clusters.h, Algorithm 1, then tip_locators.h or ball_locator.h).
/// It keeps the grown pipeline's working memory (~0.6 × a volume) between volumes, so that a
/// stream of volumes does not fault it in again for each: give each thread its own detector.
class NeedleDetector {
 public:
  /// Throws std::invalid_argument naming the first invalid option.
  explicit NeedleDetector(const NeedleDetectorOptions& options);
  ~NeedleDetector();
  NeedleDetector(NeedleDetector&&) noexcept;
  NeedleDetector& operator=(NeedleDetector&&) noexcept;

  /// Detects the needle tip (or, with options.ball, the ball centre) in a raw volume. The
  /// distortion model, if given, corrects the result (and the axis method's surface points).
  /// Throws std::invalid_argument for a volume that is not uint8 (convert first), an invalid
  /// model, or a voxel leaf so small for the volume that its grid would exceed 2³¹ cells; a
  /// volume without a needle is a status, not an exception. The result does not depend on the
  /// volumes detected before.
  NeedleDetection Detect(const Volume& volume, const std::optional<FanModel>& distortion);

  const NeedleDetectorOptions& options() const { return options_; }

 private:
  NeedleDetectorOptions options_;
  std::unique_ptr<detection::GrownWorkspace> workspace_;
};

/// One detection with a detector of its own (for a stream of volumes, keep a NeedleDetector).
/// Throws as NeedleDetector's constructor and Detect do.
NeedleDetection DetectNeedle(const Volume& volume, const std::optional<FanModel>& distortion,
                             const NeedleDetectorOptions& options);

}  // namespace octcal
