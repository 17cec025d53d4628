// The footprint fit on footprints drawn from its own model: it finds the tip between the
// B-scans, to a fraction of their spacing.

#include "common/detection/footprint_fit.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace octcal::detection {
namespace {

struct Footprint {
  double s0, slope, v_c, radius;
  // h(s) = √(2Ru − u²), u = min(R, k (s₀ − s)) for s < s₀, else no footprint.
  bool Contains(double s, double v) const {
    if (s >= s0) return false;
    const double u = std::min(radius, slope * (s0 - s));
    return std::abs(v - v_c) < std::sqrt(std::max(0.0, 2.0 * radius * u - u * u));
  }
};

// The A-scans of the paper's full-size lattice (5.9 µm × 24.2 µm) around the tip, with the
// needle's axis at `angle_deg` to X; s_max is the largest s of a footprint A-scan (as the
// locator sets it).
std::vector<WindowSample> Window(const Footprint& f, double angle_deg, double length, double* s_max) {
  const double dx = 3.01 / 512, dy = 3.10 / 128, a = angle_deg * M_PI / 180.0;
  std::vector<WindowSample> window;
  *s_max = -1e9;
  for (int j = -40; j <= 40; ++j) {
    for (int i = -150; i <= 150; ++i) {
      const double x = i * dx, y = j * dy;
      const double s = std::cos(a) * x + std::sin(a) * y, v = -std::sin(a) * x + std::cos(a) * y;
      if (s < f.s0 - length || s > f.s0 + 0.05 || std::abs(v - f.v_c) > 0.3) continue;
      const bool in = f.Contains(s, v);
      if (in) *s_max = std::max(*s_max, s);
      window.push_back({s, v, in});
    }
  }
  return window;
}

// Noise-free labels on the full-size lattice: the tip's position along the axis to a quarter
// of the B-scan spacing (6 µm; the tip detector's accuracy tests hold it to 2–4 µm over whole
// volumes), across it to a micrometre; the radius (a nuisance parameter: it only shapes the
// taper) to 10 %, the bevel's slope to 15 %.
TEST(FootprintFitTest, RecoversTheTipOfItsOwnModel) {
  const double length = 0.3, tau = 0.3 * 3.01 / 512;
  for (const double angle : {0.0, 20.0, 75.0, 90.0}) {
    for (const double bevel_deg : {15.0, 20.0, 30.0}) {
      const Footprint truth{0.0123, std::tan(bevel_deg * M_PI / 180.0), 0.0041, 0.155};
      double s_max = 0.0;
      const std::vector<WindowSample> window = Window(truth, angle, length, &s_max);
      const FootprintFit fit = FitFootprint(window, s_max, tau, length);
      ASSERT_TRUE(fit.ok) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.s0, truth.s0, 0.006) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.v_c, truth.v_c, 0.001) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.radius / truth.radius, 1.0, 0.10) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.slope / truth.slope, 1.0, 0.15) << angle << "°, bevel " << bevel_deg << "°";
    }
  }
}

TEST(FootprintFitTest, TooFewFootprintAScansIsNoFit) {
  std::vector<WindowSample> window;
  for (int n = 0; n < 7; ++n) window.push_back({-0.01 * n, 0.0, true});
  for (int n = 0; n < 100; ++n) window.push_back({-0.001 * n, 0.2, false});
  EXPECT_FALSE(FitFootprint(window, 0.0, 0.002, 0.3).ok);
}

}  // namespace
}  // namespace octcal::detection
