#include "common/detection/foreground.h"

#include <cmath>
#include <filesystem>
#include <random>
#include <string>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "common/io/dataset.h"
#include "common/io/nrrd.h"
#include "common/simulation/simulated_world.h"

namespace octcal {
namespace {

// The paper pipeline's steps 1–2 on one B-scan, straight from OpenCV (as the full detector
// runs them): artefact rows to 0, cv::meanStdDev, cv::threshold, cv::medianBlur, cv::GaussianBlur
// and > 127.
struct Reference {
  double mean, stddev;
  int level;
  cv::Mat filtered;  // row i = A-scan, column k = depth
};
Reference OpenCvForeground(const Volume& v, int j, const std::vector<bool>& artifact_row, double k_sigma) {
  cv::Mat image = v.BScan(j).clone();
  for (int k = 0; k < image.cols; ++k) {
    if (artifact_row[static_cast<std::size_t>(k)]) image.col(k).setTo(0);
  }
  cv::Scalar mean, stddev;
  cv::meanStdDev(image, mean, stddev);
  Reference r{mean[0], stddev[0], static_cast<int>(std::floor(mean[0] + k_sigma * stddev[0])), cv::Mat()};
  cv::threshold(image, r.filtered, mean[0] + k_sigma * stddev[0], 255, cv::THRESH_BINARY);
  cv::medianBlur(r.filtered, r.filtered, 3);
  cv::GaussianBlur(r.filtered, r.filtered, cv::Size(3, 3), 0);
  cv::threshold(r.filtered, r.filtered, 127, 255, cv::THRESH_BINARY);
  return r;
}

// Brute force over every voxel: the rows bright in more than `fraction` of the A-scans, ±2.
std::vector<bool> ArtifactRows(const Volume& v, double fraction, int level) {
  const VolumeGeometry& g = v.geometry();
  std::vector<bool> rows(static_cast<std::size_t>(g.nz), false);
  for (int k = 0; k < g.nz; ++k) {
    int bright = 0;
    for (int j = 0; j < g.ny; ++j) {
      for (int i = 0; i < g.nx; ++i) bright += v.data<std::uint8_t>()[v.Offset(i, j, k)] >= level;
    }
    if (bright > fraction * g.nx * g.ny) {
      for (int kk = std::max(0, k - 2); kk <= std::min(g.nz - 1, k + 2); ++kk)
        rows[static_cast<std::size_t>(kk)] = true;
    }
  }
  return rows;
}

// Every word of every A-scan, every first foreground sample, and the statistics, against OpenCV.
void ExpectSameAsOpenCv(const Volume& v, const std::string& what, LazyForeground::Workspace* workspace,
                        int threads = 1) {
  const VolumeGeometry& g = v.geometry();
  const double k_sigma = 2.0;
  const VolumeScan scan = ScanVolume(v, 0.9, 128.0, threads);
  const std::vector<bool> artifacts = ArtifactRows(v, 0.9, 128);
  ASSERT_EQ(scan.artifact_row, artifacts) << what;
  std::vector<Reference> reference;
  std::vector<int> level;
  for (int j = 0; j < g.ny; ++j) {
    reference.push_back(OpenCvForeground(v, j, artifacts, k_sigma));
    // Exactly cv::meanStdDev's doubles: the threshold must fall on the same integer.
    EXPECT_EQ(scan.mean[static_cast<std::size_t>(j)], reference.back().mean) << what << ", B-scan " << j;
    EXPECT_EQ(scan.stddev[static_cast<std::size_t>(j)], reference.back().stddev) << what << ", B-scan " << j;
    level.push_back(static_cast<int>(
        std::floor(scan.mean[static_cast<std::size_t>(j)] + k_sigma * scan.stddev[static_cast<std::size_t>(j)])));
  }
  LazyForeground lazy(v, scan, level, workspace);
  int mismatches = 0, foreground = 0;
  std::vector<int> row(static_cast<std::size_t>(g.nx));
  for (int j = 0; j < g.ny; ++j) {
    const cv::Mat& f = reference[static_cast<std::size_t>(j)].filtered;
    lazy.FirstForegroundOfBScan(j, row.data());
    for (int i = 0; i < g.nx; ++i) {
      int first = -1;
      for (int k = 0; k < g.nz; ++k) {
        const bool expected = f.at<std::uint8_t>(i, k) != 0;
        foreground += expected;
        if (expected && first < 0) first = k;
        if (lazy.IsForeground(i, j, k) != expected && ++mismatches <= 5) {
          ADD_FAILURE() << what << ": (i, j, k) = (" << i << ", " << j << ", " << k << ") is " << !expected
                        << " here and " << expected << " in OpenCV";
        }
      }
      EXPECT_EQ(row[static_cast<std::size_t>(i)], first)
          << what << ", A-scan (" << i << ", " << j << "), along the B-scan";
      EXPECT_EQ(lazy.FirstForeground(i, j), first) << what << ", A-scan (" << i << ", " << j << ")";
    }
  }
  EXPECT_EQ(mismatches, 0) << what;
  EXPECT_GT(foreground, 0) << what << ": a comparison of empty images would prove nothing";
}

// Bright blobs of every size over noise, two artefact rows, and Nz not a multiple of 64, so that
// the filters' edges meet the words' edges in every way.
Volume BlobVolume(int nx, int ny, int nz, std::uint32_t seed) {
  VolumeGeometry g{nx, ny, nz, 0.006, 0.024, 0.0025};
  Volume v(VoxelType::kUint8, g);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(0, 90);
  std::uint8_t* d = v.data<std::uint8_t>();
  for (std::size_t n = 0; n < v.voxel_count(); ++n) d[n] = static_cast<std::uint8_t>(noise(rng));
  std::uniform_int_distribution<int> pick_i(0, nx - 1), pick_k(0, nz - 1), size(0, 6);
  for (int j = 0; j < ny; ++j) {
    for (int b = 0; b < nx * nz / 300; ++b) {
      const int i0 = pick_i(rng), k0 = pick_k(rng), wi = size(rng), wk = size(rng);
      for (int i = i0; i < std::min(nx, i0 + wi); ++i) {
        for (int k = k0; k < std::min(nz, k0 + wk); ++k) d[v.Offset(i, j, k)] = 240;
      }
    }
    for (int i = 0; i < nx; ++i) {
      d[v.Offset(i, j, 0)] = 250;                        // an artefact row at the top edge
      if (i % 20 != 0) d[v.Offset(i, j, nz / 2)] = 200;  // and one bright in 95 % of the A-scans
    }
  }
  return v;
}

// One workspace for all: what a volume leaves in it must not leak into the next one.
TEST(ForegroundTest, IsOpenCvsPipelineOnBlobs) {
  LazyForeground::Workspace workspace;
  ExpectSameAsOpenCv(BlobVolume(37, 3, 200, 1), "blobs 37×3×200", &workspace);
  ExpectSameAsOpenCv(BlobVolume(64, 2, 128, 2), "blobs 64×2×128 (whole words)", &workspace);
  ExpectSameAsOpenCv(BlobVolume(5, 2, 65, 3), "blobs 5×2×65 (one sample in the last word)", &workspace);
  ExpectSameAsOpenCv(BlobVolume(40, 4, 190, 4), "blobs on two threads", &workspace, 2);
  // More A-scans per B-scan than the scan's 8-bit bright counters hold (255) between flushes.
  ExpectSameAsOpenCv(BlobVolume(600, 2, 97, 5), "blobs 600×2×97 (bright counts past 255)", &workspace);
}

TEST(ForegroundTest, IsOpenCvsPipelineOnSimulatedVolumes) {
  SimulatedWorldOptions w;
  w.geometry = PaperGeometry(VolumeSize::kSmall);
  w.realism.added_noise_sigma = 20.0;
  LazyForeground::Workspace workspace;
  ExpectSameAsOpenCv(SimulatedWorld(w).Acquire(Eigen::Vector3d::Zero(), 0).volume, "simulated, σ = 20", &workspace);
}

// The real scanner's volumes have artefact rows at the top, which the simulator's do not.
TEST(ForegroundTest, IsOpenCvsPipelineOnRealVolumes) {
  LazyForeground::Workspace workspace;
  const std::filesystem::path folder = std::filesystem::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct";
  if (!std::filesystem::exists(folder)) GTEST_SKIP() << "real data not found at " << folder;
  const Dataset dataset = ReadDataset(folder);
  ExpectSameAsOpenCv(ReadNrrd(dataset.VolumePath(0)), "real frame 0", &workspace);
}

TEST(ForegroundTest, RefusesWhatItCannotHonour) {
  Volume floats(VoxelType::kFloat32, VolumeGeometry{4, 2, 8, 1, 1, 1});
  EXPECT_THROW(ScanVolume(floats, 0.9, 128.0, 1), std::invalid_argument);
  const Volume v = BlobVolume(8, 2, 70, 5);
  const VolumeScan scan = ScanVolume(v, 0.9, 128.0, 1);
  LazyForeground::Workspace workspace;
  EXPECT_THROW(LazyForeground(v, scan, std::vector<int>(3, 100), &workspace),
               std::invalid_argument);  // 3 levels, 2 B-scans
}

}  // namespace
}  // namespace octcal
