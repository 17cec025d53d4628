#include "common/simulation/scanner_profile.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <set>

#include <gtest/gtest.h>

#include "common/io/nrrd.h"

namespace octcal {
namespace {

// The look of a Thorlabs-like volume in numbers, as a person would judge it side by side.
struct LookStats {
  double zero_fraction = 0.0;       // of all voxels
  std::set<int> fixed_rows;         // depth rows non-zero in > 90 % of A-scans
  int needle_voxels = 0;            // ≥ 128 below row 30, off the rows non-zero in > 10 % of A-scans
  double needle_saturated = 0.0;    // fraction of those at 255
  double run_median = 0.0;          // median length (samples) of their runs along an A-scan
  double band_separation = 0.0;     // depth (samples) between the two 2-means clusters of them
  double deep_band_fraction = 0.0;  // share of them in the deeper cluster
  double deep_nonzero = 0.0;        // non-zero fraction below row 300 (specks)
};

LookStats Measure(const Volume& v) {
  const VolumeGeometry& g = v.geometry();
  LookStats s;
  std::vector<int> row_count(static_cast<std::size_t>(g.nz), 0);
  std::size_t zeros = 0, deep = 0, deep_nonzero = 0;
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      for (int k = 0; k < g.nz; ++k) {
        const bool nonzero = v.ValueAt(i, j, k) > 0.0;
        zeros += nonzero ? 0 : 1;
        row_count[static_cast<std::size_t>(k)] += nonzero ? 1 : 0;
        if (k >= 300) {
          ++deep;
          deep_nonzero += nonzero ? 1 : 0;
        }
      }
    }
  }
  const double a_scans = static_cast<double>(g.nx) * g.ny;
  s.zero_fraction = static_cast<double>(zeros) / static_cast<double>(v.voxel_count());
  s.deep_nonzero = static_cast<double>(deep_nonzero) / static_cast<double>(std::max<std::size_t>(1, deep));
  std::vector<bool> fixed_pattern(static_cast<std::size_t>(g.nz));
  for (int k = 0; k < g.nz; ++k) {
    const double f = row_count[static_cast<std::size_t>(k)] / a_scans;
    if (f > 0.9) s.fixed_rows.insert(k);
    fixed_pattern[static_cast<std::size_t>(k)] = f > 0.1;
  }
  std::vector<double> depths, runs;
  int saturated = 0;
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      int run = 0, gap = 99;
      for (int k = 30; k < g.nz; ++k) {
        const double value = fixed_pattern[static_cast<std::size_t>(k)] ? 0.0 : v.ValueAt(i, j, k);
        if (value >= 128.0) {
          depths.push_back(k);
          saturated += value >= 255.0 ? 1 : 0;
          if (gap > 2 && run > 0) {
            runs.push_back(run);
            run = 0;
          }
          ++run;
          gap = 0;
        } else {
          ++gap;
        }
      }
      if (run > 0) runs.push_back(run);
    }
  }
  s.needle_voxels = static_cast<int>(depths.size());
  if (depths.empty()) return s;
  s.needle_saturated = static_cast<double>(saturated) / static_cast<double>(depths.size());
  std::sort(runs.begin(), runs.end());
  s.run_median = runs[runs.size() / 2];
  std::vector<double> sorted = depths;
  std::sort(sorted.begin(), sorted.end());
  double c0 = sorted[sorted.size() / 10], c1 = sorted[sorted.size() * 9 / 10];
  std::size_t in_deep = 0;
  for (int it = 0; it < 30; ++it) {
    double sum0 = 0.0, sum1 = 0.0;
    std::size_t n0 = 0, n1 = 0;
    for (double z : depths) {
      if (std::abs(z - c0) <= std::abs(z - c1)) {
        sum0 += z;
        ++n0;
      } else {
        sum1 += z;
        ++n1;
      }
    }
    if (n0 == 0 || n1 == 0) break;
    c0 = sum0 / n0;
    c1 = sum1 / n1;
    in_deep = n1;
  }
  s.band_separation = c1 - c0;
  s.deep_band_fraction = static_cast<double>(in_deep) / static_cast<double>(depths.size());
  return s;
}

void Print(const char* label, const LookStats& s) {
  std::string rows;
  for (int k : s.fixed_rows) rows += std::to_string(k) + " ";
  std::printf(
      "[%s] zero %.4f, fixed rows {%s}, needle voxels %d (%.2f saturated, runs %.0f samples), bands %.0f samples "
      "apart (%.2f deeper), deep specks %.5f\n",
      label, s.zero_fraction, rows.c_str(), s.needle_voxels, s.needle_saturated, s.run_median, s.band_separation,
      s.deep_band_fraction, s.deep_nonzero);
}

// The Thorlabs profile against the real recording's frame 0. Each tolerance is the spread the
// same figure shows over the real frames 0, 50, …, 350 (measured once; docs/simulation.md) plus
// a margin, so a simulated frame passes if it looks like another real frame would.
TEST(ScannerProfileTest, ThorlabsProfileLooksLikeTheRealRecording) {
  const std::filesystem::path file =
      std::filesystem::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct/frame_000.nrrd";
  if (!std::filesystem::exists(file)) {
    if (std::getenv("CI")) FAIL() << "the real data set is required in CI and is missing: " << file;
    GTEST_SKIP() << "real data not found at " << file << " (set OCTCAL_SHARED_DATA_DIR)";
  }
  const Volume real = ReadNrrd(file);
  SimulatedWorldOptions o;
  ApplyScannerProfile(ScannerProfile::kThorlabs, VolumeSize::kFull, &o);
  o.realism.threads = 2;
  const Volume sim = SimulatedWorld(o).Acquire(Eigen::Vector3d::Zero(), 0).volume;

  // Geometry as the header states it: the same sizes and spacings as the real file.
  EXPECT_EQ(sim.geometry().nx, real.geometry().nx);
  EXPECT_EQ(sim.geometry().ny, real.geometry().ny);
  EXPECT_EQ(sim.geometry().nz, real.geometry().nz);
  EXPECT_NEAR(sim.geometry().dx_mm, real.geometry().dx_mm, 1e-12);
  EXPECT_NEAR(sim.geometry().dy_mm, real.geometry().dy_mm, 1e-12);
  EXPECT_NEAR(sim.geometry().dz_mm, real.geometry().dz_mm, 1e-12);

  const LookStats r = Measure(real), s = Measure(sim);
  Print("real frame 0", r);
  Print("thorlabs profile", s);
  EXPECT_NEAR(s.zero_fraction, r.zero_fraction, 0.005);  // real frames: 0.9743–0.9767
  std::vector<int> differ;
  std::set_symmetric_difference(r.fixed_rows.begin(), r.fixed_rows.end(), s.fixed_rows.begin(), s.fixed_rows.end(),
                                std::back_inserter(differ));
  EXPECT_LE(differ.size(), 1u);                                          // real frames: rows 0–6, 21, 22 in every one
  EXPECT_NEAR(s.needle_voxels, r.needle_voxels, 0.5 * r.needle_voxels);  // real: 5672–8120
  EXPECT_NEAR(s.needle_saturated, r.needle_saturated, 0.12);             // real: 0.70–0.77: a bright arc, no speckle
  EXPECT_NEAR(s.run_median, r.run_median, 3.0);                          // real: 8–10 samples thick
  EXPECT_NEAR(s.band_separation, r.band_separation, 35.0);               // real: 95–129 samples: the second band
  EXPECT_NEAR(s.deep_band_fraction, r.deep_band_fraction, 0.2);          // real: 0.51–0.64
  EXPECT_LE(s.deep_nonzero, 0.002);                                      // real: ≤ 0.0008: the background is zeroed
}

TEST(ScannerProfileTest, ThorlabsFrameIsMirroredAndItsHeaderSpacingsAreNominal) {
  SimulatedWorldOptions o;
  ApplyScannerProfile(ScannerProfile::kThorlabs, VolumeSize::kFull, &o);
  const SimulatedWorld world(o);
  EXPECT_NEAR(world.X_RO().linear().determinant(), -1.0, 1e-12);
  EXPECT_FALSE(o.retina);
  // The tip in header coordinates is the true raw point divided by the true ÷ header ratio.
  const FrameTruth t = world.TruthAt(Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
  EXPECT_TRUE(o.geometry.Extent_mm().x() > 4.5);  // 64 × 75.5 µm: wider than its nominal 3 mm
  EXPECT_GT(t.p_Tip_raw.x(), 0.0);
  SimulatedWorldOptions zeiss;
  ApplyScannerProfile(ScannerProfile::kZeiss, VolumeSize::kSmall, &zeiss);
  EXPECT_EQ(zeiss.geometry, PaperGeometry(VolumeSize::kSmall));
  EXPECT_NEAR(SimulatedWorld(zeiss).X_RO().linear().determinant(), 1.0, 1e-12);
  EXPECT_EQ(Parse(kScannerProfileNames, "thorlabs"), ScannerProfile::kThorlabs);
  EXPECT_FALSE(Parse(kScannerProfileNames, "zeis"));
}

}  // namespace
}  // namespace octcal
