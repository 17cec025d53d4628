#pragma once

/// @file
/// The detector's segmentation (paper §III-B), and what the later stages read of it. Per
/// B-scan j:
///   1. threshold T_j = mean_j + k·std_j of the B-scan (adaptive, after Roodaki et al.), never
///      below `min_threshold_grey`; depth rows bright in most A-scans (fixed-pattern artefacts
///      inside the scanner) are ignored;
///   2. median filter, then Gaussian filter, of the binary image (kernels ≪ the needle);
///   3–5. contours, ellipses and votes (section_ellipses.h).
/// SegmentVolume does it as the paper does, over the whole volume; grown_segmentation.h gives
/// the same result for the parts of the volume that can hold the needle.

#include <chrono>
#include <cstdint>
#include <vector>

#include "common/detection/foreground.h"
#include "common/detection/needle_detector.h"
#include "common/detection/section_ellipses.h"
#include "common/volume/volume.h"

namespace octcal::detection {

using Clock = std::chrono::steady_clock;
inline double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

/// A foreground pixel (voxel (i, j, k)) and its vote. 8 bytes: a full-size volume has millions
/// of foreground pixels (the tissue's speckle).
struct ForegroundPixel {
  std::uint16_t i, j, k;  ///< VolumeGeometry caps every axis at 16384.
  bool voted;
};

/// A voxel-grid point: the centroid (raw mm, in float as PCL computes it) of the foreground
/// pixels in one cell of leaf `voxel_leaf_mm`, and whether any of them voted (Algorithm 1).
struct GridPoint {
  float x, y, z;
  bool voted;
};

/// The segmentation and the clusters, as every pipeline leaves them for the tip locators.
struct Segmentation {
  std::vector<ForegroundPixel> pixels;             ///< In (j, i, k) order, every pipeline.
  std::vector<int> pixel_cluster;                  ///< Per pixel, −1 = none.
  std::vector<double> bscan_threshold;             ///< T_j.
  std::vector<bool> artifact_row;                  ///< Per depth sample.
  std::vector<GridPoint> grid;                     ///< The voxel grid (the grown pipeline: its clusters' cells only).
  std::vector<int> grid_cluster;                   ///< Per voxel-grid point, −1 = none.
  std::vector<int> cluster_votes, cluster_points;  ///< Per cluster, largest first.
  EllipseTally ellipses;
};

/// A depth row is a fixed-pattern artefact if it is at least this bright in most A-scans.
inline constexpr double kArtifactLevel = 128.0;

/// Step 1: T_j = max(min_threshold_grey, mean_j + k·std_j), and the integer level that
/// cv::threshold compares with (v > ⌊T_j⌋).
double BScanThreshold(const NeedleDetectorOptions& o, double mean, double stddev);
int ThresholdLevel(double threshold);

/// The artefact rows and every B-scan's T_j from the scan (its mean and deviation are
/// cv::meanStdDev's to the bit) into seg.
void ThresholdsFromScan(const VolumeScan& scan, const NeedleDetectorOptions& o, Segmentation* seg);

/// Steps 1–5 over the whole volume, as the paper does them: every B-scan filtered, every
/// foreground pixel listed with its vote.
void SegmentVolume(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t);

/// Width of a cluster across its main axis: 4σ along the second principal axis of its
/// voxel-grid points' en-face positions.
double LateralWidth(const Segmentation& seg, int cluster);

}  // namespace octcal::detection
