#include "common/registration/registration.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace octcal {
namespace {

Eigen::Matrix3d RandomRotation(std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Eigen::Quaterniond(n(*rng), n(*rng), n(*rng), n(*rng)).normalized().toRotationMatrix();
}

// Paper trajectory #1 in OCT coordinates around (1.5, 1.5, 1.0): 10 × 20 µm along three axes.
std::vector<Eigen::Vector3d> Track() {
  std::vector<Eigen::Vector3d> p{Eigen::Vector3d(1.5, 1.5, 1.0)};
  for (int axis : {0, 2, 1})
    for (int s = 0; s < 10; ++s) p.push_back(p.back() + 0.02 * Eigen::Vector3d::Unit(axis));
  return p;
}

std::vector<PointPair> Pairs(const std::vector<Eigen::Vector3d>& p_O, const Eigen::Matrix3d& R, double s,
                             const Eigen::Vector3d& T, double noise_mm, std::mt19937* rng) {
  std::normal_distribution<double> n(0.0, noise_mm);
  std::vector<PointPair> out;
  for (const auto& p : p_O) {
    out.push_back({p + Eigen::Vector3d(n(*rng), n(*rng), n(*rng)), s * R * p + T, std::nullopt});
  }
  return out;
}

TEST(RegistrationTest, AllClosedFormsAgreeWithEigenUmeyamaOnExactData) {
  std::mt19937 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Matrix3d R = RandomRotation(&rng);
    const Eigen::Vector3d T(10 * trial, -5, 30);
    std::vector<Eigen::Vector3d> p_O;
    std::uniform_real_distribution<double> u(0, 3);
    for (int k = 0; k < 12; ++k) p_O.emplace_back(u(rng), u(rng), u(rng));
    const auto pairs = Pairs(p_O, R, 1.0, T, 0.0, &rng);
    Eigen::Matrix3Xd src(3, 12), dst(3, 12);
    for (int k = 0; k < 12; ++k) src.col(k) = pairs[k].p_O, dst.col(k) = pairs[k].p_R;
    const Eigen::Matrix4d reference = Eigen::umeyama(src, dst, false);
    for (auto method :
         {RegistrationMethod::kSvdt, RegistrationMethod::kQt, RegistrationMethod::kQkt, RegistrationMethod::kRobust}) {
      RegistrationOptions o;
      o.method = method;
      const RegistrationSummary s = Register(pairs, o);
      ASSERT_TRUE(s.ok()) << s.message;
      EXPECT_LT((s.Matrix() - reference).cwiseAbs().maxCoeff(), 1e-9) << ToString(method);
    }
  }
}

TEST(RegistrationTest, HandlesTheReflectionCase) {
  // Nearly coplanar noisy points can make the unconstrained optimum a reflection; SVDT must
  // still return a rotation.
  std::mt19937 rng(5);
  std::vector<Eigen::Vector3d> p_O{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 1e-3}};
  auto pairs = Pairs(p_O, Eigen::Matrix3d::Identity(), 1.0, Eigen::Vector3d::Zero(), 0.0, &rng);
  for (auto& p : pairs) p.p_R.z() = -p.p_R.z();  // mirrored target
  std::vector<Eigen::Vector3d> o, r;
  for (const auto& p : pairs) o.push_back(p.p_O), r.push_back(p.p_R);
  Eigen::Matrix3d R;
  Eigen::Vector3d T;
  double s;
  SvdRegistration(o, r, nullptr, false, &R, &s, &T);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
}

TEST(RegistrationTest, SimilarityAndPerAxisScaleAreRecovered) {
  std::mt19937 rng(7);
  const Eigen::Matrix3d R = RandomRotation(&rng);
  std::vector<Eigen::Vector3d> p_O;
  std::uniform_real_distribution<double> u(0, 2);
  for (int k = 0; k < 30; ++k) p_O.emplace_back(u(rng), u(rng), u(rng));
  auto pairs = Pairs(p_O, R, 1.03, Eigen::Vector3d(1, 2, 3), 0.0, &rng);
  RegistrationOptions o;
  o.method = RegistrationMethod::kSvdt;
  o.scale = ScaleModel::kSimilarity;
  RegistrationSummary s = Register(pairs, o);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_NEAR(s.scale.x(), 1.03, 1e-12);
  EXPECT_LT((s.R - R).norm(), 1e-10);

  const Eigen::Vector3d scale(1.0, 0.97, 1.05);
  for (std::size_t k = 0; k < pairs.size(); ++k)
    pairs[k].p_R = R * scale.cwiseProduct(pairs[k].p_O) + Eigen::Vector3d(1, 2, 3);
  o.scale = ScaleModel::kPerAxis;
  s = Register(pairs, o);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_LT((s.scale - scale).norm(), 1e-9);
  EXPECT_LT((s.R - R).norm(), 1e-9);
}

TEST(RegistrationTest, ToolOffsetFromFullPoses) {
  std::mt19937 rng(11);
  const Eigen::Matrix3d R = RandomRotation(&rng);
  const Eigen::Vector3d T(5, -3, 40), offset(12, -20, 25);
  std::normal_distribution<double> angle(0.0, 0.05);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<PointPair> pairs;
  for (int k = 0; k < 40; ++k) {
    const Eigen::Matrix3d R_i = (Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitZ()))
                                    .toRotationMatrix();
    const Eigen::Vector3d t_i(u(rng), u(rng), u(rng));
    const Eigen::Vector3d tip_R = R_i * offset + t_i;
    pairs.push_back({R.transpose() * (tip_R - T), t_i, R_i});
  }
  for (auto method : {RegistrationMethod::kSvdt, RegistrationMethod::kRobust}) {
    RegistrationOptions o;
    o.method = method;
    const RegistrationSummary s = Register(pairs, o);
    ASSERT_TRUE(s.ok()) << s.message;
    ASSERT_TRUE(s.tool_offset_mm);
    EXPECT_LT((*s.tool_offset_mm - offset).norm(), 1e-6);
    EXPECT_LT((s.R - R).norm(), 1e-8);
  }
}

// A scanner whose axes are left-handed in the robot's frame (the real hexapod data): only the
// per-axis model represents it (a negative scale); rigid fits refuse with the reason.
TEST(RegistrationTest, PerAxisScaleMapsAMirroredOctFrameAndRigidRefusesIt) {
  std::mt19937 rng(5);
  const Eigen::Matrix3d R = RandomRotation(&rng);
  const Eigen::Vector3d scale(1.6, 1.1, -0.97), T(-1.5, 1.3, 2.7), offset(0.2, -1.8, 1.4);
  std::normal_distribution<double> angle(0.0, 0.05);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<PointPair> pairs;
  for (int k = 0; k < 40; ++k) {
    const Eigen::Matrix3d R_i = (Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitX()) *
                                 Eigen::AngleAxisd(angle(rng), Eigen::Vector3d::UnitY()))
                                    .toRotationMatrix();
    const Eigen::Vector3d t_i(u(rng), u(rng), u(rng));
    pairs.push_back({scale.cwiseInverse().cwiseProduct(R.transpose() * (R_i * offset + t_i - T)), t_i, R_i});
  }
  for (auto method : {RegistrationMethod::kSvdt, RegistrationMethod::kRobust}) {
    RegistrationOptions o;
    o.method = method;
    o.scale = ScaleModel::kPerAxis;
    const RegistrationSummary s = Register(pairs, o);
    ASSERT_TRUE(s.ok()) << s.message;
    Eigen::Matrix3d M_true = R * scale.asDiagonal();
    EXPECT_LT((s.Matrix().topLeftCorner<3, 3>() - M_true).norm(), 1e-6);
    EXPECT_LT((*s.tool_offset_mm - offset).norm(), 1e-6);
    EXPECT_NEAR(s.R.determinant(), 1.0, 1e-9);
  }
  RegistrationOptions rigid;
  const RegistrationSummary s = Register(pairs, rigid);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("mirrored"), std::string::npos) << s.message;
}

TEST(RegistrationTest, RobustIgnoresOutliersAndSaysWhichTheyAre) {
  std::mt19937 rng(13);
  const Eigen::Matrix3d R = RandomRotation(&rng);
  auto pairs = Pairs(Track(), R, 1.0, Eigen::Vector3d(1, 1, 1), 0.001, &rng);
  pairs[5].p_O += Eigen::Vector3d(0.05, 0, 0);  // a 50 µm detection blunder
  pairs[17].p_O += Eigen::Vector3d(0, -0.08, 0.02);
  RegistrationOptions robust;
  const RegistrationSummary s = Register(pairs, robust);
  ASSERT_TRUE(s.ok()) << s.message;
  EXPECT_FALSE(s.inlier[5]);
  EXPECT_FALSE(s.inlier[17]);
  EXPECT_EQ(std::count(s.inlier.begin(), s.inlier.end(), true), 29);
  RegistrationOptions svdt;
  svdt.method = RegistrationMethod::kSvdt;
  const RegistrationSummary plain = Register(pairs, svdt);
  const auto angle = [&](const Eigen::Matrix3d& Rx) { return Eigen::AngleAxisd(Rx * R.transpose()).angle(); };
  EXPECT_LT(angle(s.R), 0.5 * angle(plain.R));
}

TEST(RegistrationTest, KalmanSmoothingReducesScatterWithoutBias) {
  // 200 noisy tracks: QKT's filtered points scatter less than the raw ones, and its rotation
  // error is no larger on average than QT's (the filter only uses the commanded steps).
  std::mt19937 rng(17);
  double raw_sq = 0.0, filtered_sq = 0.0, qt_angle = 0.0, qkt_angle = 0.0, mean_shift = 0.0;
  const int trials = 200;
  for (int t = 0; t < trials; ++t) {
    const Eigen::Matrix3d R = RandomRotation(&rng);
    const auto truth = Track();
    const auto pairs = Pairs(truth, R, 1.0, Eigen::Vector3d::Zero(), 0.004, &rng);
    RegistrationOptions qt, qkt;
    qt.method = RegistrationMethod::kQt;
    qkt.method = RegistrationMethod::kQkt;
    const RegistrationSummary a = Register(pairs, qt), b = Register(pairs, qkt);
    ASSERT_TRUE(a.ok() && b.ok());
    for (std::size_t k = 0; k < truth.size(); ++k) {
      raw_sq += (pairs[k].p_O - truth[k]).squaredNorm();
      filtered_sq += (b.filtered_p_O[k] - truth[k]).squaredNorm();
      mean_shift += (b.filtered_p_O[k] - truth[k]).x();
    }
    qt_angle += Eigen::AngleAxisd(a.R * R.transpose()).angle();
    qkt_angle += Eigen::AngleAxisd(b.R * R.transpose()).angle();
  }
  EXPECT_LT(filtered_sq, 0.5 * raw_sq);
  EXPECT_LT(qkt_angle, 1.05 * qt_angle);
  EXPECT_NEAR(mean_shift / (trials * 31.0), 0.0, 0.0005);  // no bias (σ of the mean ≈ 0.05 µm)
}

TEST(RegistrationTest, DegenerateTracksAreRefusedWithAReason) {
  std::mt19937 rng(19);
  std::vector<Eigen::Vector3d> line;
  for (int k = 0; k < 10; ++k) line.emplace_back(0.02 * k, 0, 0);
  RegistrationSummary s = Register(Pairs(line, Eigen::Matrix3d::Identity(), 1, Eigen::Vector3d::Zero(), 0, &rng), {});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("collinear"), std::string::npos) << s.message;
  std::vector<Eigen::Vector3d> plane;
  for (int k = 0; k < 10; ++k) plane.emplace_back(0.02 * k, 0.01 * (k % 3), 0);
  RegistrationOptions per_axis;
  per_axis.scale = ScaleModel::kPerAxis;
  s = Register(Pairs(plane, Eigen::Matrix3d::Identity(), 1, Eigen::Vector3d::Zero(), 0, &rng), per_axis);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("coplanar"), std::string::npos) << s.message;
  s = Register({}, {});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("at least 3"), std::string::npos);
}

TEST(RegistrationTest, PredictedRotationBoundsHoldAbout90PercentOfTheTime) {
  // Trajectory #1 with 1.4 µm of total noise: the 90 % bound on the rotation error should
  // contain the true error in about 90 % of 300 trials (binomial σ ≈ 1.7 %).
  std::mt19937 rng(23);
  int inside = 0;
  const int trials = 300;
  double bound_sum = 0.0;
  for (int t = 0; t < trials; ++t) {
    const Eigen::Matrix3d R = RandomRotation(&rng);
    const auto pairs = Pairs(Track(), R, 1.0, Eigen::Vector3d::Zero(), 0.0014 / std::sqrt(3.0), &rng);
    RegistrationOptions o;
    o.method = RegistrationMethod::kSvdt;
    const RegistrationSummary s = Register(pairs, o);
    const double error_deg = Eigen::AngleAxisd(s.R * R.transpose()).angle() * 180.0 / M_PI;
    inside += error_deg <= s.rotation_bound90_deg;
    bound_sum += s.rotation_bound90_deg;
  }
  std::printf("rotation error inside the predicted 90 %% bound in %d of %d trials (mean bound %.3f deg)\n", inside,
              trials, bound_sum / trials);
  EXPECT_NEAR(inside / static_cast<double>(trials), 0.90, 0.05);
}

}  // namespace
}  // namespace octcal
