#include "common/detection/segmentation.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "common/parallel/parallel_for.h"

namespace octcal::detection {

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
  for (std::size_t j = 0; j < scan.mean.size(); ++j)
    seg->bscan_threshold[j] = BScanThreshold(o, scan.mean[j], scan.stddev[j]);
}

namespace {

// Step 1 for every B-scan from one pass over the volume, into *scan (its memory reused) and seg.
void ScanAndThreshold(const Volume& volume, const NeedleDetectorOptions& o, VolumeScan* scan, Segmentation* seg) {
  ScanVolume(volume, o.artifact_row_fraction, kArtifactLevel, o.threads, scan);
  ThresholdsFromScan(*scan, o, seg);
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

int FirstForeground(const cv::Mat& binary, int row) {
  const std::uint8_t* p = binary.ptr<std::uint8_t>(row);
  for (int k = 0; k < binary.cols; ++k) {
    if (p[k]) return k;
  }
  return -1;
}

}  // namespace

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
    foreground[static_cast<std::size_t>(j)] =
        static_cast<std::size_t>(cv::countNonZero(binary[static_cast<std::size_t>(j)]));
  });
  auto t1 = Clock::now();
  std::vector<int> top(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny));
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      top[static_cast<std::size_t>(j) * static_cast<std::size_t>(g.nx) + static_cast<std::size_t>(i)] =
          FirstForeground(binary[static_cast<std::size_t>(j)], i);
    }
  }
  const SectionEllipses ellipses = FindNeedleEllipses(top, g, o, &seg->ellipses);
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

// Width of a cluster across its main axis: 4σ along the second principal axis of its
// voxel-grid points' en-face positions.
double LateralWidth(const Segmentation& seg, int cluster) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  int n = 0;
  for (std::size_t k = 0; k < seg.grid.size(); ++k) {
    if (seg.grid_cluster[k] != cluster) continue;
    mean += Eigen::Vector2d(seg.grid[k].x, seg.grid[k].y);
    ++n;
  }
  if (n < 3) return 0.0;
  mean /= n;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (std::size_t k = 0; k < seg.grid.size(); ++k) {
    if (seg.grid_cluster[k] != cluster) continue;
    const Eigen::Vector2d d = Eigen::Vector2d(seg.grid[k].x, seg.grid[k].y) - mean;
    scatter += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter / n);
  return 4.0 * std::sqrt(std::max(0.0, eig.eigenvalues()[0]));
}

}  // namespace octcal::detection
