#include "common/distortion/fan_model.h"

#include <random>

#include <gtest/gtest.h>

namespace octcal {
namespace {

TEST(FanModelTest, RoundTripIsExactOverTheFieldOfView) {
  const FanModel model = FanModel::Paper();
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> x(0.0, 3.01), y(0.0, 3.10), z(0.0, 2.60);
  for (int n = 0; n < 10000; ++n) {
    const Eigen::Vector3d p_raw(x(rng), y(rng), z(rng));
    const Eigen::Vector3d back = model.Distort(model.Correct(p_raw));
    EXPECT_LT((back - p_raw).norm(), 1e-9) << p_raw.transpose();
  }
}

TEST(FanModelTest, MatchesTheDesignEquationsAtAKnownPoint) {
  const FanModel m{1.0, 100.0, 2.0, 400.0};
  const Eigen::Vector3d p(2.0, 1.0, 0.5);
  const double theta = 0.01, rho = 100.5;
  const double z_star = rho * std::cos(theta) - 100.0;
  const double phi = -1.0 / 400.0, rho_p = 400.0 + z_star;
  const Eigen::Vector3d expected(1.0 + rho * std::sin(theta), 2.0 + rho_p * std::sin(phi),
                                 rho_p * std::cos(phi) - 400.0);
  EXPECT_LT((m.Correct(p) - expected).norm(), 1e-12);
}

TEST(FanModelTest, PivotLinesAreUndistorted) {
  // On the pivot lines θ = φ = 0 the beam is vertical: nothing moves.
  const FanModel m = FanModel::Paper();
  const Eigen::Vector3d p(m.x_c, m.y_c, 1.7);
  EXPECT_LT((m.Correct(p) - p).norm(), 1e-12);
}

TEST(FanModelTest, AScanIsAStraightUnitSpeedLineAlongTheBeam) {
  const FanModel m = FanModel::Paper();
  const double x = 0.2, y = 2.9;
  const Eigen::Vector3d p0 = m.Correct(Eigen::Vector3d(x, y, 0.0));
  const Eigen::Vector3d d = m.BeamDirection(x, y);
  EXPECT_NEAR(d.norm(), 1.0, 1e-12);
  for (double z : {0.3, 1.1, 2.6}) {
    EXPECT_LT((m.Correct(Eigen::Vector3d(x, y, z)) - (p0 + z * d)).norm(), 1e-12);
  }
}

TEST(FanModelTest, FlatCorrectedPlaneIsCurvedInRawDepth) {
  // A horizontal plane z' = c appears in raw depth as z ≈ c + (x − x_c)² / (2 z_xc): about
  // 7.5 µm of sagitta over the paper's 3 mm field.
  const FanModel m = FanModel::Paper();
  const double c = 1.0;
  const Eigen::Vector3d at_pivot = m.Distort(Eigen::Vector3d(m.x_c, m.y_c, c));
  const Eigen::Vector3d at_edge = m.Distort(Eigen::Vector3d(m.x_c + 1.5, m.y_c, c));
  EXPECT_NEAR(at_edge.z() - at_pivot.z(), 1.5 * 1.5 / (2 * (m.z_xc + c)), 2e-6);
}

TEST(FanModelTest, ValidatesParameters) {
  std::string error;
  EXPECT_TRUE(FanModel::Paper().IsValid(&error));
  FanModel bad = FanModel::Paper();
  bad.z_xc = 0.0;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("z_xc"), std::string::npos);
  bad = FanModel::Paper();
  bad.y_c = std::nan("");
  EXPECT_FALSE(bad.IsValid(&error));
}

}  // namespace
}  // namespace octcal
