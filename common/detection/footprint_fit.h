#pragma once

/// @file
/// The footprint near the tip, in en-face coordinates (s along the axis, v across it). A
/// cylinder of radius R cut by a plane at slope k to its axis (a bevel, up or down) is seen from
/// above with half-width h(s) = √(2Ru − u²), u = min(R, k·(s₀ − s)) for s < s₀ and 0 beyond:
/// a chord of the cross-section at height u. Every A-scan of the window is a sample of that
/// shape, in (label 1) or out (label 0); a sigmoid of width τ makes the fit differentiable.
/// Residual: label − σ((h(s) − |v − v_c|) / τ). All the window's residuals are one cost function
/// (one block of ~10³ rows instead of ~10³ blocks of one: Ceres's per-block work was most of the fit).

#include <vector>

namespace octcal::detection {

/// An A-scan of the window near the tip: en-face position (s along the axis, v across it, mm)
/// and whether it is in the needle's footprint.
struct WindowSample {
  double s, v;
  bool in;
};

/// The fitted shape: the tip's position s₀ along the axis and v_c across it, the bevel's slope k
/// and the radius R (mm), and the RMS of the residuals.
struct FootprintFit {
  double s0 = 0.0, v_c = 0.0, slope = 0.0, radius = 0.0, rms = 0.0;
  bool ok = false;
};

/// Fits s₀, k, v_c and R (Ceres) to `window`, starting from the bevel reaching full width at
/// the window's far end `s_max`; `tau` is the sigmoid's width, `length` the window's length
/// (s₀ stays within ±length of s_max). ok = false with fewer than 8 footprint A-scans or when
/// the solver gives no usable solution.
FootprintFit FitFootprint(const std::vector<WindowSample>& window, double s_max, double tau, double length);

}  // namespace octcal::detection
