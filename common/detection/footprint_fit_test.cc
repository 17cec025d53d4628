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
  double roll_rad = 0.0;
  // Drawn from the geometry, not from the fit's closed form: (s, v) is in the footprint when
  // some point (a, b) of the tube's cross-section above it, a = v − v_c, survives the cut
  // n_φ·q ≤ k (s₀ − s) − R (searched over b in steps of R/2000).
  bool Contains(double s, double v) const {
    const double a = v - v_c, c = slope * (s0 - s) - radius;
    if (std::abs(a) >= radius || c < -radius) return false;
    const double b_max = std::sqrt(radius * radius - a * a);
    for (double b = -b_max; b <= b_max; b += radius / 2000.0) {
      if (std::sin(roll_rad) * a + std::cos(roll_rad) * b <= c) return true;
    }
    return false;
  }
  double TipV() const { return v_c - radius * std::sin(roll_rad); }
};

// The A-scans of the paper's full-size lattice (5.9 µm × 24.2 µm) around the tip, with the
// needle's axis at `angle_deg` to X; s_max is the largest s of a footprint A-scan (as the
// locator sets it).
constexpr double kDx = 3.01 / 512, kDy = 3.10 / 128;

// The lattice's A-scan spacing across a needle at `angle_deg` to X (as the locator computes it).
double AcrossSpacing(double angle_deg) {
  const double a = angle_deg * M_PI / 180.0;
  return std::hypot(std::sin(a) * kDx, std::cos(a) * kDy);
}

std::vector<WindowSample> Window(const Footprint& f, double angle_deg, double length, double* s_max) {
  const double dx = kDx, dy = kDy, a = angle_deg * M_PI / 180.0;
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
// taper) to 10 %, the bevel's slope to 15 %. A bevel facing up keeps the symmetric fit: no roll.
TEST(FootprintFitTest, RecoversTheTipOfItsOwnModel) {
  const double length = 0.3, tau = 0.3 * 3.01 / 512;
  for (const double angle : {0.0, 20.0, 75.0, 90.0}) {
    for (const double bevel_deg : {15.0, 20.0, 30.0}) {
      const Footprint truth{0.0123, std::tan(bevel_deg * M_PI / 180.0), 0.0041, 0.155};
      double s_max = 0.0;
      const std::vector<WindowSample> window = Window(truth, angle, length, &s_max);
      const FootprintFit fit = FitFootprint(window, s_max, tau, length, 0.31 / 2, AcrossSpacing(angle));
      ASSERT_TRUE(fit.ok) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_EQ(fit.roll_rad, 0.0) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.s0, truth.s0, 0.006) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.v_c, truth.v_c, 0.001) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.radius / truth.radius, 1.0, 0.10) << angle << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.slope / truth.slope, 1.0, 0.15) << angle << "°, bevel " << bevel_deg << "°";
    }
  }
}

// A bevel rolled about the axis by 30° (its footprint tapers on one side more than on the
// other): the cut's closing point along the axis to a quarter of the B-scan spacing as above,
// and the sharp point across it — where the symmetric chord is off by R sin φ (78 µm) —
// to 3 µm, half an A-scan spacing. The roll itself is not asserted: near the sharp point it
// trades with k and R (footprint_fit.h). Beyond 45° the symmetric fit is kept by design
// (footprint_fit.h: there the fitted roll scattered the tips more than it corrected them).
// Nearer the 45° limit the fit falls on either side of it (measured: at ±40° and ±45° the
// symmetric fit was kept for some bevels of 12°, 20° and 30° — the rolled one either fitted a
// roll past the limit or did not fit better), so those rolls are not asserted.
TEST(FootprintFitTest, RecoversTheTipOfARolledBevel) {
  const double length = 0.3, tau = 0.3 * 3.01 / 512;
  for (const double roll_deg : {30.0, -30.0}) {
    for (const double bevel_deg : {12.0, 20.0, 30.0}) {
      Footprint truth{0.0123, std::tan(bevel_deg * M_PI / 180.0), 0.0041, 0.155};
      truth.roll_rad = roll_deg * M_PI / 180.0;
      double s_max = 0.0;
      const std::vector<WindowSample> window = Window(truth, 20.0, length, &s_max);
      const FootprintFit fit = FitFootprint(window, s_max, tau, length, 0.31 / 2, AcrossSpacing(20.0));
      ASSERT_TRUE(fit.ok) << roll_deg << "°, bevel " << bevel_deg << "°";
      EXPECT_NE(fit.roll_rad, 0.0) << roll_deg << "°, bevel " << bevel_deg << "°: the rolled fit is kept";
      EXPECT_NEAR(fit.s0, truth.s0, 0.006) << roll_deg << "°, bevel " << bevel_deg << "°";
      EXPECT_NEAR(fit.tip_v, truth.TipV(), 0.003) << roll_deg << "°, bevel " << bevel_deg << "°";
    }
  }
}

// A bevel facing sideways: the symmetric silhouette is kept (roll 0, the tip on the axis line).
TEST(FootprintFitTest, KeepsTheSymmetricFitBeyondA45DegreeRoll) {
  const double length = 0.3, tau = 0.3 * 3.01 / 512;
  for (const double roll_deg : {60.0, 90.0, -90.0}) {
    Footprint truth{0.0123, std::tan(20.0 * M_PI / 180.0), 0.0041, 0.155};
    truth.roll_rad = roll_deg * M_PI / 180.0;
    double s_max = 0.0;
    const std::vector<WindowSample> window = Window(truth, 20.0, length, &s_max);
    const FootprintFit fit = FitFootprint(window, s_max, tau, length, 0.31 / 2, AcrossSpacing(20.0));
    ASSERT_TRUE(fit.ok) << roll_deg << "°";
    EXPECT_EQ(fit.roll_rad, 0.0) << roll_deg << "°";
    EXPECT_EQ(fit.tip_v, fit.v_c) << roll_deg << "°";
  }
}

TEST(FootprintFitTest, TooFewFootprintAScansIsNoFit) {
  std::vector<WindowSample> window;
  for (int n = 0; n < 7; ++n) window.push_back({-0.01 * n, 0.0, true});
  for (int n = 0; n < 100; ++n) window.push_back({-0.001 * n, 0.2, false});
  EXPECT_FALSE(FitFootprint(window, 0.0, 0.002, 0.3, 0.155, 0.006).ok);
}

}  // namespace
}  // namespace octcal::detection
