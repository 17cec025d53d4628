#include "common/detection/needle_detector.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include <ceres/ceres.h>
#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>
#include <pcl/console/print.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_sphere.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
// EuclideanClusterExtraction instantiated here from PCL's own template: the paper's pipeline is
// the only user of libpcl_segmentation, which would load libpcl_features and libpcl_ml with it
// (~24 MiB of their symbol tables resident in every process that links the detector).
#include <pcl/segmentation/impl/extract_clusters.hpp>

#include "common/detection/ellipse_fit.h"
#include "common/detection/foreground.h"
#include "common/parallel/parallel_for.h"
#include "common/volume/surface_peak.h"

namespace octcal {
namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// ---------------------------------------------------------------------------------------------
// Segmentation (paper §III-B).

// 8 bytes: a full-size volume has millions of foreground pixels (the tissue's speckle).
struct ForegroundPixel {
  std::uint16_t i, j, k;  // VolumeGeometry caps every axis at 16384
  bool voted;
};

// What the ellipse step fitted and found, per section and then for the volume.
struct EllipseTally {
  int fitted = 0;
  int needle = 0;
  double sq_residual_sum = 0.0;
  int residual_count = 0;
  std::vector<NeedleDetection::Ellipse> list;
  void Add(const EllipseTally& other) {
    fitted += other.fitted;
    needle += other.needle;
    sq_residual_sum += other.sq_residual_sum;
    residual_count += other.residual_count;
    list.insert(list.end(), other.list.begin(), other.list.end());
  }
};

struct Segmentation {
  std::vector<ForegroundPixel> pixels;  // in (j, i, k) order, every pipeline
  std::vector<int> pixel_cluster;        // per pixel, −1 = none
  std::vector<double> bscan_threshold;   // T_j
  std::vector<bool> artifact_row;        // per depth sample
  pcl::PointCloud<pcl::PointXYZI>::Ptr grid{new pcl::PointCloud<pcl::PointXYZI>};
  std::vector<int> grid_cluster;         // per voxel-grid point
  std::vector<int> cluster_votes, cluster_points;
  EllipseTally ellipses;
};

// A depth row is a fixed-pattern artefact if it is at least this bright in most A-scans.
constexpr double kArtifactLevel = 128.0;

// Distance (mm, approximate) from point q to the ellipse `e` (mm units).
double DistanceToEllipse(const cv::RotatedRect& e, double x, double z) {
  const double angle = e.angle * CV_PI / 180.0;
  const double dx = x - e.center.x, dz = z - e.center.y;
  const double u = std::cos(angle) * dx + std::sin(angle) * dz;
  const double w = -std::sin(angle) * dx + std::cos(angle) * dz;
  const double a = 0.5 * e.size.width, b = 0.5 * e.size.height;
  const double rho = std::sqrt((u / a) * (u / a) + (w / b) * (w / b));
  return std::abs(rho - 1.0) * std::min(a, b);
}

// The vote test of one needle ellipse, prepared once for the many pixels it is tried on:
// DistanceToEllipse(e, x, z) ≤ tol ⇔ |ρ − 1| ≤ t with t = tol / min(a, b) ⇔ ρ² within
// [(1 − t)², (1 + t)²] — no square root, no trigonometry per pixel — and nothing outside the
// bounding box of the ellipse grown by (1 + t) can pass, so most pixels cost two comparisons.
struct VoteEllipse {
  double cx, cz, cos_a, sin_a, inv_a2, inv_b2, rho2_min, rho2_max;
  double half_x, half_z;  // bounding box of the grown ellipse
  VoteEllipse(const cv::RotatedRect& e, double tol) {
    const double angle = e.angle * CV_PI / 180.0;
    const double a = 0.5 * e.size.width, b = 0.5 * e.size.height;
    const double t = tol / std::min(a, b);
    cx = e.center.x;
    cz = e.center.y;
    cos_a = std::cos(angle);
    sin_a = std::sin(angle);
    inv_a2 = 1.0 / (a * a);
    inv_b2 = 1.0 / (b * b);
    rho2_min = t < 1.0 ? (1.0 - t) * (1.0 - t) : 0.0;
    rho2_max = (1.0 + t) * (1.0 + t);
    const double ga = a * (1.0 + t), gb = b * (1.0 + t);
    half_x = std::sqrt(ga * ga * cos_a * cos_a + gb * gb * sin_a * sin_a);
    half_z = std::sqrt(ga * ga * sin_a * sin_a + gb * gb * cos_a * cos_a);
  }
  bool Votes(double x, double z) const {
    const double dx = x - cx, dz = z - cz;
    if (std::abs(dx) > half_x || std::abs(dz) > half_z) return false;
    const double u = cos_a * dx + sin_a * dz, w = -sin_a * dx + cos_a * dz;
    const double rho2 = u * u * inv_a2 + w * w * inv_b2;
    return rho2 >= rho2_min && rho2 <= rho2_max;
  }
};

// Step 1: T_j = max(min_threshold_grey, mean_j + k·std_j), and the integer level that
// cv::threshold compares with (v > ⌊T_j⌋).
double BScanThreshold(const NeedleDetectorOptions& o, double mean, double stddev) {
  return std::max(o.min_threshold_grey, mean + o.threshold_k * stddev);
}
int ThresholdLevel(double threshold) { return static_cast<int>(std::min(255.0, std::floor(threshold))); }

// The artefact rows and every B-scan's T_j from the scan (its mean and deviation are
// cv::meanStdDev's to the bit) into seg.
void ThresholdsFromScan(const VolumeScan& scan, const NeedleDetectorOptions& o, Segmentation* seg) {
  seg->artifact_row = scan.artifact_row;
  for (std::size_t j = 0; j < scan.mean.size(); ++j) seg->bscan_threshold[j] = BScanThreshold(o, scan.mean[j], scan.stddev[j]);
}

// Step 1 for every B-scan from one pass over the volume, into *scan (its memory reused) and seg.
void ScanAndThreshold(const Volume& volume, const NeedleDetectorOptions& o, VolumeScan* scan, Segmentation* seg) {
  ScanVolume(volume, o.artifact_row_fraction, kArtifactLevel, o.threads, scan);
  ThresholdsFromScan(*scan, o, seg);
}

// m_e: the largest minor axis of a needle ellipse.
double MaxNeedleMinorMm(const NeedleDetectorOptions& o) {
  return o.ellipse_max_minor_mm > 0.0 ? o.ellipse_max_minor_mm : 1.25 * o.needle_diameter_mm;
}

// Steps 1–2 for B-scan j, with OpenCV: the filtered binary image (native orientation: row i =
// A-scan) at the threshold in seg.
cv::Mat ThresholdBScan(const Volume& volume, int j, const NeedleDetectorOptions& o, const Segmentation& seg) {
  const VolumeGeometry& g = volume.geometry();
  cv::Mat image = volume.BScan(j).clone();
  for (int k = 0; k < g.nz; ++k) {
    if (seg.artifact_row[static_cast<std::size_t>(k)]) image.col(k).setTo(0);
  }
  const double threshold = seg.bscan_threshold[static_cast<std::size_t>(j)];
  cv::Mat binary;
  cv::threshold(image, binary, threshold, 255, cv::THRESH_BINARY);
  if (o.median_kernel_px > 1) cv::medianBlur(binary, binary, o.median_kernel_px);
  if (o.gaussian_kernel_px > 1) {
    cv::GaussianBlur(binary, binary, cv::Size(o.gaussian_kernel_px, o.gaussian_kernel_px), 0);
    cv::threshold(binary, binary, 127, 255, cv::THRESH_BINARY);
  }
  return binary;
}

// Whether a run of A-scans [begin, end) is too wide for any ellipse the needle test accepts to
// fit it, so that the fit (two least-squares solves over the run's points: most of the contour
// step on the long tissue runs) can be skipped without changing any result. An accepted ellipse has
// semi-axes p ≤ q ≤ A = R·m_e / 2 (R = ellipse_max_axis_ratio) with q / p ≤ R, so the test's
// distance D = |ρ − 1|·p of a point at distance r from its centre, ρ ≥ r / q, is at least
// (r − A) / R. The run's points lie one per A-scan at lateral positions x_n, so for any centre c
// Σ D² ≥ Σ max(0, |x_n − c| − A)² / R², a convex function of c, symmetric about the run's middle
// and smallest there: if even that exceeds N·rms_max², the RMS test must fail.
bool CannotBeNeedleSection(int begin, int end, double pitch_mm, const NeedleDetectorOptions& o) {
  const double m_e = MaxNeedleMinorMm(o);
  const double ratio = o.ellipse_max_axis_ratio, reach = 0.5 * ratio * m_e;
  const double middle = 0.5 * (begin + end - 1) * pitch_mm;
  if (0.5 * (end - 1 - begin) * pitch_mm <= reach) return false;
  double sum_sq = 0.0;
  for (int a = begin; a < end; ++a) {
    const double beyond = std::abs(a * pitch_mm - middle) - reach;
    if (beyond > 0.0) sum_sq += beyond * beyond;
  }
  return sum_sq > ratio * ratio * (end - begin) * o.ellipse_max_rms_mm * o.ellipse_max_rms_mm;
}

// Steps 3–4 along one line of A-scans: `top[n]` is the first foreground depth sample of the
// n-th A-scan (−1: none), `pitch_mm` the lateral spacing. Returns the needle ellipses, in mm
// of (lateral position along the line, depth).
std::vector<cv::RotatedRect> NeedleEllipses(const std::vector<int>& top, double pitch_mm, double dz_mm,
                                            const NeedleDetectorOptions& o, int slice, EllipseTally* tally) {
  std::vector<cv::RotatedRect> out;
  const double max_jump_mm = std::max(o.contour_max_jump_mm, 2.0 * pitch_mm);
  const double m_e = MaxNeedleMinorMm(o);
  const int n = static_cast<int>(top.size());
  auto fit_run = [&](int begin, int end) {  // A-scans [begin, end)
    if (end - begin < o.min_run_points) return;
    if ((end - begin) * pitch_mm < o.min_run_width_fraction * o.needle_diameter_mm) return;
    if (CannotBeNeedleSection(begin, end, pitch_mm, o)) return;
    std::vector<cv::Point2f> points;
    for (int a = begin; a < end; ++a) {
      points.emplace_back(static_cast<float>(a * pitch_mm), static_cast<float>(top[static_cast<std::size_t>(a)] * dz_mm));
    }
    const std::optional<cv::RotatedRect> fitted = FitEllipse(points);
    ++tally->fitted;
    if (!fitted) return;
    const cv::RotatedRect& e = *fitted;
    const double minor = std::min(e.size.width, e.size.height);
    const double major = std::max(e.size.width, e.size.height);
    if (!std::isfinite(minor) || !std::isfinite(major)) return;
    if (minor > m_e || minor < 0.5 * o.needle_diameter_mm || major > o.ellipse_max_axis_ratio * minor) return;
    double sum_sq = 0.0;
    for (const cv::Point2f& p : points) sum_sq += std::pow(DistanceToEllipse(e, p.x, p.y), 2);
    if (std::sqrt(sum_sq / static_cast<double>(points.size())) > o.ellipse_max_rms_mm) return;
    out.push_back(e);
    ++tally->needle;
    tally->sq_residual_sum += sum_sq;
    tally->residual_count += static_cast<int>(points.size());
    tally->list.push_back({slice, e.center.x, e.center.y, e.size.width, e.size.height, e.angle});
  };
  int run_start = -1;
  for (int a = 0; a <= n; ++a) {
    const bool has = a < n && top[static_cast<std::size_t>(a)] >= 0;
    const bool continues = has && run_start >= 0 &&
                           std::abs(top[static_cast<std::size_t>(a)] - top[static_cast<std::size_t>(a - 1)]) * dz_mm <= max_jump_mm;
    if (run_start >= 0 && !continues) {
      fit_run(run_start, a);
      run_start = -1;
    }
    if (has && run_start < 0) run_start = a;
  }
  return out;
}

int FirstForeground(const cv::Mat& binary, int row) {
  const std::uint8_t* p = binary.ptr<std::uint8_t>(row);
  for (int k = 0; k < binary.cols; ++k) {
    if (p[k]) return k;
  }
  return -1;
}

// The needle ellipses of every section, prepared for the vote test: x[j] in the X B-scan j
// (lateral = x), y[i] in the Y section i (lateral = y).
struct SectionEllipses {
  std::vector<std::vector<VoteEllipse>> x, y;
  // Step 5: whether the pixel (i, j, k) lies on a needle ellipse of either family.
  bool Votes(const VolumeGeometry& g, int i, int j, int k) const {
    for (const VoteEllipse& e : x[static_cast<std::size_t>(j)]) {
      if (e.Votes(i * g.dx_mm, k * g.dz_mm)) return true;
    }
    for (const VoteEllipse& e : y[static_cast<std::size_t>(i)]) {
      if (e.Votes(j * g.dy_mm, k * g.dz_mm)) return true;
    }
    return false;
  }
};

// Steps 3–4 from the first foreground sample of every A-scan (top[j·Nx + i], −1: none). Beyond
// the paper, the ellipses are sought both in the X B-scans (fixed j) and across them (fixed i),
// so that a needle at any lateral angle crosses one family of sections at 45° or more.
SectionEllipses FindNeedleEllipses(const std::vector<int>& top, const VolumeGeometry& g, const NeedleDetectorOptions& o,
                                   Segmentation* seg) {
  SectionEllipses out;
  out.x.resize(static_cast<std::size_t>(g.ny));
  out.y.resize(static_cast<std::size_t>(g.nx));
  // Sections 0 … Ny − 1 are the B-scans, Ny … Ny + Nx − 1 the Y sections; each has its own
  // tally, added up in that order whatever the threads.
  const auto nx = static_cast<std::size_t>(g.nx), ny = static_cast<std::size_t>(g.ny);
  std::vector<EllipseTally> tallies(nx + ny);
  ParallelFor(g.ny + g.nx, o.threads, [&](int section) {
    std::vector<int> line;
    std::vector<cv::RotatedRect> found;
    std::vector<VoteEllipse>* to;
    if (section < g.ny) {
      const auto j = static_cast<std::size_t>(section);
      line.assign(top.begin() + static_cast<std::ptrdiff_t>(j * nx), top.begin() + static_cast<std::ptrdiff_t>((j + 1) * nx));
      found = NeedleEllipses(line, g.dx_mm, g.dz_mm, o, section, &tallies[j]);
      to = &out.x[j];
    } else {
      const auto i = static_cast<std::size_t>(section - g.ny);
      for (std::size_t j = 0; j < ny; ++j) line.push_back(top[j * nx + i]);
      found = NeedleEllipses(line, g.dy_mm, g.dz_mm, o, -1 - static_cast<int>(i), &tallies[ny + i]);
      to = &out.y[i];
    }
    for (const cv::RotatedRect& e : found) to->emplace_back(e, o.vote_tolerance_mm);
  });
  for (const EllipseTally& t : tallies) seg->ellipses.Add(t);
  return out;
}

// Steps 1–5 over the whole volume, as the paper does them: every B-scan filtered, every
// foreground pixel listed with its vote.
void SegmentVolume(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t) {
  const VolumeGeometry& g = volume.geometry();
  auto t0 = Clock::now();
  VolumeScan scan;
  ScanAndThreshold(volume, o, &scan, seg);
  std::vector<cv::Mat> binary(static_cast<std::size_t>(g.ny));
  std::vector<std::size_t> foreground(static_cast<std::size_t>(g.ny));
  ParallelFor(g.ny, o.threads, [&](int j) {
    binary[static_cast<std::size_t>(j)] = ThresholdBScan(volume, j, o, *seg);
    foreground[static_cast<std::size_t>(j)] = static_cast<std::size_t>(cv::countNonZero(binary[static_cast<std::size_t>(j)]));
  });
  auto t1 = Clock::now();
  std::vector<int> top(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny));
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      top[static_cast<std::size_t>(j) * static_cast<std::size_t>(g.nx) + static_cast<std::size_t>(i)] =
          FirstForeground(binary[static_cast<std::size_t>(j)], i);
    }
  }
  const SectionEllipses ellipses = FindNeedleEllipses(top, g, o, seg);
  // Every B-scan's pixels go to their own range of the list (offsets from the counts), so the
  // list is in (j, i, k) order whatever the threads.
  std::vector<std::size_t> offset(static_cast<std::size_t>(g.ny) + 1, 0);
  std::partial_sum(foreground.begin(), foreground.end(), offset.begin() + 1);
  seg->pixels.resize(offset.back());
  ParallelFor(g.ny, o.threads, [&](int j) {
    const cv::Mat& b = binary[static_cast<std::size_t>(j)];
    ForegroundPixel* out = seg->pixels.data() + offset[static_cast<std::size_t>(j)];
    for (int i = 0; i < g.nx; ++i) {
      const std::uint8_t* row = b.ptr<std::uint8_t>(i);
      for (int k = 0; k < g.nz; ++k) {
        if (!row[k]) continue;
        *out++ = {static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(j), static_cast<std::uint16_t>(k),
                  ellipses.Votes(g, i, j, k)};
      }
    }
  });
  t->threshold_filter_s += Seconds(t0, t1);
  t->contours_ellipses_s += Seconds(t1, Clock::now());
}

// The voxel lattices index their cells with 4-byte ids.
void RequireLatticeFits(std::size_t cells, double leaf_mm) {
  if (cells > std::size_t{1} << 31) {
    throw std::invalid_argument("needle detector: a voxel grid of " + std::to_string(cells) + " cells; the voxel leaf " +
                                std::to_string(leaf_mm) + " mm is too small for this volume");
  }
}

double ClusterTolerance(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  return o.cluster_tolerance_mm > 0.0 ? o.cluster_tolerance_mm : std::max(0.05, 1.6 * std::max(g.dx_mm, g.dy_mm));
}

// Centroids of cells d cells apart are at least (d − 1)·leaf apart, so only cells within
// r = ⌊t / leaf⌋ + 1 of each other can connect. Throws std::invalid_argument when a leaf far
// below the tolerance would make every cell search (2r + 1)³ others.
int NeighbourReach(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  constexpr int kMaxReach = 16;
  const double tolerance = ClusterTolerance(o, g);
  const int r = static_cast<int>(std::floor(tolerance / o.voxel_leaf_mm)) + 1;
  if (r > kMaxReach) {
    throw std::invalid_argument("needle detector: the voxel leaf " + std::to_string(o.voxel_leaf_mm) +
                                " mm is too small for the cluster tolerance " + std::to_string(tolerance) +
                                " mm (it must exceed 1/" + std::to_string(kMaxReach) + " of it)");
  }
  return r;
}

// The paper's volume-level step with PCL: VoxelGrid, then EuclideanClusterExtraction over a
// kd-tree of the voxel centroids.
void ClusterPixelsPcl(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg,
                   DetectionTimings* t) {
  const VolumeGeometry& g = volume.geometry();
  const auto t0 = Clock::now();
  pcl::PointCloud<pcl::PointXYZI>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZI>);
  cloud->reserve(seg->pixels.size());
  for (const ForegroundPixel& p : seg->pixels) {
    pcl::PointXYZI q;
    q.x = static_cast<float>(p.i * g.dx_mm);
    q.y = static_cast<float>(p.j * g.dy_mm);
    q.z = static_cast<float>(p.k * g.dz_mm);
    q.intensity = p.voted ? 1.0f : 0.0f;
    cloud->push_back(q);
  }
  pcl::VoxelGrid<pcl::PointXYZI> grid;
  grid.setInputCloud(cloud);
  const float leaf = static_cast<float>(o.voxel_leaf_mm);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.setSaveLeafLayout(true);
  grid.filter(*seg->grid);
  std::vector<int> pixel_leaf(seg->pixels.size());
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) pixel_leaf[n] = grid.getCentroidIndex((*cloud)[n]);
  const auto t1 = Clock::now();

  pcl::search::KdTree<pcl::PointXYZI>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZI>);
  tree->setInputCloud(seg->grid);
  std::vector<pcl::PointIndices> clusters;
  pcl::EuclideanClusterExtraction<pcl::PointXYZI> extraction;
  extraction.setClusterTolerance(ClusterTolerance(o, g));
  extraction.setMinClusterSize(o.min_cluster_points);
  extraction.setMaxClusterSize(std::numeric_limits<int>::max());
  extraction.setSearchMethod(tree);
  extraction.setInputCloud(seg->grid);
  extraction.extract(clusters);

  seg->grid_cluster.assign(seg->grid->size(), -1);
  seg->cluster_votes.assign(clusters.size(), 0);
  seg->cluster_points.assign(clusters.size(), 0);
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    for (int index : clusters[c].indices) {
      seg->grid_cluster[static_cast<std::size_t>(index)] = static_cast<int>(c);
      ++seg->cluster_points[c];
      // Algorithm 1: a voxel votes if it holds a voted pixel.
      if ((*seg->grid)[static_cast<std::size_t>(index)].intensity > 0.0f) ++seg->cluster_votes[c];
    }
  }
  seg->pixel_cluster.resize(seg->pixels.size());
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    seg->pixel_cluster[n] = pixel_leaf[n] >= 0 ? seg->grid_cluster[static_cast<std::size_t>(pixel_leaf[n])] : -1;
  }
  t->cloud_voxel_grid_s += Seconds(t0, t1);
  t->clustering_s += Seconds(t1, Clock::now());
}

// The same two steps without PCL, as connected components on the voxel lattice (octcal's
// default, ~50× faster, same clusters):
// - voxel grid: cell = ⌊p / leaf⌋ per axis (computed in float, as PCL does), the centroid and
//   the vote (any voted pixel) of each occupied cell, cells in PCL's order (x fastest);
// - Euclidean clusters: two cells connect when their centroids are within the tolerance t.
//   Centroids of cells d cells apart are at least (d − 1)·leaf apart, so only cells within
//   r = ⌊t / leaf⌋ + 1 of each other need testing: a dense lattice of cell ids makes every test
//   one array read, and a union–find joins them. Clusters smaller than min_cluster_points are
//   dropped; the rest are ordered by size, largest first (as PCL orders them).
void ClusterPixelsGrid(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t) {
  const VolumeGeometry& g = volume.geometry();
  NeighbourReach(o, g);  // before anything is allocated
  const auto t0 = Clock::now();
  const float inverse_leaf = 1.0f / static_cast<float>(o.voxel_leaf_mm);
  auto cell_of = [&](int i, int j, int k) {
    return Eigen::Vector3i(static_cast<int>(std::floor(static_cast<float>(i * g.dx_mm) * inverse_leaf)),
                           static_cast<int>(std::floor(static_cast<float>(j * g.dy_mm) * inverse_leaf)),
                           static_cast<int>(std::floor(static_cast<float>(k * g.dz_mm) * inverse_leaf)));
  };
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(std::numeric_limits<int>::max()), hi = -lo;
  for (const ForegroundPixel& p : seg->pixels) {
    const Eigen::Vector3i c = cell_of(p.i, p.j, p.k);
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  const Eigen::Vector3i size = hi - lo + Eigen::Vector3i::Ones();
  // The dense lattice spans the foreground's box at the leaf; 4-byte ids index it.
  const std::size_t lattice_cells =
      static_cast<std::size_t>(size.x()) * static_cast<std::size_t>(size.y()) * static_cast<std::size_t>(size.z());
  RequireLatticeFits(lattice_cells, o.voxel_leaf_mm);
  auto linear = [&](const Eigen::Vector3i& c) {
    return static_cast<std::uint32_t>((static_cast<std::size_t>(c.z() - lo.z()) * static_cast<std::size_t>(size.y()) +
                                       static_cast<std::size_t>(c.y() - lo.y())) * static_cast<std::size_t>(size.x()) +
                                      static_cast<std::size_t>(c.x() - lo.x()));
  };
  // Occupied cells in lattice order (x fastest).
  std::vector<std::uint32_t> pixel_cell(seg->pixels.size());
  std::vector<std::int32_t> lattice(lattice_cells, -1);
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    const ForegroundPixel& p = seg->pixels[n];
    pixel_cell[n] = linear(cell_of(p.i, p.j, p.k));
    lattice[pixel_cell[n]] = 0;
  }
  std::int32_t cells = 0;
  for (std::int32_t& id : lattice) {
    if (id == 0) id = cells++;
  }
  std::vector<Eigen::Vector4d> sums(static_cast<std::size_t>(cells), Eigen::Vector4d::Zero());  // x, y, z, n
  std::vector<bool> voted(static_cast<std::size_t>(cells), false);
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    const ForegroundPixel& p = seg->pixels[n];
    const auto c = static_cast<std::size_t>(lattice[pixel_cell[n]]);
    sums[c] += Eigen::Vector4d(p.i * g.dx_mm, p.j * g.dy_mm, p.k * g.dz_mm, 1.0);
    voted[c] = voted[c] || p.voted;
  }
  seg->grid->resize(static_cast<std::size_t>(cells));
  std::vector<Eigen::Vector3i> cell_coord(static_cast<std::size_t>(cells));
  for (std::size_t idx = 0; idx < lattice.size(); ++idx) {
    if (lattice[idx] < 0) continue;
    const auto c = static_cast<std::size_t>(lattice[idx]);
    const auto sx = static_cast<std::size_t>(size.x()), sy = static_cast<std::size_t>(size.y());
    cell_coord[c] = Eigen::Vector3i(static_cast<int>(idx % sx), static_cast<int>((idx / sx) % sy),
                                    static_cast<int>(idx / (sx * sy)));
    pcl::PointXYZI& q = (*seg->grid)[c];
    const Eigen::Vector3d centroid = sums[c].head<3>() / sums[c].w();
    q.x = static_cast<float>(centroid.x());
    q.y = static_cast<float>(centroid.y());
    q.z = static_cast<float>(centroid.z());
    q.intensity = voted[c] ? 1.0f : 0.0f;
  }
  const auto t1 = Clock::now();

  const double tolerance = ClusterTolerance(o, g);
  const float tolerance_sq = static_cast<float>(tolerance * tolerance);
  const int r = NeighbourReach(o, g);
  std::vector<std::int32_t> parent(static_cast<std::size_t>(cells));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](std::int32_t a) {
    while (parent[static_cast<std::size_t>(a)] != a) {
      parent[static_cast<std::size_t>(a)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(a)])];
      a = parent[static_cast<std::size_t>(a)];
    }
    return a;
  };
  for (std::int32_t a = 0; a < cells; ++a) {
    const Eigen::Vector3i& ca = cell_coord[static_cast<std::size_t>(a)];
    const pcl::PointXYZI& pa = (*seg->grid)[static_cast<std::size_t>(a)];
    // The forward half of the (2r+1)³ neighbourhood: every pair is tested once.
    for (int dz = 0; dz <= r; ++dz) {
      if (ca.z() + dz >= size.z()) break;
      for (int dy = (dz == 0 ? 0 : -r); dy <= r; ++dy) {
        const int y = ca.y() + dy;
        if (y < 0 || y >= size.y()) continue;
        for (int dx = (dz == 0 && dy == 0 ? 1 : -r); dx <= r; ++dx) {
          const int x = ca.x() + dx;
          if (x < 0 || x >= size.x()) continue;
          const std::int32_t b = lattice[(static_cast<std::size_t>(ca.z() + dz) * static_cast<std::size_t>(size.y()) +
                                          static_cast<std::size_t>(y)) * static_cast<std::size_t>(size.x()) +
                                         static_cast<std::size_t>(x)];
          if (b < 0) continue;
          const pcl::PointXYZI& pb = (*seg->grid)[static_cast<std::size_t>(b)];
          const float ex = pa.x - pb.x, ey = pa.y - pb.y, ez = pa.z - pb.z;
          if (ex * ex + ey * ey + ez * ez > tolerance_sq) continue;
          const std::int32_t ra = find(a), rb = find(b);
          if (ra != rb) parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
        }
      }
    }
  }
  // Components → clusters (size ≥ min_cluster_points), largest first; ties by first cell.
  std::vector<std::int32_t> component_size(static_cast<std::size_t>(cells), 0);
  for (std::int32_t a = 0; a < cells; ++a) ++component_size[static_cast<std::size_t>(find(a))];
  std::vector<std::int32_t> roots;
  for (std::int32_t a = 0; a < cells; ++a) {
    if (find(a) == a && component_size[static_cast<std::size_t>(a)] >= o.min_cluster_points) roots.push_back(a);
  }
  std::stable_sort(roots.begin(), roots.end(), [&](std::int32_t x, std::int32_t y) {
    return component_size[static_cast<std::size_t>(x)] > component_size[static_cast<std::size_t>(y)];
  });
  std::vector<int> cluster_of_root(static_cast<std::size_t>(cells), -1);
  for (std::size_t c = 0; c < roots.size(); ++c) cluster_of_root[static_cast<std::size_t>(roots[c])] = static_cast<int>(c);
  seg->grid_cluster.assign(static_cast<std::size_t>(cells), -1);
  seg->cluster_votes.assign(roots.size(), 0);
  seg->cluster_points.assign(roots.size(), 0);
  for (std::int32_t a = 0; a < cells; ++a) {
    const int c = cluster_of_root[static_cast<std::size_t>(find(a))];
    seg->grid_cluster[static_cast<std::size_t>(a)] = c;
    if (c < 0) continue;
    ++seg->cluster_points[static_cast<std::size_t>(c)];
    if (voted[static_cast<std::size_t>(a)]) ++seg->cluster_votes[static_cast<std::size_t>(c)];
  }
  seg->pixel_cluster.resize(seg->pixels.size());
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    seg->pixel_cluster[n] = seg->grid_cluster[static_cast<std::size_t>(lattice[pixel_cell[n]])];
  }
  t->cloud_voxel_grid_s += Seconds(t0, t1);
  t->clustering_s += Seconds(t1, Clock::now());
}

// octcal's default pipeline (Clustering::kGrown): the segmentation and the clusters of
// SegmentVolume + ClusterPixelsGrid — the same thresholds, filters, contours, ellipses, votes,
// voxel-grid centroids and connectivity — for the clusters that hold votes, the only ones
// Algorithm 1 and the tip can use. The needle and the tissue's surface are a small part of the
// volume, so nothing else is filtered or read:
//   1. one pass over the volume: thresholds, artefact rows, chunk maxima (ScanVolume);
//   2. the first filtered foreground sample of every A-scan (LazyForeground), then steps 3–4;
//   3. step 5 over the foreground inside each needle ellipse's box only;
//   4. the voxel-grid cells of the voted pixels are the seeds; a breadth-first search adds
//      every cell whose centroid is within the tolerance of one already found (the test of
//      ClusterPixelsGrid), computing each cell's centroid from its pixels when first reached.
// A component is the union–find component of ClusterPixelsGrid that contains the seed, so the
// clusters with votes, their sizes, votes and order are the same; the components without
// votes are never built (NeedleDetection::clusters counts the voted ones).
bool GrownPipelineApplies(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  return o.median_kernel_px == 3 && o.gaussian_kernel_px == 3 && g.nx >= 2 && g.nz >= 2;
}

// Its memory, kept per thread between volumes (see LazyForeground::Workspace).
struct GrownWorkspace {
  VolumeScan scan;
  LazyForeground::Workspace foreground;
  std::vector<std::int32_t> lattice;  // all 0 between volumes
  std::vector<bool> artifact_rows;    // the previous volume's
};

// Steps 1–3 up to the first filtered foreground sample of every A-scan (top[j·Nx + i], −1:
// none), fused with the pass over the volume: B-scan j's tops are found as soon as it is
// scanned, while its bytes and their pages are in the caches (found afterwards, most of their
// time went to fetching them again). Its level needs its statistics without the artefact rows,
// which are only known once the whole volume is scanned, so the pass takes them to be the
// previous volume's (fixed-pattern rows stay from volume to volume); when this volume's rows
// come out different, the tops are found again at the right levels. Returns the foreground at
// the right levels: *speculative, or *refound.
LazyForeground& ScanAndFindTops(const Volume& volume, const NeedleDetectorOptions& o, GrownWorkspace* ws,
                                std::optional<LazyForeground>* speculative, std::optional<LazyForeground>* refound,
                                Segmentation* seg, std::vector<int>* top) {
  const VolumeGeometry& g = volume.geometry();
  const auto nx = static_cast<std::size_t>(g.nx), ny = static_cast<std::size_t>(g.ny);
  VolumeScan& scan = ws->scan;
  if (ws->artifact_rows.size() != static_cast<std::size_t>(g.nz)) ws->artifact_rows.assign(static_cast<std::size_t>(g.nz), false);
  ShapeScan(g, &scan);
  scan.artifact_row = ws->artifact_rows;  // the speculative foreground's mask
  speculative->emplace(volume, scan, std::vector<int>(ny, 255), &ws->foreground);
  top->assign(nx * ny, -1);
  auto find_tops = [&](LazyForeground& foreground, int j) {
    foreground.FirstForegroundOfBScan(j, top->data() + static_cast<std::size_t>(j) * nx);
  };
  const bool held = ScanVolume(volume, o.artifact_row_fraction, kArtifactLevel, o.threads, &scan, ws->artifact_rows,
                               [&](int j, double mean, double stddev) {
                                 (*speculative)->SetLevel(j, ThresholdLevel(BScanThreshold(o, mean, stddev)));
                                 find_tops(**speculative, j);
                               });
  ThresholdsFromScan(scan, o, seg);
  ws->artifact_rows = scan.artifact_row;
  if (held) return **speculative;
  std::vector<int> level;
  for (double threshold : seg->bscan_threshold) level.push_back(ThresholdLevel(threshold));
  refound->emplace(volume, scan, std::move(level), &ws->foreground);  // starts from no words
  ParallelFor(g.ny, o.threads, [&](int j) { find_tops(**refound, j); });
  return **refound;
}

void SegmentAndGrow(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t) {
  thread_local GrownWorkspace workspace;
  const VolumeGeometry& g = volume.geometry();
  NeighbourReach(o, g);  // before anything is allocated
  const auto t0 = Clock::now();
  std::vector<int> top;
  std::optional<LazyForeground> speculative, refound;
  LazyForeground& foreground = ScanAndFindTops(volume, o, &workspace, &speculative, &refound, seg, &top);
  const auto t1 = Clock::now();

  const SectionEllipses ellipses = FindNeedleEllipses(top, g, o, seg);
  // Voted pixels: every foreground pixel in the box of a needle ellipse that passes its test,
  // as its memory offset (j·Nx + i)·Nz + k, so that sorting orders them (j, i, k).
  std::vector<std::size_t> voted;
  auto collect = [&](int i0, int i1, int j0, int j1, double z_lo, double z_hi, auto&& passes) {
    const int k0 = static_cast<int>(std::floor(z_lo / g.dz_mm)), k1 = static_cast<int>(std::ceil(z_hi / g.dz_mm));
    for (int j = std::max(0, j0); j <= std::min(g.ny - 1, j1); ++j) {
      for (int i = std::max(0, i0); i <= std::min(g.nx - 1, i1); ++i) {
        foreground.ForEachForeground(i, j, k0, k1 + 1, [&](int k) {
          if (passes(i, j, k)) voted.push_back(volume.Offset(i, j, k));
        });
      }
    }
  };
  for (int j = 0; j < g.ny; ++j) {
    for (const VoteEllipse& e : ellipses.x[static_cast<std::size_t>(j)]) {
      collect(static_cast<int>(std::floor((e.cx - e.half_x) / g.dx_mm)), static_cast<int>(std::ceil((e.cx + e.half_x) / g.dx_mm)),
              j, j, e.cz - e.half_z, e.cz + e.half_z, [&](int i, int, int k) { return e.Votes(i * g.dx_mm, k * g.dz_mm); });
    }
  }
  for (int i = 0; i < g.nx; ++i) {
    for (const VoteEllipse& e : ellipses.y[static_cast<std::size_t>(i)]) {
      collect(i, i, static_cast<int>(std::floor((e.cx - e.half_x) / g.dy_mm)), static_cast<int>(std::ceil((e.cx + e.half_x) / g.dy_mm)),
              e.cz - e.half_z, e.cz + e.half_z, [&](int, int j, int k) { return e.Votes(j * g.dy_mm, k * g.dz_mm); });
    }
  }
  std::sort(voted.begin(), voted.end());
  voted.erase(std::unique(voted.begin(), voted.end()), voted.end());
  const auto t2 = Clock::now();

  // The voxel grid: cell = ⌊p / leaf⌋ per axis in float (as ClusterPixelsGrid and PCL), with the
  // pixel range of every cell per axis.
  const float inverse_leaf = 1.0f / static_cast<float>(o.voxel_leaf_mm);
  struct Axis {
    std::vector<int> cell_of;     // per pixel index
    std::vector<int> first;       // per cell: first pixel index; first[c + 1] ends it
    int cells() const { return static_cast<int>(first.size()) - 1; }
  };
  auto make_axis = [&](int n, double spacing) {
    Axis a;
    for (int p = 0; p < n; ++p) a.cell_of.push_back(static_cast<int>(std::floor(static_cast<float>(p * spacing) * inverse_leaf)));
    a.first.assign(static_cast<std::size_t>(a.cell_of.back()) + 2, n);
    for (int p = n - 1; p >= 0; --p) a.first[static_cast<std::size_t>(a.cell_of[static_cast<std::size_t>(p)])] = p;
    for (int c = a.cells() - 1; c >= 0; --c) a.first[static_cast<std::size_t>(c)] = std::min(a.first[static_cast<std::size_t>(c)], a.first[static_cast<std::size_t>(c) + 1]);
    return a;
  };
  const Axis ax = make_axis(g.nx, g.dx_mm), ay = make_axis(g.ny, g.dy_mm), az = make_axis(g.nz, g.dz_mm);
  const std::size_t sx = static_cast<std::size_t>(ax.cells()), sy = static_cast<std::size_t>(ay.cells()),
                    sz = static_cast<std::size_t>(az.cells());
  RequireLatticeFits(sx * sy * sz, o.voxel_leaf_mm);
  // Lattice of cell states: 0 = not yet computed, −1 = no foreground pixel, n + 1 = cell n,
  // kInComponent = a cell the growth below has already put in a component (it skips such a cell
  // as it skips an empty one, without reading the cell). Only the cells around the clusters are
  // touched, and set back to 0 at the end.
  constexpr std::int32_t kInComponent = -2;
  std::vector<std::int32_t>& lattice = workspace.lattice;
  if (lattice.size() < sx * sy * sz) lattice.resize(sx * sy * sz, 0);
  std::vector<std::size_t> touched;
  const struct ResetTouched {  // also when something throws: the next volume needs a clean lattice
    std::vector<std::int32_t>& lattice;
    const std::vector<std::size_t>& touched;
    ~ResetTouched() {
      for (std::size_t linear : touched) lattice[linear] = 0;
    }
  } reset_touched{lattice, touched};
  struct Cell {
    Eigen::Vector3i c;
    std::size_t linear;
    pcl::PointXYZI centroid;
    int component = -1;
  };
  std::vector<Cell> cells;
  // fn(i, j, k) for the foreground pixels of cell c in (j, i, k) order.
  auto for_each_pixel = [&](const Eigen::Vector3i& c, auto&& fn) {
    const int k_begin = az.first[static_cast<std::size_t>(c.z())], k_end = az.first[static_cast<std::size_t>(c.z()) + 1];
    for (int j = ay.first[static_cast<std::size_t>(c.y())]; j < ay.first[static_cast<std::size_t>(c.y()) + 1]; ++j) {
      for (int i = ax.first[static_cast<std::size_t>(c.x())]; i < ax.first[static_cast<std::size_t>(c.x()) + 1]; ++i) {
        foreground.ForEachForeground(i, j, k_begin, k_end, [&](int k) { fn(i, j, k); });
      }
    }
  };
  auto cell_at = [&](const Eigen::Vector3i& c) -> int {  // index into cells; −1: empty, or already in a component
    const std::size_t linear = (static_cast<std::size_t>(c.z()) * sy + static_cast<std::size_t>(c.y())) * sx + static_cast<std::size_t>(c.x());
    std::int32_t& state = lattice[linear];
    if (state != 0) return state < 0 ? -1 : state - 1;
    Eigen::Vector4d sum = Eigen::Vector4d::Zero();  // x, y, z, n in (j, i, k) order, as ClusterPixelsGrid adds them
    for_each_pixel(c, [&](int i, int j, int k) { sum += Eigen::Vector4d(i * g.dx_mm, j * g.dy_mm, k * g.dz_mm, 1.0); });
    touched.push_back(linear);
    if (sum.w() == 0.0) {
      state = -1;
      return -1;
    }
    const Eigen::Vector3d centroid = sum.head<3>() / sum.w();
    pcl::PointXYZI q;
    q.x = static_cast<float>(centroid.x());
    q.y = static_cast<float>(centroid.y());
    q.z = static_cast<float>(centroid.z());
    q.intensity = 0.0f;
    cells.push_back({c, linear, q, -1});
    state = static_cast<std::int32_t>(cells.size());
    return static_cast<int>(cells.size()) - 1;
  };
  std::vector<int> seeds;
  const std::size_t nx = static_cast<std::size_t>(g.nx), nz = static_cast<std::size_t>(g.nz);
  for (const std::size_t offset : voted) {
    const std::size_t a_scan = offset / nz;
    const int n = cell_at(Eigen::Vector3i(ax.cell_of[a_scan % nx], ay.cell_of[a_scan / nx], az.cell_of[offset % nz]));
    cells[static_cast<std::size_t>(n)].centroid.intensity = 1.0f;  // Algorithm 1: a voxel votes if it holds a voted pixel
    seeds.push_back(n);
  }
  const double tolerance = ClusterTolerance(o, g);
  const float tolerance_sq = static_cast<float>(tolerance * tolerance);
  const int r = NeighbourReach(o, g);
  const Eigen::Vector3i lattice_size(static_cast<int>(sx), static_cast<int>(sy), static_cast<int>(sz));
  // The offsets to search: along an axis, the centroids of cells d apart are at least the gap
  // between their pixel ranges apart, never less than g(d) = the smallest such gap over the
  // axis's occupied cells; offsets whose gaps alone exceed the tolerance are never tested
  // (only cells they could not connect are skipped: the components stay those of the lattice).
  auto smallest_gaps = [&](const Axis& a, double spacing) {  // g(d) for d = 0 … r
    std::vector<double> gaps(static_cast<std::size_t>(r) + 1, std::numeric_limits<double>::infinity());
    gaps[0] = 0.0;
    for (int d = 1; d <= r; ++d) {
      for (int c = 0; c + d < a.cells(); ++c) {
        const int last = a.first[static_cast<std::size_t>(c) + 1] - 1, next = a.first[static_cast<std::size_t>(c + d)];
        const bool occupied = last >= a.first[static_cast<std::size_t>(c)] &&
                              a.first[static_cast<std::size_t>(c + d) + 1] > next;
        if (occupied) gaps[static_cast<std::size_t>(d)] = std::min(gaps[static_cast<std::size_t>(d)], (next - last) * spacing);
      }
    }
    return gaps;
  };
  const std::vector<double> gap_x = smallest_gaps(ax, g.dx_mm), gap_y = smallest_gaps(ay, g.dy_mm),
                            gap_z = smallest_gaps(az, g.dz_mm);
  std::vector<Eigen::Vector3i> reach;
  for (int dz = -r; dz <= r; ++dz) {
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        if (dx == 0 && dy == 0 && dz == 0) continue;
        const double gx = gap_x[static_cast<std::size_t>(std::abs(dx))], gy = gap_y[static_cast<std::size_t>(std::abs(dy))],
                     gz = gap_z[static_cast<std::size_t>(std::abs(dz))];
        // A margin of 10⁻⁴ for the centroids' rounding to float.
        if (gx * gx + gy * gy + gz * gz <= tolerance * tolerance * (1.0 + 1e-4)) reach.emplace_back(dx, dy, dz);
      }
    }
  }
  std::vector<std::ptrdiff_t> reach_step;  // each offset as a step of the lattice's linear index
  for (const Eigen::Vector3i& d : reach) {
    reach_step.push_back((static_cast<std::ptrdiff_t>(d.z()) * static_cast<std::ptrdiff_t>(sy) + d.y()) * static_cast<std::ptrdiff_t>(sx) + d.x());
  }
  std::vector<int> component_size;
  std::vector<std::size_t> component_first;  // smallest linear index, PCL's tie order
  for (int seed : seeds) {
    if (cells[static_cast<std::size_t>(seed)].component >= 0) continue;
    const int id = static_cast<int>(component_size.size());
    component_size.push_back(0);
    component_first.push_back(std::numeric_limits<std::size_t>::max());
    std::vector<int> queue{seed};
    cells[static_cast<std::size_t>(seed)].component = id;
    lattice[cells[static_cast<std::size_t>(seed)].linear] = kInComponent;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const int a = queue[head];
      const Eigen::Vector3i ca = cells[static_cast<std::size_t>(a)].c;
      const std::size_t a_linear = cells[static_cast<std::size_t>(a)].linear;
      ++component_size.back();
      component_first.back() = std::min(component_first.back(), a_linear);
      // A cell at least r cells from every face reaches its neighbours by a step of the linear
      // index, without bounds checks; most are already known (empty or a cell).
      const bool interior = (ca.array() >= r).all() && (ca.array() < lattice_size.array() - r).all();
      for (std::size_t n = 0; n < reach.size(); ++n) {
        int b = -1;
        if (interior) {
          const std::int32_t state = lattice[static_cast<std::size_t>(static_cast<std::ptrdiff_t>(a_linear) + reach_step[n])];
          if (state < 0) continue;  // empty, or already in a component
          b = state > 0 ? state - 1 : cell_at(ca + reach[n]);
        } else {
          const Eigen::Vector3i cb = ca + reach[n];
          if ((cb.array() < 0).any() || (cb.array() >= lattice_size.array()).any()) continue;
          b = cell_at(cb);
        }
        if (b < 0 || cells[static_cast<std::size_t>(b)].component >= 0) continue;
        const pcl::PointXYZI& pa = cells[static_cast<std::size_t>(a)].centroid;
        const pcl::PointXYZI& pb = cells[static_cast<std::size_t>(b)].centroid;
        const float ex = pa.x - pb.x, ey = pa.y - pb.y, ez = pa.z - pb.z;
        if (ex * ex + ey * ey + ez * ez > tolerance_sq) continue;
        cells[static_cast<std::size_t>(b)].component = id;
        lattice[cells[static_cast<std::size_t>(b)].linear] = kInComponent;
        queue.push_back(b);
      }
    }
  }
  const auto t3 = Clock::now();

  // Components → clusters (size ≥ min_cluster_points), largest first, ties by first cell; the
  // cells of every component in lattice order; the pixels of the clusters in (j, i, k) order.
  std::vector<int> order;
  for (int c = 0; c < static_cast<int>(component_size.size()); ++c) {
    if (component_size[static_cast<std::size_t>(c)] >= o.min_cluster_points) order.push_back(c);
  }
  std::sort(order.begin(), order.end(), [&](int x, int y) {
    if (component_size[static_cast<std::size_t>(x)] != component_size[static_cast<std::size_t>(y)]) {
      return component_size[static_cast<std::size_t>(x)] > component_size[static_cast<std::size_t>(y)];
    }
    return component_first[static_cast<std::size_t>(x)] < component_first[static_cast<std::size_t>(y)];
  });
  std::vector<int> cluster_of(component_size.size(), -1);
  for (std::size_t n = 0; n < order.size(); ++n) cluster_of[static_cast<std::size_t>(order[n])] = static_cast<int>(n);
  std::vector<int> grown;
  for (int n = 0; n < static_cast<int>(cells.size()); ++n) {
    if (cells[static_cast<std::size_t>(n)].component >= 0) grown.push_back(n);
  }
  std::sort(grown.begin(), grown.end(), [&](int x, int y) { return cells[static_cast<std::size_t>(x)].linear < cells[static_cast<std::size_t>(y)].linear; });
  seg->grid->clear();
  seg->grid_cluster.clear();
  seg->cluster_votes.assign(order.size(), 0);
  seg->cluster_points.assign(order.size(), 0);
  // A cell's pixels in one A-scan are a depth range, and the ranges of different cells never
  // overlap: sorting the ranges orders the pixels, and the voted list (same order) merges in.
  struct Range {
    int j, i, k_begin, k_end, cluster;
    bool operator<(const Range& other) const {
      return std::tie(j, i, k_begin) < std::tie(other.j, other.i, other.k_begin);
    }
  };
  std::vector<Range> ranges;
  for (int n : grown) {
    const Cell& cell = cells[static_cast<std::size_t>(n)];
    const int cluster = cluster_of[static_cast<std::size_t>(cell.component)];
    seg->grid->push_back(cell.centroid);
    seg->grid_cluster.push_back(cluster);
    if (cluster < 0) continue;
    ++seg->cluster_points[static_cast<std::size_t>(cluster)];
    if (cell.centroid.intensity > 0.0f) ++seg->cluster_votes[static_cast<std::size_t>(cluster)];
    for (int j = ay.first[static_cast<std::size_t>(cell.c.y())]; j < ay.first[static_cast<std::size_t>(cell.c.y()) + 1]; ++j) {
      for (int i = ax.first[static_cast<std::size_t>(cell.c.x())]; i < ax.first[static_cast<std::size_t>(cell.c.x()) + 1]; ++i) {
        ranges.push_back({j, i, az.first[static_cast<std::size_t>(cell.c.z())], az.first[static_cast<std::size_t>(cell.c.z()) + 1], cluster});
      }
    }
  }
  std::sort(ranges.begin(), ranges.end());
  seg->pixels.clear();
  seg->pixel_cluster.clear();
  auto next_voted = voted.begin();
  for (const Range& range : ranges) {
    foreground.ForEachForeground(range.i, range.j, range.k_begin, range.k_end, [&](int k) {
      const std::size_t pixel = volume.Offset(range.i, range.j, k);
      while (next_voted != voted.end() && *next_voted < pixel) ++next_voted;
      const bool is_voted = next_voted != voted.end() && *next_voted == pixel;
      seg->pixels.push_back({static_cast<std::uint16_t>(range.i), static_cast<std::uint16_t>(range.j), static_cast<std::uint16_t>(k), is_voted});
      seg->pixel_cluster.push_back(range.cluster);
    });
  }
  t->threshold_filter_s += Seconds(t0, t1);
  t->contours_ellipses_s += Seconds(t1, t2);
  t->clustering_s += Seconds(t2, t3);
  t->cloud_voxel_grid_s += Seconds(t3, Clock::now());
}

// Width of a cluster across its main axis: 4σ along the second principal axis of its
// voxel-grid points' en-face positions.
double LateralWidth(const Segmentation& seg, int cluster) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int n = 0;
  for (std::size_t k = 0; k < seg.grid->size(); ++k) {
    if (seg.grid_cluster[k] != cluster) continue;
    mean += Eigen::Vector2d((*seg.grid)[k].x, (*seg.grid)[k].y);
    ++n;
  }
  if (n < 3) return 0.0;
  mean /= n;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (std::size_t k = 0; k < seg.grid->size(); ++k) {
    if (seg.grid_cluster[k] != cluster) continue;
    const Eigen::Vector2d d = Eigen::Vector2d((*seg.grid)[k].x, (*seg.grid)[k].y) - mean;
    scatter += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter / n);
  return 4.0 * std::sqrt(std::max(0.0, eig.eigenvalues()[0]));
}

// ---------------------------------------------------------------------------------------------
// Tip localisation.

struct SurfaceSample {
  int i, j;
  Eigen::Vector3d p_raw;  // mm
  Eigen::Vector3d p;      // corrected mm (= raw without a model)
};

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
    while (k < std::min(g.nz - 1, k_top + 4) && (a[k] <= threshold || seg.artifact_row[static_cast<std::size_t>(k)])) ++k;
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

// The footprint near the tip, in en-face coordinates (s along the axis, v across it). A
// cylinder of radius R cut by a plane at slope k to its axis (a bevel, up or down) is seen from
// above with half-width h(s) = √(2Ru − u²), u = min(R, k·(s₀ − s)) for s < s₀ and 0 beyond:
// a chord of the cross-section at height u. Every A-scan of the window is a sample of that
// shape, in (label 1) or out (label 0); a sigmoid of width τ makes the fit differentiable.
// Residual: label − σ((h(s) − |v − v_c|) / τ). All the window's residuals are one cost function
// (one block of ~10³ rows instead of ~10³ blocks of one: Ceres's per-block work was most of the fit).
struct WindowSample {
  double s, v;
  bool in;
};

struct FootprintCost {
  FootprintCost(const std::vector<WindowSample>& samples, double tau_mm) : window(samples), tau(tau_mm) {}
  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    using std::abs;
    using std::exp;
    using std::sqrt;
    const T* shape = parameters[0];  // s₀, log k, v_c, R
    const T R = shape[3], k = exp(shape[1]);
    for (std::size_t n = 0; n < window.size(); ++n) {
      const WindowSample& w = window[n];
      T u = k * (shape[0] - T(w.s));
      if (u > R) u = R;
      const T h2 = T(2.0) * R * u - u * u;
      const T h = h2 > T(1e-12) ? sqrt(h2) : T(0.0);
      const T d = h - abs(T(w.v) - shape[2]);
      residuals[n] = T(w.in ? 1.0 : 0.0) - T(1.0) / (T(1.0) + exp(-d / T(tau)));
    }
    return true;
  }
  const std::vector<WindowSample>& window;
  double tau;
};

struct FootprintFit {
  double s0 = 0.0, v_c = 0.0, slope = 0.0, radius = 0.0, rms = 0.0;
  bool ok = false;
};

FootprintFit FitFootprint(const std::vector<WindowSample>& window, double s_max, double tau,
                          double length) {
  FootprintFit fit;
  std::vector<double> v_in;
  for (const WindowSample& w : window) {
    if (w.in) v_in.push_back(w.v);
  }
  if (v_in.size() < 8) return fit;
  std::sort(v_in.begin(), v_in.end());
  const double v_c = v_in[v_in.size() / 2];
  double h_max = 0.0;
  for (const WindowSample& w : window) {
    if (w.in) h_max = std::max(h_max, std::abs(w.v - v_c));
  }
  // Start: the bevel reaching full width at the window's far end.
  double shape[4] = {s_max + 0.25 * tau, std::log(h_max / length), v_c, h_max};
  ceres::Problem problem;
  auto* cost = new ceres::DynamicAutoDiffCostFunction<FootprintCost, 4>(new FootprintCost(window, tau));
  cost->AddParameterBlock(4);
  cost->SetNumResiduals(static_cast<int>(window.size()));
  problem.AddResidualBlock(cost, nullptr, shape);
  problem.SetParameterLowerBound(shape, 0, s_max - length);
  problem.SetParameterUpperBound(shape, 0, s_max + length);
  problem.SetParameterLowerBound(shape, 3, 0.5 * h_max);
  problem.SetParameterUpperBound(shape, 3, 2.0 * h_max);
  ceres::Solver::Options options;
  // Four parameters over ~10³ residuals: the 4×4 normal equations, not a QR of the Jacobian.
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  options.max_num_iterations = 200;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable()) return fit;
  fit.s0 = shape[0];
  fit.slope = std::exp(shape[1]);
  fit.v_c = shape[2];
  fit.radius = shape[3];
  fit.rms = std::sqrt(2.0 * summary.final_cost / static_cast<double>(window.size()));
  fit.ok = true;
  return fit;
}

Eigen::Vector3d DirectionVector(InsertionDirection d) {
  switch (d) {
    case InsertionDirection::kPlusX: return Eigen::Vector3d::UnitX();
    case InsertionDirection::kMinusX: return -Eigen::Vector3d::UnitX();
    case InsertionDirection::kPlusY: return Eigen::Vector3d::UnitY();
    case InsertionDirection::kMinusY: return -Eigen::Vector3d::UnitY();
  }
  return Eigen::Vector3d::UnitY();
}

// Distance of a raw point to the nearest face of the scanned box (lateral or depth).
double EdgeDistance(const VolumeGeometry& g, const Eigen::Vector3d& p_raw) {
  const Eigen::Vector3d e = g.Extent_mm();
  return std::min({p_raw.x(), e.x() - p_raw.x(), p_raw.y(), e.y() - p_raw.y(), p_raw.z(),
                   e.z() - p_raw.z()});
}

void LocateTipPaper(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                    const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  const InsertionDirection d = *o.insertion_direction;
  const bool along_y = d == InsertionDirection::kPlusY || d == InsertionDirection::kMinusY;
  const bool positive = d == InsertionDirection::kPlusY || d == InsertionDirection::kPlusX;
  // The needle's first B-scan (slice) for the insertion direction, on the voxel grid.
  int best_slice = positive ? std::numeric_limits<int>::min() : std::numeric_limits<int>::max();
  auto slice_of = [&](const pcl::PointXYZI& q) {
    return static_cast<int>(std::lround(along_y ? q.y / g.dy_mm : q.x / g.dx_mm));
  };
  for (std::size_t n = 0; n < seg.grid->size(); ++n) {
    if (seg.grid_cluster[n] != needle) continue;
    const int s = slice_of((*seg.grid)[n]);
    best_slice = positive ? std::max(best_slice, s) : std::min(best_slice, s);
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  for (std::size_t n = 0; n < seg.grid->size(); ++n) {
    if (seg.grid_cluster[n] != needle || slice_of((*seg.grid)[n]) != best_slice) continue;
    const pcl::PointXYZI& q = (*seg.grid)[n];
    sum += Eigen::Vector3d(q.x, q.y, q.z);
    ++count;
  }
  r->tip_raw_mm = sum / std::max(1, count);
  r->tip_mm = fan ? fan->Correct(r->tip_raw_mm) : r->tip_raw_mm;
  r->insertion_direction = d;
  r->edge_distance_mm = EdgeDistance(g, r->tip_raw_mm);
  const int last = along_y ? g.ny - 1 : g.nx - 1;
  if ((positive && best_slice >= last) || (!positive && best_slice <= 0)) {
    r->status = "tip out of view";
    r->message = "the needle reaches the field's edge in the insertion direction";
    return;
  }
  r->status = "ok";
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
    r->status = "needle too steep";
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
    r->status = "tip out of view";
    r->message = "the needle crosses the field from edge to edge";
    return false;
  } else if (max_end_at_edge) {
    flip = true;
  } else if (!min_end_at_edge) {
    if (!o.insertion_direction) {
      r->status = "tip ambiguous";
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
  return std::abs(axis.x()) > std::abs(axis.y()) ? (axis.x() > 0 ? InsertionDirection::kPlusX : InsertionDirection::kMinusX)
                                                 : (axis.y() > 0 ? InsertionDirection::kPlusY : InsertionDirection::kMinusY);
}

void LocateTipAxis(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                   const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  const std::vector<SurfaceSample> surface = NeedleSurface(volume, seg, needle, fan);
  r->footprint_a_scans = static_cast<int>(surface.size());
  if (surface.size() < 20) {
    r->status = "no needle";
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
  const double z_window = fan ? fan->Correct(g.RawPoint_mm(0.5 * (g.nx - 1), 0.5 * (g.ny - 1), z_ref / g.dz_mm)).z() : z_ref;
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
  const int i_lo = std::max(0, static_cast<int>(std::floor(lo.x())) - 2), i_hi = std::min(g.nx - 1, static_cast<int>(std::ceil(hi.x())) + 2);
  const int j_lo = std::max(0, static_cast<int>(std::floor(lo.y())) - 2), j_hi = std::min(g.ny - 1, static_cast<int>(std::ceil(hi.y())) + 2);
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
  const FootprintFit fit = FitFootprint(window, s_max, 0.3 * std::min(g.dx_mm, g.dy_mm), o.taper_fit_length_mm);
  if (!fit.ok) {
    r->status = "no needle";
    r->message = "too few footprint A-scans near the needle's end to fit its shape";
    return;
  }
  r->taper_slope = fit.slope;
  r->taper_rms_residual_mm = fit.rms;

  // Depth at the tip: a plane z = z₀ + g_s (s − s₀) + g_v (v − v_c) through the surface points
  // of the window, evaluated at (s₀, v_c).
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
    A(row, 2) = v_of(local[n]) - fit.v_c;
    z(row) = local[n].z();
  }
  const Eigen::Vector3d plane = A.colPivHouseholderQr().solve(z);
  const Eigen::Vector2d tip_xy = fit.s0 * axis_xy + fit.v_c * across;
  const Eigen::Vector3d tip(tip_xy.x(), tip_xy.y(), plane[0]);
  r->axis = axis;
  r->tip_mm = tip;
  r->tip_raw_mm = fan ? fan->Distort(tip) : tip;
  r->edge_distance_mm = EdgeDistance(g, r->tip_raw_mm);
  if (r->edge_distance_mm < o.edge_margin_mm) {
    r->status = "tip out of view";
    r->message = "the tip is within " + std::to_string(o.edge_margin_mm) + " mm of the field's edge";
    return;
  }
  // Report the insertion direction found: the lateral axis closest to the needle's.
  r->insertion_direction = NearestInsertionDirection(axis);
  r->status = "ok";
}

// The needle's voxels for the end method: its cluster's pixels grown, 26-connected, over the raw
// voxels above their B-scan's threshold (outside artefact rows). The median filter erodes
// structures under its kernel's width, and at coarse lateral spacings (47 µm on the real data)
// the tip's last A-scans are that thin. Empty if the growth runs into more than
// `max_growth` × the cluster's pixels (the needle then touches something).
std::vector<std::array<int, 3>> GrownNeedleVoxels(const Volume& volume, const Segmentation& seg, int needle,
                                                  double max_growth) {
  const VolumeGeometry& g = volume.geometry();
  const std::uint8_t* data = volume.data<std::uint8_t>();
  std::vector<bool> seen(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny) * static_cast<std::size_t>(g.nz));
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
    r->status = "needle touches tissue";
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
    r->status = "tip out of view";
    r->message = "the needle's last " + std::to_string(o.end_window_mm) + " mm reach the field's edge";
    return;
  }
  r->status = "ok";
}

// Least-squares sphere |p − c| = r.
struct SphereResidual {
  explicit SphereResidual(const Eigen::Vector3d& point) : p(point) {}
  template <typename T>
  bool operator()(const T* centre, const T* radius, T* residual) const {
    const T dx = T(p.x()) - centre[0], dy = T(p.y()) - centre[1], dz = T(p.z()) - centre[2];
    residual[0] = ceres::sqrt(dx * dx + dy * dy + dz * dz) - radius[0];
    return true;
  }
  Eigen::Vector3d p;
};

// RANSAC sphere with the radius prior (PCL's sphere model). Returns false if no sphere has
// enough inliers or the sphere is not under its cap (the ball is seen from above).
bool RansacSphere(const std::vector<Eigen::Vector3d>& points, const NeedleDetectorOptions& o,
                  Eigen::Vector3d* centre, double* radius, std::vector<int>* inliers) {
  // No sphere is a status (reported by the caller), not a console message from PCL.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : points) {
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  }
  // PCL's RANSAC over its sphere model, called as pcl::SACSegmentation does (without
  // libpcl_segmentation, see the includes).
  auto model = std::make_shared<pcl::SampleConsensusModelSphere<pcl::PointXYZ>>(cloud);
  model->setRadiusLimits(o.ball_radius_mm - o.ball_radius_tolerance_mm, o.ball_radius_mm + o.ball_radius_tolerance_mm);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, o.ransac_distance_mm);
  ransac.setMaxIterations(5000);
  ransac.setProbability(0.999);
  if (!ransac.computeModel()) return false;
  pcl::PointIndices found;
  ransac.getInliers(found.indices);
  Eigen::VectorXf coefficients;
  ransac.getModelCoefficients(coefficients);
  // PCL's own least-squares refinement of the sphere, and the inliers selected again by it:
  // the paper's method. octcal's refines the cap's inliers itself (LocateBall).
  if (o.method == TipMethod::kPaper) {
    Eigen::VectorXf refined;
    model->optimizeModelCoefficients(found.indices, coefficients, refined);
    coefficients = refined;
    model->selectWithinDistance(coefficients, o.ransac_distance_mm, found.indices);
  }
  if (coefficients.size() < 4 || found.indices.size() < 30) return false;
  *centre = Eigen::Vector3d(coefficients[0], coefficients[1], coefficients[2]);
  *radius = coefficients[3];
  *inliers = found.indices;
  // A ball shows a cap: its inliers cover a disc seen from above (4σ across ≥ the radius),
  // where a sphere matched to a patch of the needle's cylinder covers only a strip.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int n : found.indices) mean += points[static_cast<std::size_t>(n)];
  mean /= static_cast<double>(found.indices.size());
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (int n : found.indices) {
    const Eigen::Vector2d d = (points[static_cast<std::size_t>(n)] - mean).head<2>();
    scatter += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter / static_cast<double>(found.indices.size()));
  const double narrow_extent = 4.0 * std::sqrt(std::max(0.0, eig.eigenvalues()[0]));
  return centre->z() > mean.z() &&  // z grows downward: the centre lies below the visible cap
         narrow_extent >= o.ball_radius_mm;
}

void LocateBall(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  // The ball may be its own cluster beside the needle's: try every cluster that holds votes
  // (tissue holds none) and keep the sphere with most inliers.
  std::vector<Eigen::Vector3d> points;
  Eigen::Vector3d centre;
  double radius = 0.0;
  std::vector<int> inliers;
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (static_cast<int>(c) != needle && seg.cluster_votes[c] < std::max(1, o.min_needle_votes / 3)) continue;
    std::vector<Eigen::Vector3d> candidate;
    if (o.method == TipMethod::kPaper) {
      // The paper: the cluster's voxel-grid points (raw), the centre corrected afterwards.
      for (std::size_t n = 0; n < seg.grid->size(); ++n) {
        if (seg.grid_cluster[n] != static_cast<int>(c)) continue;
        const pcl::PointXYZI& q = (*seg.grid)[n];
        candidate.emplace_back(q.x, q.y, q.z);
      }
    } else {
      // octcal: the sub-sample top surface, corrected, then a least-squares refinement.
      for (const SurfaceSample& s : NeedleSurface(volume, seg, static_cast<int>(c), fan)) candidate.push_back(s.p);
    }
    Eigen::Vector3d candidate_centre;
    double candidate_radius = 0.0;
    std::vector<int> candidate_inliers;
    if (RansacSphere(candidate, o, &candidate_centre, &candidate_radius, &candidate_inliers) &&
        candidate_inliers.size() > inliers.size()) {
      points = std::move(candidate);
      centre = candidate_centre;
      radius = candidate_radius;
      inliers = std::move(candidate_inliers);
    }
  }
  // Coverage: a ball's cap (within 45° of the beam) fills the A-scans under it; a sphere
  // matched to some curved patch of the needle leaves most of them empty.
  if (!inliers.empty()) {
    const double a = radius * std::sin(3.14159265358979323846 / 4.0);
    std::set<std::pair<int, int>> covered;
    for (int n : inliers) {
      const Eigen::Vector3d& p = points[static_cast<std::size_t>(n)];
      if ((p - centre).head<2>().norm() < a) {
        covered.insert({static_cast<int>(std::lround(p.x() / g.dx_mm)), static_cast<int>(std::lround(p.y() / g.dy_mm))});
      }
    }
    const double disc_a_scans = 3.14159265358979323846 * a * a / (g.dx_mm * g.dy_mm);
    if (static_cast<double>(covered.size()) < o.ball_min_cap_coverage * disc_a_scans) inliers.clear();
  }
  if (inliers.empty()) {
    r->status = "no ball";
    r->message = "RANSAC found no sphere of radius " + std::to_string(o.ball_radius_mm) + " ± " +
                 std::to_string(o.ball_radius_tolerance_mm) + " mm under a visible cap";
    return;
  }
  r->ball_inlier_ratio = static_cast<double>(inliers.size()) / static_cast<double>(points.size());
  if (o.method == TipMethod::kPaper) {
    r->tip_raw_mm = centre;
    r->tip_mm = fan ? fan->Correct(centre) : centre;
    r->ball_radius_mm = radius;
  } else {
    // Only the cap facing the beam: on steep flanks the beam's width smears the surface
    // outwards and downwards (by several µm at 60°), which would bias the centre down.
    const double min_cos = std::cos(o.ball_cap_max_angle_deg * 3.14159265358979323846 / 180.0);
    std::vector<int> cap;
    for (int n : inliers) {
      if ((centre.z() - points[static_cast<std::size_t>(n)].z()) / radius >= min_cos) cap.push_back(n);
    }
    if (cap.size() < 30) cap = inliers;
    inliers = cap;
    double c[3] = {centre.x(), centre.y(), centre.z()};
    ceres::Problem problem;
    for (int n : inliers) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SphereResidual, 1, 3, 1>(
                                   new SphereResidual(points[static_cast<std::size_t>(n)])),
                               new ceres::HuberLoss(0.5 * o.ransac_distance_mm), c, &radius);
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    r->tip_mm = Eigen::Vector3d(c[0], c[1], c[2]);
    r->tip_raw_mm = fan ? fan->Distort(r->tip_mm) : r->tip_mm;
    r->ball_radius_mm = radius;
    double sum = 0.0;
    for (int n : inliers) sum += std::pow((points[static_cast<std::size_t>(n)] - r->tip_mm).norm() - radius, 2);
    r->ball_rms_residual_mm = std::sqrt(sum / static_cast<double>(inliers.size()));
  }
  r->edge_distance_mm = EdgeDistance(g, r->tip_raw_mm);
  r->status = "ok";
}

}  // namespace

std::optional<TipMethod> ParseTipMethod(const std::string& name) {
  if (name == "paper") return TipMethod::kPaper;
  if (name == "axis") return TipMethod::kAxis;
  if (name == "end") return TipMethod::kEnd;
  return std::nullopt;
}

std::optional<InsertionDirection> ParseInsertionDirection(const std::string& name) {
  if (name == "+x") return InsertionDirection::kPlusX;
  if (name == "-x") return InsertionDirection::kMinusX;
  if (name == "+y") return InsertionDirection::kPlusY;
  if (name == "-y") return InsertionDirection::kMinusY;
  return std::nullopt;
}

std::string ToString(TipMethod m) {
  switch (m) {
    case TipMethod::kPaper: return "paper";
    case TipMethod::kAxis: return "axis";
    case TipMethod::kEnd: return "end";
  }
  return "?";
}

std::optional<Clustering> ParseClustering(const std::string& name) {
  if (name == "grown") return Clustering::kGrown;
  if (name == "grid") return Clustering::kGrid;
  if (name == "pcl") return Clustering::kPcl;
  return std::nullopt;
}

std::string ToString(Clustering c) {
  switch (c) {
    case Clustering::kGrown: return "grown";
    case Clustering::kGrid: return "grid";
    case Clustering::kPcl: return "pcl";
  }
  return "grown";
}

std::string ToString(InsertionDirection d) {
  switch (d) {
    case InsertionDirection::kPlusX: return "+x";
    case InsertionDirection::kMinusX: return "-x";
    case InsertionDirection::kPlusY: return "+y";
    case InsertionDirection::kMinusY: return "-y";
  }
  return "?";
}

bool NeedleDetectorOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  if (method == TipMethod::kPaper && !ball && !insertion_direction) {
    why << "the paper's tip method needs the insertion direction (+x, -x, +y or -y)";
  } else if (!(needle_diameter_mm > 0.0 && needle_diameter_mm < 5.0)) {
    why << "needle_diameter_mm = " << needle_diameter_mm << " is outside (0, 5)";
  } else if (!(threshold_k >= 0.0 && threshold_k < 20.0)) {
    why << "threshold_k = " << threshold_k << " is outside [0, 20)";
  } else if (median_kernel_px < 1 || median_kernel_px % 2 == 0 || median_kernel_px > 15 ||
             gaussian_kernel_px < 1 || gaussian_kernel_px % 2 == 0 || gaussian_kernel_px > 15) {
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
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

NeedleDetection DetectNeedle(const Volume& volume, const std::optional<FanModel>& distortion,
                             const NeedleDetectorOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("needle detector: " + error);
  if (volume.type() != VoxelType::kUint8) {
    throw std::invalid_argument("needle detector: volume is " + ToString(volume.type()) +
                                "; convert it to uint8 first");
  }
  if (distortion && !distortion->IsValid(&error)) throw std::invalid_argument("distortion: " + error);
  const auto start = Clock::now();
  const VolumeGeometry& g = volume.geometry();
  NeedleDetection r;
  Segmentation seg;
  seg.bscan_threshold.assign(static_cast<std::size_t>(g.ny), 0.0);
  if (options.clustering == Clustering::kGrown && GrownPipelineApplies(options, g)) {
    SegmentAndGrow(volume, options, &seg, &r.timings);
  } else {
    SegmentVolume(volume, options, &seg, &r.timings);
    if (!seg.pixels.empty()) {
      if (options.clustering == Clustering::kPcl) ClusterPixelsPcl(volume, options, &seg, &r.timings);
      else ClusterPixelsGrid(volume, options, &seg, &r.timings);
    }
  }
  r.artifact_rows = static_cast<int>(std::count(seg.artifact_row.begin(), seg.artifact_row.end(), true));
  r.ellipses_fitted = seg.ellipses.fitted;
  r.needle_ellipses = seg.ellipses.needle;
  r.needle_ellipse_list = seg.ellipses.list;
  r.ellipse_rms_residual_mm =
      seg.ellipses.residual_count > 0 ? std::sqrt(seg.ellipses.sq_residual_sum / seg.ellipses.residual_count) : 0.0;
  r.clusters = static_cast<int>(seg.cluster_votes.size());
  for (std::size_t n = 0; n < seg.grid->size(); ++n) {
    const pcl::PointXYZI& q = (*seg.grid)[n];
    r.cloud.push_back({Eigen::Vector3f(q.x, q.y, q.z), seg.grid_cluster[n], q.intensity > 0.0f});
  }

  // Algorithm 1: the needle is the cluster with most votes.
  const auto tip_start = Clock::now();
  int needle = -1;
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (needle < 0 || seg.cluster_votes[c] > seg.cluster_votes[static_cast<std::size_t>(needle)]) needle = static_cast<int>(c);
  }
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (static_cast<int>(c) != needle) r.second_cluster_votes = std::max(r.second_cluster_votes, seg.cluster_votes[c]);
  }
  if (needle >= 0) {
    r.needle_votes = seg.cluster_votes[static_cast<std::size_t>(needle)];
    r.needle_cluster_points = seg.cluster_points[static_cast<std::size_t>(needle)];
  }
  if (needle < 0 || r.needle_votes < options.min_needle_votes) {
    r.status = "no needle";
    r.message = "no cluster has at least " + std::to_string(options.min_needle_votes) + " needle votes (best: " +
                std::to_string(r.needle_votes) + ")";
  } else if (r.second_cluster_votes >= options.ambiguous_vote_ratio * r.needle_votes) {
    r.status = "two needle-like clusters";
    r.message = "clusters with " + std::to_string(r.needle_votes) + " and " + std::to_string(r.second_cluster_votes) +
                " votes";
  } else if (r.needle_votes < options.min_voted_fraction * r.needle_cluster_points) {
    r.status = "needle touches tissue";
    r.message = "only " + std::to_string(r.needle_votes) + " of the needle cluster's " +
                std::to_string(r.needle_cluster_points) + " voxels look like needle: it has merged with other structures";
  } else if (const double width = LateralWidth(seg, needle); width > options.max_width_diameters * options.needle_diameter_mm) {
    r.status = "needle touches tissue";
    r.message = "the needle's cluster spreads " + std::to_string(width) +
                " mm across its axis: it has merged with other structures";
  } else if (options.ball) {
    LocateBall(volume, seg, needle, options, distortion, &r);
  } else if (options.method == TipMethod::kPaper) {
    LocateTipPaper(volume, seg, needle, options, distortion, &r);
  } else if (options.method == TipMethod::kEnd) {
    LocateTipEnd(volume, seg, needle, options, distortion, &r);
  } else {
    LocateTipAxis(volume, seg, needle, options, distortion, &r);
  }
  const auto end = Clock::now();
  r.timings.tip_s = Seconds(tip_start, end);
  r.timings.total_s = Seconds(start, end);
  return r;
}

}  // namespace octcal
