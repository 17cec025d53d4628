#pragma once

/// @file
/// The footprint near the tip, in en-face coordinates (s along the axis, v across it). A tube of
/// radius R is cut by a bevel plane at slope k to its axis, the plane's normal rolled by φ about
/// the axis. In the cross-section at s, with q = (a, b) (a across, b up, centred on the axis
/// line v_c), the metal left is the disc |q| ≤ R on the far side of the cut:
///
///   n_φ · q ≤ c(s),   n_φ = (sin φ, cos φ),   c(s) = min(R, k·(s₀ − s) − R)   (c < −R: none),
///
/// and what the beam sees from above is its horizontal extent [a_lo(s), a_hi(s)]: the disc's
/// extreme points ±R where they are inside the cut, otherwise the chord's end points
/// a = c sin φ ± √(R² − c²) cos φ:
///
///   a_hi = R if R sin φ ≤ c, else c sin φ + √(R² − c²) cos φ,
///   a_lo = −R if −R sin φ ≤ c, else c sin φ − √(R² − c²) cos φ.
///
/// φ = 0 (bevel up) or 180° (down) gives the symmetric chord h(s) = √(2Ru − u²), u = c + R;
/// a bevel facing sideways (φ = ±90°) one straight edge and one that tapers. A roll and its
/// mirror about the horizontal (φ, 180° − φ) have the same silhouette, so φ ∈ [−90°, 90°].
/// The sharp point — the tip — is where the cut closes, q = −R n_φ: en-face at
/// (s₀, v_c − R sin φ). Every A-scan of the window is a sample of that shape, in (label 1) or out
/// (label 0); a sigmoid of width τ makes the fit differentiable. Residual:
/// label − σ(min(v − v_c − a_lo, a_hi − (v − v_c)) / τ). All the window's residuals are one cost
/// function (one block of ~10³ rows instead of ~10³ blocks of one: Ceres's per-block work was most
/// of the fit).

#include <vector>

namespace octcal::detection {

/// An A-scan of the window near the tip: en-face position (s along the axis, v across it, mm)
/// and whether it is in the needle's footprint.
struct WindowSample {
  double s, v;
  bool in;
};

/// The fitted shape: the cut's closing point s₀ along the axis, the axis line v_c across it, the
/// bevel's slope k, the radius R (mm), the roll φ (rad, [−π/2, π/2]), the tip across the axis
/// tip_v = v_c − R sin φ (mm), and the RMS of the residuals.
struct FootprintFit {
  double s0 = 0.0, v_c = 0.0, slope = 0.0, radius = 0.0, roll_rad = 0.0, tip_v = 0.0, rms = 0.0;
  bool ok = false;
};

/// Fits the footprint twice (Ceres) and keeps one fit:
/// - symmetric: s₀, k, v_c, R with φ = 0, started from the footprint's end `s_max` and its
///   median line (the detector's model before the roll, unchanged: a bevel facing up or down
///   keeps its tip to the last bit);
/// - rolled: s₀, k, v_c, R and φ, from seven rolls −90°…90° with a sigmoid 4× wider, then
///   refined; R within 0.7–1.4 × the larger of `radius` (the needle's nominal radius, mm) and the
///   footprint's half width, since near the sharp point R, k and φ are not separable from the
///   labels alone (the cut's width grows as √(2R·k·Δs)·cos φ).
/// The rolled fit is kept only when (1) its label RMS is lower; (2) its sharp point lies at least
/// `across_spacing_mm` (the A-scan spacing across the needle) from its axis line, R |sin φ| ≥ it:
/// a smaller offset is below what the labels sample, and there a free roll only trades with the
/// axis line (added across-needle scatter, measured); (3) |φ| ≤ 45°: beyond, the cut's chord is
/// nearer vertical than horizontal, the silhouette's tapering edge nearly straight, and φ trades
/// with k and s₀ — on the simulated side rolls (60°–120°, 240°–300°) the rolled tips scattered
/// 1.5–2× more than the symmetric ones (docs/real-data.md). `tau` is the sigmoid's width,
/// `length` the window's length (s₀ stays within ±length of s_max). ok = false with fewer than 8
/// footprint A-scans or when neither solver gives a usable solution. `fit_roll` false: the
/// symmetric fit only.
FootprintFit FitFootprint(const std::vector<WindowSample>& window, double s_max, double tau, double length,
                          double radius, double across_spacing_mm, bool fit_roll = true);

}  // namespace octcal::detection
