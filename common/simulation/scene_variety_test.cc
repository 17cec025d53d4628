#include "common/simulation/scene_variety.h"

#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "common/simulation/oct_renderer.h"
#include "common/simulation/scanner_profile.h"
#include "common/simulation/simulated_world.h"

namespace octcal {
namespace {

// Practically no fan distortion (pivots 10 km away), so raw and corrected coincide.
FanModel Flat() { return FanModel{1.5, 1e7, 1.5, 1e7}; }

SimulatedWorldOptions VariedTinyWorld(std::uint64_t seed) {
  SimulatedWorldOptions o;
  o.geometry = PaperGeometry(VolumeSize::kTiny);
  o.seed = seed;
  o.needle = RandomNeedle(o.needle, NeedleVariety{}, seed);
  const Distractors d = RandomDistractors(o.geometry, o.retina_model, seed, &o.needle);
  o.vessels = d.vessels;
  o.floaters = d.floaters;
  o.vitreous_haze_db = d.vitreous_haze_db;
  EnableBlooming(&o.realism);
  return o;
}

TEST(SceneVarietyTest, TheSameSeedGivesTheSameSceneAndVolume) {
  const SimulatedWorldOptions a = VariedTinyWorld(7), b = VariedTinyWorld(7), c = VariedTinyWorld(8);
  EXPECT_EQ(a.needle.bevel_roll_deg, b.needle.bevel_roll_deg);
  EXPECT_EQ(a.needle.axis_O, b.needle.axis_O);
  EXPECT_EQ(a.needle.diameter_mm, b.needle.diameter_mm);
  ASSERT_EQ(a.vessels.size(), b.vessels.size());
  ASSERT_EQ(a.floaters.size(), b.floaters.size());
  EXPECT_NE(a.needle.bevel_roll_deg, c.needle.bevel_roll_deg);
  const Volume va = SimulatedWorld(a).Acquire(Eigen::Vector3d::Zero(), 0).volume;
  const Volume vb = SimulatedWorld(b).Acquire(Eigen::Vector3d::Zero(), 0).volume;
  const Volume vc = SimulatedWorld(c).Acquire(Eigen::Vector3d::Zero(), 0).volume;
  ASSERT_EQ(va.byte_size(), vb.byte_size());
  EXPECT_EQ(0, std::memcmp(va.bytes(), vb.bytes(), va.byte_size()));
  EXPECT_NE(0, std::memcmp(va.bytes(), vc.bytes(), va.byte_size()));
}

TEST(SceneVarietyTest, DrawsCoverTheIssuesRangesAndFixedFieldsAreKept) {
  int roll_quadrants[4] = {0, 0, 0, 0};
  int gauges[34] = {};
  for (std::uint64_t seed = 1; seed <= 300; ++seed) {
    const NeedleModel n = RandomNeedle(NeedleModel{}, NeedleVariety{}, seed);
    ASSERT_GE(n.bevel_roll_deg, 0.0);
    ASSERT_LT(n.bevel_roll_deg, 360.0);
    ++roll_quadrants[static_cast<int>(n.bevel_roll_deg / 90.0)];
    ASSERT_GE(n.bevel_angle_deg, 12.0);
    ASSERT_LE(n.bevel_angle_deg, 30.0);
    const Eigen::Vector3d a = n.axis_O.normalized();
    const double pitch = std::asin(a.z()) * 180.0 / M_PI, yaw = std::atan2(a.x(), a.y()) * 180.0 / M_PI;
    ASSERT_GE(pitch, 3.0 - 1e-9);
    ASSERT_LE(pitch, 25.0 + 1e-9);
    ASSERT_LE(std::abs(yaw), 15.0 + 1e-9);
    bool known = false;
    for (int g = 25; g <= 33; ++g) {
      if (FindGauge(g)->outer_mm == n.diameter_mm) {
        known = true;
        ++gauges[g];
        EXPECT_EQ(FindGauge(g)->inner_mm, n.inner_diameter_mm);
      }
    }
    ASSERT_TRUE(known) << n.diameter_mm;
    EXPECT_EQ(n.p_Tip_O, NeedleModel{}.p_Tip_O);
  }
  // 300 uniform draws: each quadrant expects 75 and each gauge 33; 40 and 15 are > 4 σ below.
  for (int q : roll_quadrants) EXPECT_GT(q, 40);
  for (int g = 25; g <= 33; ++g) EXPECT_GT(gauges[g], 15) << g << "G";

  NeedleVariety fixed;
  fixed.bevel_roll_deg = 120.0;
  fixed.gauge = 27;
  const NeedleModel free = RandomNeedle(NeedleModel{}, NeedleVariety{}, 11);
  const NeedleModel held = RandomNeedle(NeedleModel{}, fixed, 11);
  EXPECT_EQ(held.bevel_roll_deg, 120.0);
  EXPECT_EQ(held.diameter_mm, FindGauge(27)->outer_mm);
  EXPECT_EQ(held.bevel_angle_deg, free.bevel_angle_deg);  // the other fields as the seed drew them
  EXPECT_EQ(held.axis_O, free.axis_O);

  NeedleVariety bad;
  bad.gauge = 40;
  EXPECT_THROW(RandomNeedle(NeedleModel{}, bad, 1), std::invalid_argument);
  bad = NeedleVariety{};
  bad.pitch_deg = 80.0;
  EXPECT_THROW(FixNeedle(NeedleModel{}, bad), std::invalid_argument);
}

TEST(SceneVarietyTest, FixNeedleWithoutFieldsIsTheDefaultNeedle) {
  const NeedleModel n = FixNeedle(NeedleModel{}, NeedleVariety{});
  EXPECT_EQ(n.axis_O, NeedleModel{}.axis_O);
  EXPECT_EQ(n.inner_diameter_mm, 0.0);
  NeedleVariety yaw_only;
  yaw_only.yaw_deg = 10.0;
  const Eigen::Vector3d a = FixNeedle(NeedleModel{}, yaw_only).axis_O;
  EXPECT_NEAR(std::asin(a.z()), std::asin(NeedleModel{}.axis_O.normalized().z()), 1e-12);  // pitch kept
  EXPECT_NEAR(std::atan2(a.x(), a.y()) * 180.0 / M_PI, 10.0, 1e-12);
}

// A horizontal bevel-up needle along +y, axis at depth 1.0 mm: through the bevel's opening the
// beam meets the lumen's far wall, r_i below the axis, instead of the bevel face.
TEST(SceneVarietyTest, TheLumenIsSeenThroughTheBevelOpening) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kSmall);
  const NeedleGauge gauge = *FindGauge(25);
  Scene s;
  NeedleModel n;
  n.axis_O = Eigen::Vector3d::UnitY();
  n.diameter_mm = gauge.outer_mm;
  n.bevel_angle_deg = 25.0;  // the face spans y = 0.90…2.0 mm
  const double r = 0.5 * gauge.outer_mm, r_i = 0.5 * gauge.inner_mm;
  n.p_Tip_O = Eigen::Vector3d(1.5, 2.0, 1.0 + r);  // bevel up: the sharp point is below the axis
  Scene solid = s;
  solid.needles = {n};
  n.inner_diameter_mm = gauge.inner_mm;
  Scene hollow = s;
  hollow.needles = {n};
  OctRealism quiet;
  quiet.speckle = false;
  const Volume a = RenderOctVolume(solid, g, Flat(), quiet, 1);
  const Volume b = RenderOctVolume(hollow, g, Flat(), quiet, 1);
  // The bevel face runs from the tip (y = 2.0) back over 2r / tan β; on the axis it is level with
  // the axis at y = 2 − r / tan β, the middle of the lumen's opening.
  const double y_axis = 2.0 - r / std::tan(25.0 * M_PI / 180.0);
  const int i = static_cast<int>(std::lround(1.5 / g.dx_mm));
  const int j = static_cast<int>(std::lround(y_axis / g.dy_mm));
  auto first_bright = [&](const Volume& v) {
    for (int k = 0; k < g.nz; ++k) {
      if (v.ValueAt(i, j, k) > 150.0) return k * g.dz_mm;
    }
    return -1.0;
  };
  // The face z = (1 + r) + (y − 2)·tan β; within half a B-scan of y_axis it is within 0.012 mm of 1.0.
  EXPECT_NEAR(first_bright(a), 1.0, 0.012 + 2.5 * g.dz_mm);        // solid: the bevel face, at the axis
  EXPECT_NEAR(first_bright(b), 1.0 + r_i, 2.5 * g.dz_mm + 0.005);  // hollow: the lumen's far wall
  // Behind the bevel (on the closed shaft) both show the outer top line at 1.0 − r.
  const int j_shaft = static_cast<int>(std::lround(0.5 / g.dy_mm));
  int k_a = 0, k_b = 0;
  while (a.ValueAt(i, j_shaft, k_a) < 150.0) ++k_a;
  while (b.ValueAt(i, j_shaft, k_b) < 150.0) ++k_b;
  EXPECT_EQ(k_a, k_b);
  EXPECT_NEAR(k_a * g.dz_mm, 1.0 - r, 2.5 * g.dz_mm);
}

// A vessel is a bright rim over a shadow: the deep retina under it is darker than beside it.
TEST(SceneVarietyTest, AVesselShadowsTheLayersBelowIt) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kSmall);
  Scene s;
  s.retina = RetinaModel{};
  VesselModel v;
  v.p_Point_O = Eigen::Vector2d(1.5, 1.55);
  v.direction_deg = 90.0;  // along y, at x = 1.5
  v.radius_mm = 0.04;
  v.depth_mm = 0.06;
  s.vessels = {v};
  const Volume img = RenderOctVolume(s, g, Flat(), OctRealism{}, 3);
  // Mean grey over all B-scans of the layers 0.15–0.28 mm under the apex (1.7 mm) at column i.
  auto deep_mean = [&](int i) {
    double sum = 0.0;
    int n = 0;
    for (int j = 0; j < g.ny; ++j) {
      for (int k = static_cast<int>(1.85 / g.dz_mm); k < static_cast<int>(1.98 / g.dz_mm); ++k, ++n)
        sum += img.ValueAt(i, j, k);
    }
    return sum / n;
  };
  const int under = static_cast<int>(std::lround(1.5 / g.dx_mm));
  const int beside = static_cast<int>(std::lround(1.2 / g.dx_mm));
  // Blood's μ_t of 25 /mm over a 0.08 mm chord takes exp(−4) = −17 dB off: ~78 grey levels at
  // 4.54 per dB; speckle averaged over ~1600 samples leaves a few levels of noise.
  EXPECT_LT(deep_mean(under), deep_mean(beside) - 40.0);
}

// Saturation: under a needle facing the beam the A-scan gets a streak; without it, the shadow.
TEST(SceneVarietyTest, BloomingStreaksTheAScanOfASaturatedEcho) {
  const VolumeGeometry g = PaperGeometry(VolumeSize::kSmall);
  Scene s;
  NeedleModel n;
  n.axis_O = Eigen::Vector3d::UnitY();
  n.p_Tip_O = Eigen::Vector3d(1.5, 2.0, 1.0 + 0.155);
  s.needles = {n};
  OctRealism plain, bloom;
  EnableBlooming(&bloom);
  const Volume a = RenderOctVolume(s, g, Flat(), plain, 4);
  const Volume b = RenderOctVolume(s, g, Flat(), bloom, 4);
  const int i = static_cast<int>(std::lround(1.5 / g.dx_mm)), j = static_cast<int>(std::lround(1.0 / g.dy_mm));
  const int i_far = static_cast<int>(std::lround(0.5 / g.dx_mm));
  auto mean = [&](const Volume& v, int ii, double z0, double z1) {
    double sum = 0.0;
    int count = 0;
    for (int k = static_cast<int>(z0 / g.dz_mm); k < static_cast<int>(z1 / g.dz_mm); ++k, ++count)
      sum += v.ValueAt(ii, j, k);
    return sum / count;
  };
  // 0.05–0.15 mm below the top line (0.845 mm): η (P − I_sat) e^{−|z−z_P|/ℓ} ≈ 16 · 0.8 → ~11 dB
  // above the floor, +50 grey over the floor's ~28 (speckle: a few levels over 50 samples).
  EXPECT_GT(mean(b, i, 0.9, 1.0), mean(a, i, 0.9, 1.0) + 25.0);
  // A-scans away from the needle are untouched: the same pixels.
  for (int k = 0; k < g.nz; ++k) ASSERT_EQ(a.ValueAt(i_far, j, k), b.ValueAt(i_far, j, k));
}

TEST(SceneVarietyTest, FloatersStayClearOfTheNeedle) {
  for (std::uint64_t seed = 1; seed <= 50; ++seed) {
    const NeedleModel n = RandomNeedle(NeedleModel{}, NeedleVariety{}, seed);
    const Distractors d = RandomDistractors(PaperGeometry(VolumeSize::kFull), RetinaModel{}, seed, &n);
    EXPECT_GE(d.vessels.size(), 1u);
    EXPECT_LE(d.vessels.size(), 3u);
    EXPECT_LE(d.floaters.size(), 4u);
    const Eigen::Vector3d a = n.axis_O.normalized();
    for (const FloaterModel& f : d.floaters) {
      const double s = std::min(0.0, (f.p_Centre_O - n.p_Tip_O).dot(a));
      EXPECT_GE((f.p_Centre_O - n.p_Tip_O - s * a).norm(), 0.5 + f.radii_mm.maxCoeff());
    }
  }
}

}  // namespace
}  // namespace octcal
