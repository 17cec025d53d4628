#include "common/detection/ellipse_fit.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "common/random/splitmix64.h"

namespace octcal {
namespace {

constexpr double kPi = 3.14159265358979323846;

// The detector's contour points of a needle section: one per A-scan (lateral pitch 3.01 / 512
// mm) at the first sample (depth pitch 2.6 / 1024 mm) inside a tilted ellipse's upper half, with
// `noise_samples` of Gaussian depth noise before the rounding.
std::vector<cv::Point2f> SectionTop(SplitMix64* rng, double noise_samples) {
  constexpr double kPitch = 3.01 / 512, kDz = 2.6 / 1024;
  const double p = 0.12 + 0.08 * rng->Uniform(), q = 0.10 + 0.10 * rng->Uniform();
  const double cx = 0.5 + 2.0 * rng->Uniform(), cz = 1.0 + rng->Uniform(), tilt = (rng->Uniform() - 0.5) * 0.7;
  const double ct = std::cos(tilt), st = std::sin(tilt);
  std::vector<cv::Point2f> points;
  for (int a = static_cast<int>((cx - 0.3) / kPitch); a * kPitch < cx + 0.3; ++a) {
    const double x = a * kPitch;
    // First depth sample k with (x, k·dz) inside the ellipse.
    for (int k = static_cast<int>((cz - 0.3) / kDz); k * kDz < cz + 0.3; ++k) {
      const double dx = x - cx, dz = k * kDz - cz;
      const double s = (ct * dx + st * dz) / p, t = (-st * dx + ct * dz) / q;
      if (s * s + t * t <= 1.0) {
        const double z = std::round(k + noise_samples * rng->Gaussian()) * kDz;
        points.emplace_back(static_cast<float>(x), static_cast<float>(z));
        break;
      }
    }
  }
  return points;
}

// A long, gently curved surface run like the tissue's (one point per A-scan, rounded depths).
std::vector<cv::Point2f> SurfaceRun(SplitMix64* rng) {
  constexpr double kPitch = 3.01 / 512, kDz = 2.6 / 1024;
  const int n = 6 + static_cast<int>(rng->Uniform() * 300);
  const double z0 = 0.5 + rng->Uniform(), slope = (rng->Uniform() - 0.5) * 0.4, bend = (rng->Uniform() - 0.5) * 0.5;
  std::vector<cv::Point2f> points;
  for (int a = 0; a < n; ++a) {
    const double x = 0.2 + a * kPitch;
    const double z = z0 + slope * (x - 0.2) + bend * (x - 0.2) * (x - 0.2) + 0.004 * rng->Gaussian();
    points.emplace_back(static_cast<float>(x), static_cast<float>(std::round(z / kDz) * kDz));
  }
  return points;
}

// Angle difference in degrees modulo 180 (an ellipse is symmetric under a half turn).
double AngleGapDeg(double a, double b) {
  const double d = std::fmod(std::fabs(a - b), 180.0);
  return std::min(d, 180.0 - d);
}

// Both solve the same least-squares problems, OpenCV by SVD, FitEllipse by QR; in double they
// agree to ~1e-12 relative for these well-conditioned sets, so the float results may differ by
// the last bits only: 1e-5 relative on centres and axes (a few float ulps of a 1 mm coordinate;
// far below the detector's tolerances of tens of µm). The angle is compared as a rotation of the
// longer axis: an error δ moves the ellipse's points by ≈ δ·(major − minor) / 2, held to 1e-5 mm.
void ExpectSameAsOpenCv(const std::vector<cv::Point2f>& points, const char* what, int index) {
  const cv::RotatedRect expected = cv::fitEllipse(points);
  const std::optional<cv::RotatedRect> got = FitEllipse(points);
  ASSERT_TRUE(got.has_value()) << what << " " << index << ": " << points.size() << " points";
  const double size = std::max(expected.size.width, expected.size.height);
  const double tol = 1e-5 * std::max(1.0, size);
  EXPECT_NEAR(got->center.x, expected.center.x,
              1e-5 * std::max(1.0, std::fabs(static_cast<double>(expected.center.x))) + tol)
      << what << " " << index;
  EXPECT_NEAR(got->center.y, expected.center.y,
              1e-5 * std::max(1.0, std::fabs(static_cast<double>(expected.center.y))) + tol)
      << what << " " << index;
  EXPECT_NEAR(got->size.width, expected.size.width, tol) << what << " " << index;
  EXPECT_NEAR(got->size.height, expected.size.height, tol) << what << " " << index;
  const double half_difference = 0.5 * std::fabs(expected.size.height - expected.size.width);
  EXPECT_LE(AngleGapDeg(got->angle, expected.angle) * kPi / 180.0 * half_difference, 1e-5) << what << " " << index;
}

TEST(FitEllipse, SameAsOpenCvOnNeedleSections) {
  SplitMix64 rng(11);
  for (int i = 0; i < 400; ++i) ExpectSameAsOpenCv(SectionTop(&rng, i % 2 == 0 ? 0.0 : 1.5), "section", i);
}

TEST(FitEllipse, SameAsOpenCvOnSurfaceRuns) {
  SplitMix64 rng(12);
  for (int i = 0; i < 400; ++i) ExpectSameAsOpenCv(SurfaceRun(&rng), "surface run", i);
}

TEST(FitEllipse, SameAsOpenCvOnScatteredPoints) {
  SplitMix64 rng(13);
  for (int i = 0; i < 400; ++i) {
    std::vector<cv::Point2f> points(6 + static_cast<std::size_t>(rng.Uniform() * 60));
    for (cv::Point2f& p : points)
      p = cv::Point2f(static_cast<float>(10.0 * rng.Uniform()), static_cast<float>(3.0 * rng.Uniform()));
    ExpectSameAsOpenCv(points, "scattered", i);
  }
}

// The condition number of cv::fitEllipse's first design matrix for these points (its
// normalisation replicated).
double DesignConditionNumber(const std::vector<cv::Point2f>& points) {
  cv::Point2f c(0.0f, 0.0f);
  for (const cv::Point2f& p : points) c += p;
  c.x /= static_cast<float>(points.size());
  c.y /= static_cast<float>(points.size());
  double s = 0.0;
  for (const cv::Point2f& p : points) s += std::fabs(p.x - c.x) + std::fabs(p.y - c.y);
  Eigen::MatrixXd a(static_cast<Eigen::Index>(points.size()), 5);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double x = (points[i].x - c.x) * 100.0 / s, y = (points[i].y - c.y) * 100.0 / s;
    a.row(static_cast<Eigen::Index>(i)) << -x * x, -y * y, -x * y, x, y;
  }
  const Eigen::VectorXd sigma = Eigen::JacobiSVD<Eigen::MatrixXd>(a).singularValues();
  return sigma(0) / sigma(4);
}

// Nearly flat arcs: condition numbers of 10⁴–10⁷, where FitEllipse leaves the normal equations
// (κ² ≥ 10⁶) for QR, and OpenCV does not yet find the matrix singular (κ < 8·10⁶).
TEST(FitEllipse, SameAsOpenCvOnIllConditionedArcs) {
  for (const auto& [curvature, n] : {std::pair{0.1, 40}, std::pair{0.01, 40}, std::pair{0.01, 200}}) {
    std::vector<cv::Point2f> points;
    for (int a = 0; a < n; ++a) {
      const double x = 0.0059 * a, d = x - 0.0059 * n / 2;
      points.emplace_back(static_cast<float>(x), static_cast<float>(1.0 + curvature * d * d));
    }
    const double kappa = DesignConditionNumber(points);
    ASSERT_GT(kappa, 1e3) << curvature << " " << n;
    ASSERT_LT(kappa, 1.0 / FLT_EPSILON) << curvature << " " << n;
    ExpectSameAsOpenCv(points, "ill-conditioned arc", n);
  }
}

TEST(FitEllipse, FivePointsAreOpenCvsDirectFit) {
  const std::vector<cv::Point2f> points = {{0, 1}, {1, 0}, {0, -1}, {-1.5f, 0}, {0.7f, 0.7f}};
  const cv::RotatedRect expected = cv::fitEllipse(points);
  const std::optional<cv::RotatedRect> got = FitEllipse(points);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->center, expected.center);
  EXPECT_EQ(got->size, expected.size);
  EXPECT_EQ(got->angle, expected.angle);
}

// Collinear points (a flat run of equal depths) leave the conic undetermined: OpenCV would fit
// jittered copies, different at every call; FitEllipse reports that there is no ellipse.
TEST(FitEllipse, CollinearPointsHaveNoEllipse) {
  std::vector<cv::Point2f> flat, sloped;
  for (int a = 0; a < 40; ++a) {
    flat.emplace_back(0.0059f * static_cast<float>(a), 1.25f);
    sloped.emplace_back(0.0059f * static_cast<float>(a), 0.5f + 0.01f * static_cast<float>(a));
  }
  EXPECT_FALSE(FitEllipse(flat).has_value());
  EXPECT_FALSE(FitEllipse(sloped).has_value());
}

TEST(FitEllipse, RejectsFewerThanFivePoints) {
  const std::vector<cv::Point2f> four = {{0, 1}, {1, 0}, {0, -1}, {-1, 0}};
  try {
    FitEllipse(four);
    FAIL() << "four points accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("got 4"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace octcal
