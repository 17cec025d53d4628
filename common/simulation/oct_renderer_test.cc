#include "common/simulation/oct_renderer.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "common/simulation/simulated_world.h"

namespace octcal {
namespace {

// Practically no fan distortion (pivots 10 km away), so raw and corrected coincide.
FanModel Flat() { return FanModel{1.5, 1e7, 1.5, 1e7}; }

// A horizontal needle along +y, axis at depth 1.0 mm, tip at y = 2.0 mm, over a retina.
Scene HorizontalNeedle() {
  Scene s;
  NeedleModel n;
  n.axis_O = Eigen::Vector3d::UnitY();
  n.p_Tip_O = Eigen::Vector3d(1.5, 2.0, 1.0 + 0.155);  // bevel up: the sharp point is below
  s.needles = {n};
  s.retina = RetinaModel{};
  return s;
}

TEST(OctRendererTest, DeterministicForASeedWhateverTheThreads) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kTiny);
  OctRealism one, two;
  two.threads = 2;
  const Volume a = RenderOctVolume(HorizontalNeedle(), g, FanModel::Paper(), one, 5);
  const Volume b = RenderOctVolume(HorizontalNeedle(), g, FanModel::Paper(), two, 5);
  const Volume c = RenderOctVolume(HorizontalNeedle(), g, FanModel::Paper(), one, 6);
  ASSERT_EQ(a.byte_size(), b.byte_size());
  EXPECT_EQ(0, std::memcmp(a.bytes(), b.bytes(), a.byte_size()));
  EXPECT_NE(0, std::memcmp(a.bytes(), c.bytes(), a.byte_size()));
}

TEST(OctRendererTest, NeedleTopIsBrightWhereTheGeometrySaysAndShadowsTheRetina) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kSmall);
  const Volume v = RenderOctVolume(HorizontalNeedle(), g, Flat(), OctRealism{}, 1);
  const int i = static_cast<int>(std::lround(1.5 / g.dx_mm));
  const int j = static_cast<int>(std::lround(1.0 / g.dy_mm));  // on the shaft, behind the bevel
  int k_max = 0;
  for (int k = 0; k < g.nz; ++k) {
    if (v.ValueAt(i, j, k) > v.ValueAt(i, j, k_max)) k_max = k;
  }
  EXPECT_NEAR(k_max * g.dz_mm, 1.0 - 0.155, 1.5 * g.dz_mm);
  EXPECT_GE(v.ValueAt(i, j, k_max), 250.0);  // metal facing the beam saturates

  // Retina band (apex at 1.7 mm): under the needle it is shadowed, beside it it is bright.
  auto mean_band = [&](int ii) {
    double sum = 0.0;
    const int k0 = static_cast<int>(1.72 / g.dz_mm), k1 = static_cast<int>(1.9 / g.dz_mm);
    for (int k = k0; k < k1; ++k) sum += v.ValueAt(ii, j, k);
    return sum / (k1 - k0);
  };
  const int beside = static_cast<int>(std::lround(0.8 / g.dx_mm));
  EXPECT_GT(mean_band(beside), mean_band(i) + 40.0);

  // Past the tip (y = 2.0 mm) there is no needle: no bright sample above the retina.
  const int j_past = static_cast<int>(std::lround(2.3 / g.dy_mm));
  double brightest = 0.0;
  for (int k = 0; k < static_cast<int>(1.5 / g.dz_mm); ++k) {
    brightest = std::max(brightest, v.ValueAt(i, j_past, k));
  }
  EXPECT_LT(brightest, 120.0);
}

TEST(OctRendererTest, AddedNoiseHasTheRequestedSigma) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kTiny);
  OctRealism quiet, noisy;
  noisy.added_noise_sigma = 12.0;
  Scene retina;
  retina.retina = RetinaModel{};
  const Volume a = RenderOctVolume(retina, g, FanModel::Paper(), quiet, 9);
  const Volume b = RenderOctVolume(retina, g, FanModel::Paper(), noisy, 9);
  double sum = 0.0, sum_sq = 0.0;
  std::size_t n = 0;
  for (std::size_t o = 0; o < a.voxel_count(); ++o) {
    if (a.bytes()[o] < 60 || a.bytes()[o] > 195) continue;  // away from clamping
    const double d = static_cast<double>(b.bytes()[o]) - a.bytes()[o];
    sum += d;
    sum_sq += d * d;
    ++n;
  }
  ASSERT_GT(n, 5000u);
  const double mean = sum / n, sigma = std::sqrt(sum_sq / n - mean * mean);
  EXPECT_NEAR(mean, 0.0, 0.3);
  EXPECT_NEAR(sigma, 12.0, 0.4);  // rounding adds 1/12 grey² of variance
}

TEST(OctRendererTest, RejectsInvalidSettings) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kTiny);
  OctRealism r;
  r.dynamic_range_db = 0.0;
  EXPECT_THROW(RenderOctVolume(Scene{}, g, FanModel::Paper(), r, 1), std::invalid_argument);
  EXPECT_THROW(RenderOctVolume(Scene{}, g, FanModel{1, 0, 1, 1}, OctRealism{}, 1), std::invalid_argument);
  VolumeGeometry bad = g;
  bad.dz_mm = -1;
  EXPECT_THROW(RenderOctVolume(Scene{}, bad, FanModel::Paper(), OctRealism{}, 1), std::invalid_argument);
}

}  // namespace
}  // namespace octcal
