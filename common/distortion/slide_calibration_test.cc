#include "common/distortion/slide_calibration.h"

#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "common/simulation/oct_renderer.h"
#include "common/simulation/simulated_world.h"

namespace octcal {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// The scanner under test: the paper's pivots, perturbed.
FanModel TrueModel() { return FanModel{1.43, 140.0, 1.21, 460.0}; }

Volume SlideVolume(double tilt_x_deg, double tilt_y_deg, double depth_mm, double noise_sigma, std::uint64_t seed) {
  Scene scene;
  SlideModel slide;
  slide.p_Point_O = Eigen::Vector3d(1.5, 1.55, depth_mm);
  slide.normal_O = (Eigen::AngleAxisd(tilt_x_deg * kDeg, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(tilt_y_deg * kDeg, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ());
  scene.slide = slide;
  OctRealism realism;
  realism.added_noise_sigma = noise_sigma;
  realism.threads = 2;
  return RenderOctVolume(scene, PaperGeometry(VolumeSize::kFull), TrueModel(), realism, seed);
}

// Largest distance between the true and the estimated correction over a grid spanning the
// whole raw field of view, after the best rigid alignment (which the hand-eye transform
// absorbs; see the identifiability note in fan_model.h).
double MaxCorrectionErrorAfterRigidAlignment(const FanModel& estimate) {
  const Eigen::Vector3d extent = PaperGeometry(VolumeSize::kFull).Extent_mm();
  Eigen::Matrix3Xd truth(3, 1000), est(3, 1000);
  int n = 0;
  for (int a = 0; a < 10; ++a)
    for (int b = 0; b < 10; ++b)
      for (int c = 0; c < 10; ++c, ++n) {
        const Eigen::Vector3d p(extent.x() * a / 9.0, extent.y() * b / 9.0, extent.z() * c / 9.0);
        truth.col(n) = TrueModel().Correct(p);
        est.col(n) = estimate.Correct(p);
      }
  const Eigen::Matrix4d T = Eigen::umeyama(est, truth, false);
  const Eigen::Matrix3Xd aligned = (T.topLeftCorner<3, 3>() * est).colwise() + T.topRightCorner<3, 1>();
  return (aligned - truth).colwise().norm().maxCoeff();
}

class SlideCalibrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    clean_.push_back(SlideVolume(0.7, -0.4, 1.1, 0.0, 11));
    clean_.push_back(SlideVolume(-1.0, 0.8, 1.4, 0.0, 12));
    noisy_.push_back(SlideVolume(0.7, -0.4, 1.1, 20.0, 13));
    noisy_.push_back(SlideVolume(-1.0, 0.8, 1.4, 20.0, 14));
  }
  static void TearDownTestSuite() {
    clean_.clear();
    noisy_.clear();
  }
  static SlideCalibrationSummary Calibrate(const std::vector<Volume>& volumes) {
    std::vector<const Volume*> pointers;
    for (const Volume& v : volumes) pointers.push_back(&v);
    return CalibrateFromSlides(pointers, SlideCalibrationOptions{});
  }
  static std::vector<Volume> clean_, noisy_;
};
std::vector<Volume> SlideCalibrationTest::clean_, SlideCalibrationTest::noisy_;

TEST_F(SlideCalibrationTest, RecoversTheCorrectionWithoutNoise) {
  const SlideCalibrationSummary s = Calibrate(clean_);
  ASSERT_TRUE(s.ok()) << s.message;
  const double max_error = MaxCorrectionErrorAfterRigidAlignment(s.model);
  std::printf(
      "[sigma 0] %s\n  z_xc %.2f (true 140), z_yc %.2f (true 460); paper recipe "
      "z_xc %.2f, z_yc %.2f; max correction error after rigid alignment %.3f um\n",
      s.message.c_str(), s.model.z_xc, s.model.z_yc, s.paper_recipe.z_xc, s.paper_recipe.z_yc, 1000 * max_error);
  // Issue #2 targets: pivot distances within 5 %, correction within 2 µm, flatness ≤ 1 µm.
  EXPECT_NEAR(s.model.z_xc, 140.0, 0.05 * 140.0);
  EXPECT_NEAR(s.model.z_yc, 460.0, 0.05 * 460.0);
  EXPECT_LT(max_error, 0.002);
  EXPECT_LE(s.flatness_rms_after_mm, 0.001);
  // The raw slide is curved by several µm (the sagitta of z_xc over 3 mm is ~8 µm), so the
  // correction must have flattened it.
  EXPECT_GT(s.flatness_rms_before_mm, 2.0 * s.flatness_rms_after_mm);
}

TEST_F(SlideCalibrationTest, StaysUsefulWithTheNoiseOfSigma20) {
  const SlideCalibrationSummary s = Calibrate(noisy_);
  ASSERT_TRUE(s.ok()) << s.message;
  const double max_error = MaxCorrectionErrorAfterRigidAlignment(s.model);
  std::printf(
      "[sigma 20] %s\n  z_xc %.2f, z_yc %.2f; paper recipe z_xc %.2f, z_yc %.2f; max "
      "correction error %.3f um\n",
      s.message.c_str(), s.model.z_xc, s.model.z_yc, s.paper_recipe.z_xc, s.paper_recipe.z_yc, 1000 * max_error);
  // With noise the surface depths scatter more, but 130k A-scans still pin the curvature:
  // allow twice the clean-data tolerances.
  EXPECT_NEAR(s.model.z_xc, 140.0, 0.10 * 140.0);
  EXPECT_LT(max_error, 0.004);
}

TEST_F(SlideCalibrationTest, FitsTheSameFromSurfacesFoundOneVolumeAtATime) {
  // What the distortion service does: find each slide's surface as it arrives, keep only that.
  std::vector<SurfacePoint> points;
  for (std::size_t v = 0; v < clean_.size(); ++v) {
    const std::vector<SurfacePoint> found = FindSlideSurface(clean_[v], static_cast<int>(v), {});
    points.insert(points.end(), found.begin(), found.end());
  }
  const VolumeGeometry& g = clean_.front().geometry();
  const SlideCalibrationSummary from_surfaces =
      CalibrateFromSlideSurfaces(g, static_cast<int>(clean_.size()), points, {});
  const SlideCalibrationSummary from_volumes = Calibrate(clean_);
  ASSERT_TRUE(from_surfaces.ok()) << from_surfaces.message;
  // The same points through the same fit: the same model, bit for bit.
  EXPECT_EQ(from_surfaces.model.z_xc, from_volumes.model.z_xc);
  EXPECT_EQ(from_surfaces.model.z_yc, from_volumes.model.z_yc);
  EXPECT_EQ(from_surfaces.points_used, from_volumes.points_used);
  EXPECT_EQ(from_surfaces.message, from_volumes.message);

  // A point of a volume that is not among them is refused, naming the index.
  points.back().volume = 2;
  const SlideCalibrationSummary refused = CalibrateFromSlideSurfaces(g, 2, points, {});
  EXPECT_FALSE(refused.ok());
  EXPECT_NE(refused.message.find("volume 2"), std::string::npos) << refused.message;
  EXPECT_FALSE(CalibrateFromSlideSurfaces(g, 0, {}, {}).ok());
}

TEST_F(SlideCalibrationTest, RefusesAVolumeWithoutASlide) {
  Scene empty;
  const Volume v = RenderOctVolume(empty, PaperGeometry(VolumeSize::kTiny), FanModel::Paper(), OctRealism{}, 3);
  const SlideCalibrationSummary s = CalibrateFromSlides({&v}, SlideCalibrationOptions{});
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message.find("no flat surface"), std::string::npos) << s.message;
}

TEST(SlideCalibrationOptionsTest, Validates) {
  SlideCalibrationOptions o;
  std::string error;
  EXPECT_TRUE(o.IsValid(&error));
  o.outlier_mad_factor = 0.5;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_NE(error.find("outlier_mad_factor"), std::string::npos);
  EXPECT_THROW(CalibrateFromSlides({}, o), std::invalid_argument);
}

}  // namespace
}  // namespace octcal
