#include "common/simulation/simulated_world.h"

#include <cmath>

#include <gtest/gtest.h>

namespace octcal {
namespace {

TEST(TrajectoryTest, PaperTrajectoriesHave31Positions) {
  const auto t1 = PaperTrajectory1();
  ASSERT_EQ(t1.size(), 31u);
  EXPECT_TRUE(t1[10].isApprox(Eigen::Vector3d(0.2, 0, 0)));
  EXPECT_TRUE(t1[20].isApprox(Eigen::Vector3d(0.2, 0, 0.2)));
  EXPECT_TRUE(t1[30].isApprox(Eigen::Vector3d(0.2, 0.2, 0.2)));
  const auto t2 = PaperTrajectory2();
  ASSERT_EQ(t2.size(), 31u);
  EXPECT_TRUE(t2[5].isApprox(Eigen::Vector3d(0.1, 0, 0)));
  EXPECT_TRUE(t2[15].isApprox(Eigen::Vector3d(0.1, 0.1, 0.1)));
  EXPECT_TRUE(t2[30].isApprox(Eigen::Vector3d(0.2, 0.2, 0.2)));
}

SimulatedWorldOptions TinyWorld() {
  SimulatedWorldOptions o;
  o.geometry = PaperGeometry(VolumeSize::kTiny);
  return o;
}

TEST(SimulatedWorldTest, TipFollowsTheRobotThroughTheHiddenMount) {
  SimulatedWorldOptions o = TinyWorld();
  o.encoder_noise_mm = 0.0;
  const SimulatedWorld world(o);
  const Eigen::Matrix3d R = world.X_RO().linear();
  EXPECT_NEAR((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  const FrameTruth a = world.TruthAt(Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity());
  const FrameTruth b = world.TruthAt(Eigen::Vector3d(0.02, 0, 0), Eigen::Matrix3d::Identity());
  EXPECT_TRUE(a.p_Tip_O.isApprox(o.needle.p_Tip_O, 1e-12));
  // A 20 µm robot step moves the tip 20 µm in OCT, along R_OR · x.
  EXPECT_NEAR((b.p_Tip_O - a.p_Tip_O - R.transpose() * Eigen::Vector3d(0.02, 0, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((world.X_RO() * b.p_Tip_O - b.p_Tip_R).norm(), 0.0, 1e-12);
}

// The mount drifts at the set rates about the tip's start position and jumps at the step time;
// the tip seen by the OCT moves accordingly while the robot's report does not.
TEST(SimulatedWorldTest, TheMountDriftsAndStepsAsSet) {
  SimulatedWorldOptions o = TinyWorld();
  o.encoder_noise_mm = 0.0;
  o.mount_drift.translation_mm_per_h = Eigen::Vector3d(0.010, 0.0, 0.0);  // 10 µm/h along robot x
  o.mount_drift.rotation_deg_per_h = Eigen::Vector3d(0.0, 0.0, 0.1);
  o.mount_drift.step_time_s = 7200.0;
  o.mount_drift.step_translation_mm = Eigen::Vector3d(0.0, 0.05, 0.0);
  const SimulatedWorld world(o);
  const Eigen::Vector3d tip_R = world.X_RO() * o.needle.p_Tip_O;
  // At the pivot (the tip's start) the rotation moves nothing: 10 µm after an hour, x only.
  EXPECT_NEAR((world.X_RO_At(3600.0) * o.needle.p_Tip_O - tip_R - Eigen::Vector3d(0.010, 0, 0)).norm(), 0.0, 1e-12);
  const Eigen::Matrix3d turned = world.X_RO_At(3600.0).linear() * world.X_RO().linear().transpose();
  EXPECT_NEAR(Eigen::AngleAxisd(turned).angle() * 180.0 / M_PI, 0.1, 1e-9);
  // Just before and at the step: a 50 µm jump along y on top of 20 µm of drift along x.
  const Eigen::Vector3d before = world.X_RO_At(7199.999) * o.needle.p_Tip_O - tip_R;
  const Eigen::Vector3d after = world.X_RO_At(7200.0) * o.needle.p_Tip_O - tip_R;
  EXPECT_NEAR((after - before - Eigen::Vector3d(0.0, 0.05, 0.0)).norm(), 0.0, 1e-8);
  // Frames carry their time (index · period) and the mount of that time; the report stays put.
  const SimulatedFrame f = world.Move(Eigen::Vector3d::Zero(), 480);  // 480 × 15 s = 2 h
  EXPECT_DOUBLE_EQ(f.truth.time_s, 7200.0);
  EXPECT_TRUE(f.truth.X_RO.isApprox(world.X_RO_At(7200.0), 1e-12));
  EXPECT_NEAR((f.truth.X_RO * f.truth.p_Tip_O - f.truth.p_Tip_R).norm(), 0.0, 1e-9);
  EXPECT_TRUE(f.reported_position_mm.isApprox(world.start_position_mm(), 1e-15));
  o.mount_drift.step_time_s = -1.0;
  EXPECT_THROW(SimulatedWorld{o}, std::invalid_argument);
}

TEST(SimulatedWorldTest, ReportsCleanPositionsWhileTheToolCarriesEncoderNoise) {
  SimulatedWorldOptions o = TinyWorld();
  const SimulatedWorld world(o);
  double sum_sq = 0.0;
  const int n = 40;
  for (int f = 0; f < n; ++f) {
    const SimulatedFrame frame = world.Acquire(Eigen::Vector3d::Zero(), f);
    const Eigen::Vector3d expected = world.X_RO() * o.needle.p_Tip_O;
    sum_sq += (frame.truth.p_Tip_R - expected).squaredNorm();
    EXPECT_TRUE(frame.reported_position_mm.isApprox(world.start_position_mm(), 1e-15));
  }
  const double rms_per_axis = std::sqrt(sum_sq / (3.0 * n));
  EXPECT_NEAR(rms_per_axis, 0.001, 0.0004);  // σ = 1 µm per axis, 120 draws
}

TEST(SimulatedWorldTest, FullPosesRotateTheToolAboutAnUnknownOffset) {
  SimulatedWorldOptions o = TinyWorld();
  o.full_poses = true;
  o.encoder_noise_mm = 0.0;
  const SimulatedWorld world(o);
  const SimulatedFrame f = world.Acquire(Eigen::Vector3d(0.01, 0, 0), 3);
  ASSERT_TRUE(f.reported_rotation);
  const Eigen::Vector3d tip = *f.reported_rotation * world.tool_offset_mm() + f.reported_position_mm;
  EXPECT_NEAR((tip - f.truth.p_Tip_R).norm(), 0.0, 1e-12);
  EXPECT_GT(Eigen::AngleAxisd(*f.reported_rotation).angle(), 1e-4);
}

TEST(SimulatedWorldTest, RandomTrajectoryKeepsTheTipInView) {
  const SimulatedWorld world(TinyWorld());
  const auto offsets = world.RandomTrajectory(50, 1.0);
  ASSERT_EQ(offsets.size(), 50u);
  const Eigen::Vector3d extent = world.options().geometry.Extent_mm();
  for (const auto& d : offsets) {
    const Eigen::Vector3d p = world.TruthAt(d, Eigen::Matrix3d::Identity()).p_Tip_raw;
    EXPECT_GT(p.x(), 0.0);
    EXPECT_LT(p.x(), extent.x());
    EXPECT_GT(p.y(), 0.0);
    EXPECT_LT(p.y(), extent.y());
    EXPECT_LE(d.cwiseAbs().maxCoeff(), 0.5);
  }
}

TEST(SimulatedWorldTest, RejectsInvalidOptions) {
  SimulatedWorldOptions o = TinyWorld();
  o.encoder_noise_mm = -1;
  EXPECT_THROW(SimulatedWorld{o}, std::invalid_argument);
  o = TinyWorld();
  o.needle.diameter_mm = 0;
  EXPECT_THROW(SimulatedWorld{o}, std::invalid_argument);
}

}  // namespace
}  // namespace octcal
