// Steps 3–5 on synthetic contours: which runs are needle sections, the shortcut that skips
// fits, and the vote test against the distance it stands for.

#include "common/detection/section_ellipses.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "common/detection/ellipse_fit.h"

namespace octcal::detection {
namespace {

constexpr double kPitch_mm = 3.01 / 512;  // the paper's lateral A-scan pitch
constexpr double kDz_mm = 2.6 / 1024;     // its depth sample

// The first foreground sample of every A-scan of a line `n` A-scans long over which a circle
// of radius `radius_mm`, centred at lateral `centre_mm` and depth `depth_mm`, shows its upper
// half (−1 elsewhere): a needle crossing the section at right angles.
std::vector<int> CircleTop(int n, double centre_mm, double depth_mm, double radius_mm) {
  std::vector<int> top(static_cast<std::size_t>(n), -1);
  for (int a = 0; a < n; ++a) {
    const double dx = a * kPitch_mm - centre_mm;
    if (std::abs(dx) >= radius_mm) continue;
    top[static_cast<std::size_t>(a)] =
        static_cast<int>(std::lround((depth_mm - std::sqrt(radius_mm * radius_mm - dx * dx)) / kDz_mm));
  }
  return top;
}

TEST(SectionEllipsesTest, ANeedleCrossSectionIsOneEllipseOfItsDiameter) {
  const NeedleDetectorOptions o;
  EllipseTally tally;
  const std::vector<cv::RotatedRect> found =
      NeedleEllipses(CircleTop(512, 1.5, 1.0, 0.155), kPitch_mm, kDz_mm, o, 7, &tally);
  ASSERT_EQ(found.size(), 1u);
  const double minor = std::min(found[0].size.width, found[0].size.height);
  // The contour is rounded to 2.5 µm depth samples: the fitted diameter is within a few samples.
  EXPECT_NEAR(minor, 0.31, 0.01);
  EXPECT_NEAR(found[0].center.x, 1.5, 0.005);
  EXPECT_EQ(tally.needle, 1);
  ASSERT_EQ(tally.list.size(), 1u);
  EXPECT_EQ(tally.list[0].j, 7);
}

TEST(SectionEllipsesTest, SectionsTooThinOrTooThickAreNotNeedle) {
  const NeedleDetectorOptions o;
  EllipseTally tally;
  // A 0.1 mm wire (below half the diameter) and a 1 mm rod (above m_e = 1.25 d).
  EXPECT_TRUE(NeedleEllipses(CircleTop(512, 1.5, 1.0, 0.05), kPitch_mm, kDz_mm, o, 0, &tally).empty());
  EXPECT_TRUE(NeedleEllipses(CircleTop(512, 1.5, 1.5, 0.5), kPitch_mm, kDz_mm, o, 0, &tally).empty());
  EXPECT_EQ(tally.needle, 0);
}

TEST(SectionEllipsesTest, AFlatTissueSurfaceIsNotNeedle) {
  const NeedleDetectorOptions o;
  std::vector<int> top(512);
  for (int a = 0; a < 512; ++a) top[static_cast<std::size_t>(a)] = 600 + a / 40;  // gently sloping
  EllipseTally tally;
  EXPECT_TRUE(NeedleEllipses(top, kPitch_mm, kDz_mm, o, 0, &tally).empty());
}

// CannotBeNeedleSection skips fits whose result the needle test must refuse: wherever it says
// so, the full fit's tests refuse the run too (over random gently curved and jagged runs).
TEST(SectionEllipsesTest, TheSkippedRunsAreRunsTheFitWouldRefuse) {
  const NeedleDetectorOptions o;
  std::mt19937 random(5);
  std::normal_distribution<double> jitter(0.0, 2.0);
  int skipped = 0;
  // Only runs longer than the widest accepted ellipse (4 × m_e = 1.55 mm, 264 A-scans) can be
  // skipped.
  for (int trial = 0; trial < 300; ++trial) {
    const int length = 280 + trial % 232;
    const double curvature = 0.002 * (trial % 7);
    std::vector<cv::Point2f> points;
    for (int a = 0; a < length; ++a) {
      const double depth_samples = 500 + curvature * (a - length / 2.0) * (a - length / 2.0) + jitter(random);
      points.emplace_back(static_cast<float>(a * kPitch_mm), static_cast<float>(std::round(depth_samples) * kDz_mm));
    }
    if (!CannotBeNeedleSection(0, length, kPitch_mm, o)) continue;
    ++skipped;
    const std::optional<cv::RotatedRect> e = FitEllipse(points);
    if (!e) continue;
    const double minor = std::min(e->size.width, e->size.height), major = std::max(e->size.width, e->size.height);
    double sum_sq = 0.0;
    for (const cv::Point2f& p : points) sum_sq += std::pow(DistanceToEllipse(*e, p.x, p.y), 2);
    const bool accepted = minor <= MaxNeedleMinorMm(o) && minor >= 0.5 * o.needle_diameter_mm &&
                          major <= o.ellipse_max_axis_ratio * minor &&
                          std::sqrt(sum_sq / static_cast<double>(points.size())) <= o.ellipse_max_rms_mm;
    EXPECT_FALSE(accepted) << "trial " << trial << ": a run the shortcut skipped fits a needle ellipse";
  }
  EXPECT_GT(skipped, 100);  // the shortcut is exercised
}

// The vote test is the distance test DistanceToEllipse(e, x, z) ≤ tolerance, without its
// square roots: the same answer wherever the distance is not within rounding of the tolerance.
TEST(SectionEllipsesTest, TheVoteTestIsTheDistanceTest) {
  const cv::RotatedRect e(cv::Point2f(1.2f, 0.8f), cv::Size2f(0.36f, 0.31f), 23.0f);
  const double tolerance = 0.012;
  const VoteEllipse vote(e, tolerance);
  int votes = 0;
  for (double x = 0.9; x < 1.5; x += 0.0013) {
    for (double z = 0.5; z < 1.1; z += 0.0011) {
      const double d = DistanceToEllipse(e, x, z);
      if (std::abs(d - tolerance) < 1e-9) continue;
      EXPECT_EQ(vote.Votes(x, z), d <= tolerance) << x << ", " << z;
      votes += vote.Votes(x, z);
    }
  }
  EXPECT_GT(votes, 1000);
}

TEST(SectionEllipsesTest, FindsSectionsAcrossTheBScansToo) {
  // A needle along X crosses the Y sections (fixed i) at right angles and runs along the
  // B-scans: its ellipses are found in the Y family.
  VolumeGeometry g;
  g.nx = 64;
  g.ny = 128;
  g.nz = 1024;
  g.dx_mm = kPitch_mm;
  g.dy_mm = kPitch_mm;
  g.dz_mm = kDz_mm;
  std::vector<int> top(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny), -1);
  const std::vector<int> section = CircleTop(g.ny, 0.4, 1.0, 0.155);
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) top[static_cast<std::size_t>(j * g.nx + i)] = section[static_cast<std::size_t>(j)];
  }
  EllipseTally tally;
  const SectionEllipses found = FindNeedleEllipses(top, g, NeedleDetectorOptions{}, &tally);
  int x_family = 0, y_family = 0;
  for (const auto& list : found.x) x_family += static_cast<int>(list.size());
  for (const auto& list : found.y) y_family += static_cast<int>(list.size());
  EXPECT_EQ(x_family, 0);
  EXPECT_EQ(y_family, g.nx);
  EXPECT_EQ(tally.needle, g.nx);
  // A pixel on the section's contour votes; one above it does not.
  const int j = static_cast<int>(std::lround(0.4 / kPitch_mm));
  EXPECT_TRUE(found.Votes(g, 10, j, section[static_cast<std::size_t>(j)]));
  EXPECT_FALSE(found.Votes(g, 10, j, section[static_cast<std::size_t>(j)] - 20));
}

}  // namespace
}  // namespace octcal::detection
