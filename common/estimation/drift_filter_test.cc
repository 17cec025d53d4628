#include "common/estimation/drift_filter.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace octcal {
namespace {

// A hexapod-like world: a mirrored OCT (scales 1.6, 1.1, −1.0 on nominal spacings, as the real
// scanner's), a tool offset of 2.3 mm, random flange poses (σ 3°) and positions in a 1 mm cube.
struct World {
  Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Eigen::Vector3d scale{1.6, 1.1, -1.0};
  Eigen::Vector3d T{10.0, -4.0, 30.0};
  Eigen::Vector3d offset{0.5, -1.2, 1.9};
  double sigma_O_mm = 0.005;

  Eigen::Vector3d X(const Eigen::Vector3d& p_O) const { return R * scale.cwiseProduct(p_O) + T; }
  // A pair at tip position p_O (true), the robot's flange pose consistent with it.
  TimedPair Pair(double t, std::mt19937* rng) const {
    std::normal_distribution<double> n(0.0, 1.0);
    std::uniform_real_distribution<double> u(0.5, 1.5);
    const Eigen::Vector3d p_O(u(*rng), u(*rng), u(*rng));
    const Eigen::Vector3d w(n(*rng), n(*rng), n(*rng));
    const Eigen::Matrix3d R_F = Eigen::AngleAxisd(0.05 * w.norm(), w.normalized()).toRotationMatrix();
    TimedPair p;
    p.time_s = t;
    p.pair.p_R = X(p_O) - R_F * offset;
    p.pair.R_flange = R_F;
    // Tip noise along the OCT axes in physical units: divide by |scale| to get nominal mm.
    const Eigen::Vector3d noise(n(*rng), n(*rng), n(*rng));
    p.pair.p_O = p_O + (sigma_O_mm * noise).cwiseQuotient(scale.cwiseAbs());
    return p;
  }
  RegistrationSummary Truth() const {
    RegistrationSummary s;
    s.status = RegistrationStatus::kOk;
    s.R = R;
    s.scale = scale;
    s.T = T;
    s.tool_offset_mm = offset;
    s.scale_model = ScaleModel::kPerAxis;
    return s;
  }
};

DriftNoise NoiseFor(const World& w) {
  DriftNoise n;
  n.tip_sigma_O_mm = Eigen::Vector3d::Constant(w.sigma_O_mm);
  n.robot_sigma_mm = 1e-4;
  n.translation_mm2_per_s = 1e-12;
  return n;
}

TEST(DriftFilterTest, ChiSquaredQuantilesAreTheTabulatedOnes) {
  EXPECT_NEAR(ChiSquaredQuantile(0.999, 3), 16.266, 1e-3);
  EXPECT_NEAR(ChiSquaredQuantile(0.95, 3), 7.815, 1e-3);
  EXPECT_NEAR(ChiSquaredQuantile(0.5, 1), 0.4549, 1e-4);
}

TEST(DriftFilterTest, OptionsAndNoiseAreChecked) {
  std::string why;
  DriftFilterOptions o;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.step_min_pairs = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("step_min_pairs"), std::string::npos);
  DriftNoise n;
  EXPECT_TRUE(n.IsValid(&why));
  n.tip_sigma_O_mm.y() = 0.0;
  EXPECT_FALSE(n.IsValid(&why));
  n = DriftNoise{};
  n.translation_mm2_per_s = -1.0;
  EXPECT_FALSE(n.IsValid(&why));
}

// Without drift the filter is the recursive least-squares fit: its innovations are white with
// the covariance it predicts (mean NIS ≈ 3, the χ²₃ mean), and it converges to the truth.
TEST(DriftFilterTest, InnovationsAreConsistentAndTheEstimateConverges) {
  const World w;
  std::mt19937 rng(7);
  std::vector<TimedPair> start;
  for (int k = 0; k < 10; ++k) start.push_back(w.Pair(15.0 * k, &rng));
  // Start from the truth perturbed within what 10 pairs would give (the filter's P says so).
  RegistrationSummary s = w.Truth();
  s.T += Eigen::Vector3d(0.003, -0.002, 0.002);
  DriftFilter f(s, start, NoiseFor(w), DriftFilterOptions{});
  double nis_sum = 0.0;
  int n = 0, steps = 0;
  for (int k = 10; k < 600; ++k) {
    const DriftFilterStep step = f.Add(w.Pair(15.0 * k, &rng));
    if (k >= 30) {  // past the start's own (deliberately wrong) offset
      nis_sum += step.nis;
      ++n;
    }
    steps += step.step_onset.has_value();
  }
  // Mean of 570 χ²₃ draws: 3 ± 0.1 (σ of the mean √(6/570)); a wrong P would miss by far more.
  EXPECT_NEAR(nis_sum / n, 3.0, 0.35);
  EXPECT_EQ(steps, 0);
  // Where the tool must be for the tip to be at p with the flange unturned.
  const Eigen::Vector3d p(1.0, 1.0, 1.0);
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const double error = (f.ToolFor(p, I, 9000.0) - (w.X(p) - w.offset)).norm();
  const double predicted = std::sqrt(f.ToolCovariance(p, I, 9000.0).trace());
  // 4× the predicted RMS bounds the error; and 600 pairs must know the tool's position far
  // better than one pair's 5 µm (≈ 2 µm: the offset is told from c by rotations of ~5° only).
  EXPECT_LT(error, 4.0 * predicted);
  EXPECT_LT(predicted, 0.0025);
}

// A 50 µm jump of the mount: the step is declared within a few pairs at the right onset, its
// size is estimated, and the estimate is back on the truth; a single wrong tip is not a step.
TEST(DriftFilterTest, AStepIsDetectedAtItsOnsetAndAWrongTipIsNot) {
  World w;
  std::mt19937 rng(11);
  std::vector<TimedPair> start;
  for (int k = 0; k < 10; ++k) start.push_back(w.Pair(15.0 * k, &rng));
  DriftFilter f(w.Truth(), start, NoiseFor(w), DriftFilterOptions{});
  for (int k = 10; k < 100; ++k) EXPECT_FALSE(f.Add(w.Pair(15.0 * k, &rng)).step_onset) << k;
  // One wrong tip (300 µm off along the needle): gated out, not a step.
  TimedPair wrong = w.Pair(1500.0, &rng);
  wrong.pair.p_O.x() += 0.3;
  const DriftFilterStep gated = f.Add(wrong);
  EXPECT_FALSE(gated.used);
  EXPECT_FALSE(gated.step_onset);
  for (int k = 101; k < 110; ++k) EXPECT_FALSE(f.Add(w.Pair(15.0 * k, &rng)).step_onset) << k;

  const Eigen::Vector3d jump(0.03, -0.04, 0.0);  // 50 µm
  w.T += jump;
  int declared_at = -1, onset = -1;
  Eigen::Vector3d declared_mm = Eigen::Vector3d::Zero();
  for (int k = 110; k < 140; ++k) {
    const DriftFilterStep s = f.Add(w.Pair(15.0 * k, &rng));
    if (s.step_onset && declared_at < 0) {
      declared_at = k;
      onset = *s.step_onset;
      declared_mm = s.step_mm;
    }
  }
  ASSERT_GE(declared_at, 110);
  EXPECT_LE(declared_at, 110 + DriftFilterOptions{}.step_min_pairs + 1);
  // Filter pair indices count from the first pair after the start (pair 10 of the sequence).
  EXPECT_EQ(onset + 10, 110);
  // ν̂ from 3–4 pairs of 5 µm noise, in c alone (which the offset confounds): to ~15 µm.
  EXPECT_LT((declared_mm - jump).norm(), 0.015);
  const Eigen::Vector3d p(1.0, 1.0, 1.0);
  EXPECT_LT((f.ToolFor(p, Eigen::Matrix3d::Identity(), 2100.0) - (w.X(p) - w.offset)).norm(), 0.003);
}

}  // namespace
}  // namespace octcal
