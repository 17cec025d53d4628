#include "common/evaluation/variety_sweep.h"

#include <cstdio>

#include <gtest/gtest.h>

namespace octcal {
namespace {

const SweepScore& Find(const SweepSceneResult& r, double sigma, const std::string& method) {
  for (const SweepScore& s : r.scores) {
    if (s.sigma == sigma && s.method == method) return s;
  }
  throw std::runtime_error("no score");
}

void Print(const SweepSceneResult& r) {
  for (const SweepScore& s : r.scores) {
    std::printf("[%s σ %.0f %s] %d/%d detected; scatter %.2f / %.2f / %.2f um; e_i %.2f um\n", r.scene.Key().c_str(),
                s.sigma, s.method.c_str(), s.detected, s.frames, s.scatter_median_um.x(), s.scatter_median_um.y(),
                s.scatter_median_um.z(), s.mean_ei_um.value_or(-1.0));
  }
}

// Cells of the sweep where the current detector already holds, at small size (256 × 64 × 512:
// the issue allows 2.5 × the full-size targets there, i.e. x, z ≤ 2.5 µm, y ≤ 5 µm, e_i ≤ 6.25 µm).
// The bevel facing up or down, σ 0 and 20: the `axis` detector finds every tip.
TEST(VarietySweepTest, AxisDetectorHoldsOnBevelUpAndDownAtSmallSize) {
  SweepOptions o;
  o.sigmas = {0.0, 20.0};
  o.methods = {TipMethod::kAxis};
  for (const double roll : {0.0, 180.0}) {
    SweepScene scene;
    scene.size = VolumeSize::kSmall;
    scene.bevel_roll_deg = roll;
    scene.bevel_angle_deg = 20.0;
    const SweepSceneResult r = RunSweepScene(scene, o);
    Print(r);
    for (const double sigma : o.sigmas) {
      const SweepScore& s = Find(r, sigma, "axis");
      EXPECT_EQ(s.detected, s.frames) << scene.Key() << " σ " << sigma;
      EXPECT_LE(s.scatter_median_um.x(), 2.5) << scene.Key() << " σ " << sigma;
      EXPECT_LE(s.scatter_median_um.y(), 5.0) << scene.Key() << " σ " << sigma;
      EXPECT_LE(s.scatter_median_um.z(), 2.5) << scene.Key() << " σ " << sigma;
      ASSERT_TRUE(s.mean_ei_um.has_value());
      EXPECT_LE(*s.mean_ei_um, 6.25) << scene.Key() << " σ " << sigma;
    }
  }
}

// The scores survive the files the resumable sweep writes, and the key names the scene.
TEST(VarietySweepTest, ResultsRoundTripThroughJson) {
  SweepScene scene;
  scene.size = VolumeSize::kTiny;
  scene.bevel_roll_deg = 90.0;
  scene.bevel_angle_deg = 12.0;
  scene.seed = 3;
  EXPECT_EQ(scene.Key(), "tiny_roll090_bevel12_seed3");
  SweepOptions o;
  o.sigmas = {0.0};
  o.methods = {TipMethod::kAxis, TipMethod::kEnd};
  const SweepSceneResult r = RunSweepScene(scene, o);
  ASSERT_EQ(r.scores.size(), 2u);
  const SweepSceneResult back = SweepSceneResultFromJson(ToJson(r));
  EXPECT_EQ(back.scene.Key(), r.scene.Key());
  ASSERT_EQ(back.scores.size(), r.scores.size());
  for (std::size_t n = 0; n < r.scores.size(); ++n) {
    EXPECT_EQ(back.scores[n].method, r.scores[n].method);
    EXPECT_EQ(back.scores[n].detected, r.scores[n].detected);
    EXPECT_EQ(back.scores[n].refusals, r.scores[n].refusals);
    EXPECT_EQ(back.scores[n].scatter_median_um, r.scores[n].scatter_median_um);
    EXPECT_EQ(back.scores[n].mean_ei_um, r.scores[n].mean_ei_um);
    EXPECT_EQ(back.scores[n].per_frame.size(), 31u);
  }
  EXPECT_THROW(SweepSceneResultFromJson(nlohmann::json{{"scene", 1}}), std::runtime_error);
  SweepOptions bad;
  bad.methods.clear();
  EXPECT_THROW(RunSweepScene(scene, bad), std::invalid_argument);
}

}  // namespace
}  // namespace octcal
