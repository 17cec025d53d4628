// The closed-form solvers agree with PCL's TransformationEstimationSVD and OpenCV's Umeyama
// (cv::estimateAffine3D with force_rotation) on noise-free point sets.

#include <random>

#include <gtest/gtest.h>
#include <pcl/point_types.h>
#include <pcl/registration/transformation_estimation_svd.h>
#include <opencv2/calib3d.hpp>

#include "common/registration/registration.h"

namespace octcal {
namespace {

TEST(ThirdPartyAgreementTest, PclAndOpenCvGiveTheSameTransform) {
  std::mt19937 rng(29);
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 3.0);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Matrix3d R = Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized().toRotationMatrix();
    const Eigen::Vector3d T(u(rng) * 10, -u(rng) * 10, u(rng) * 20);
    std::vector<PointPair> pairs;
    pcl::PointCloud<pcl::PointXYZ> src, dst;
    std::vector<cv::Point3d> cv_src, cv_dst;
    for (int k = 0; k < 15; ++k) {
      const Eigen::Vector3d p(u(rng), u(rng), u(rng));
      const Eigen::Vector3d q = R * p + T;
      pairs.push_back({p, q, std::nullopt});
      cv_src.emplace_back(p.x(), p.y(), p.z());
      cv_dst.emplace_back(q.x(), q.y(), q.z());
    }
    RegistrationOptions o;
    o.method = RegistrationMethod::kSvdt;
    const RegistrationSummary ours = Register(pairs, o);
    ASSERT_TRUE(ours.ok()) << ours.message;
    o.method = RegistrationMethod::kQt;
    const RegistrationSummary horn = Register(pairs, o);

    // PCL works in float: its agreement is bounded by single precision over a ~30 mm scene.
    for (const PointPair& p : pairs) {
      src.push_back(
          pcl::PointXYZ(static_cast<float>(p.p_O.x()), static_cast<float>(p.p_O.y()), static_cast<float>(p.p_O.z())));
      dst.push_back(
          pcl::PointXYZ(static_cast<float>(p.p_R.x()), static_cast<float>(p.p_R.y()), static_cast<float>(p.p_R.z())));
    }
    pcl::registration::TransformationEstimationSVD<pcl::PointXYZ, pcl::PointXYZ, double> pcl_svd;
    Eigen::Matrix4d pcl_T = Eigen::Matrix4d::Identity();
    pcl_svd.estimateRigidTransformation(src, dst, pcl_T);
    EXPECT_LT((pcl_T - ours.Matrix()).cwiseAbs().maxCoeff(), 1e-5) << "PCL (float points)";

    double scale = 0.0;
    const cv::Mat cv_T = cv::estimateAffine3D(cv_src, cv_dst, &scale, true);
    ASSERT_EQ(cv_T.rows, 3);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 4; ++c) {
        EXPECT_NEAR(cv_T.at<double>(r, c), ours.Matrix()(r, c), 1e-9) << "OpenCV";
        EXPECT_NEAR(horn.Matrix()(r, c), ours.Matrix()(r, c), 1e-9) << "QT vs SVDT";
      }
  }
}

}  // namespace
}  // namespace octcal
