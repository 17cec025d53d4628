#include "common/detection/footprint_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <ceres/ceres.h>

namespace octcal::detection {
namespace {

// The symmetric silhouette (a bevel facing up or down): residual per A-scan
// label − σ((h(s) − |v − v_c|) / τ). Kept as main had it, term for term, so that a bevel facing
// up gets the very same tip as before the roll was modelled.
struct SymmetricFootprintCost {
  SymmetricFootprintCost(const std::vector<WindowSample>& samples, double tau_mm) : window(samples), tau(tau_mm) {}
  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    using std::abs;
    using std::exp;
    using std::sqrt;
    const T* shape = parameters[0];  // s₀, log k, v_c, R
    const T R = shape[3], k = exp(shape[1]);
    for (std::size_t n = 0; n < window.size(); ++n) {
      const WindowSample& w = window[n];
      T u = k * (shape[0] - T(w.s));
      if (u > R) u = R;
      const T h2 = T(2.0) * R * u - u * u;
      const T h = h2 > T(1e-12) ? sqrt(h2) : T(0.0);
      const T d = h - abs(T(w.v) - shape[2]);
      residuals[n] = T(w.in ? 1.0 : 0.0) - T(1.0) / (T(1.0) + exp(-d / T(tau)));
    }
    return true;
  }
  const std::vector<WindowSample>& window;
  double tau;
};

// Residual per A-scan: label − σ(min(v' − a_lo, a_hi − v') / τ), v' = v − v_c, with the
// silhouette [a_lo, a_hi] of footprint_fit.h.
struct FootprintCost {
  FootprintCost(const std::vector<WindowSample>& samples, double tau_mm) : window(samples), tau(tau_mm) {}
  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    using std::cos;
    using std::exp;
    using std::sin;
    using std::sqrt;
    const T* shape = parameters[0];  // s₀, log k, v_c, R, φ
    const T k = exp(shape[1]), R = shape[3], sin_phi = sin(shape[4]), cos_phi = cos(shape[4]);
    for (std::size_t n = 0; n < window.size(); ++n) {
      const WindowSample& w = window[n];
      T c = k * (shape[0] - T(w.s)) - R;
      if (c > R) c = R;
      if (c < -R) c = -R;  // beyond the tip: both edges at the sharp point, d = −|v' − a_tip|
      const T w2 = R * R - c * c;
      const T half_chord = w2 > T(1e-12) ? sqrt(w2) : T(0.0);
      const T a_hi = R * sin_phi <= c ? R : c * sin_phi + half_chord * cos_phi;
      const T a_lo = -R * sin_phi <= c ? -R : c * sin_phi - half_chord * cos_phi;
      const T v = T(w.v) - shape[2];
      // The sigmoid's argument is clamped to ±30 (σ within 1e-13 of 0 or 1): beyond exp's range
      // its derivative would be inf/inf.
      T x = std::min(v - a_lo, a_hi - v) / T(tau);
      if (x > T(30.0)) x = T(30.0);
      if (x < T(-30.0)) x = T(-30.0);
      residuals[n] = T(w.in ? 1.0 : 0.0) - T(1.0) / (T(1.0) + exp(-x));
    }
    return true;
  }
  const std::vector<WindowSample>& window;
  double tau;
};

// The symmetric fit: main's, unchanged (start, bounds, solver).
FootprintFit FitSymmetric(const std::vector<WindowSample>& window, double s_max, double tau, double length) {
  FootprintFit fit;
  std::vector<double> v_in;
  for (const WindowSample& w : window) {
    if (w.in) v_in.push_back(w.v);
  }
  if (v_in.size() < 8) return fit;
  std::sort(v_in.begin(), v_in.end());
  const double v_c = v_in[v_in.size() / 2];
  double h_max = 0.0;
  for (const WindowSample& w : window) {
    if (w.in) h_max = std::max(h_max, std::abs(w.v - v_c));
  }
  // Start: the bevel reaching full width at the window's far end.
  double shape[4] = {s_max + 0.25 * tau, std::log(h_max / length), v_c, h_max};
  ceres::Problem problem;
  auto* cost =
      new ceres::DynamicAutoDiffCostFunction<SymmetricFootprintCost, 4>(new SymmetricFootprintCost(window, tau));
  cost->AddParameterBlock(4);
  cost->SetNumResiduals(static_cast<int>(window.size()));
  problem.AddResidualBlock(cost, nullptr, shape);
  problem.SetParameterLowerBound(shape, 0, s_max - length);
  problem.SetParameterUpperBound(shape, 0, s_max + length);
  problem.SetParameterLowerBound(shape, 3, 0.5 * h_max);
  problem.SetParameterUpperBound(shape, 3, 2.0 * h_max);
  ceres::Solver::Options options;
  // Four parameters over ~10³ residuals: the 4×4 normal equations, not a QR of the Jacobian.
  options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  options.max_num_iterations = 200;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  if (!summary.IsSolutionUsable()) return fit;
  fit.s0 = shape[0];
  fit.slope = std::exp(shape[1]);
  fit.v_c = shape[2];
  fit.radius = shape[3];
  fit.tip_v = shape[2];
  fit.rms = std::sqrt(2.0 * summary.final_cost / static_cast<double>(window.size()));
  fit.ok = true;
  return fit;
}

// The rolled fit: φ free in [−90°, 90°].
FootprintFit FitRolled(const std::vector<WindowSample>& window, double s_max, double tau, double length,
                       double radius) {
  FootprintFit fit;
  double v_lo = std::numeric_limits<double>::infinity(), v_hi = -v_lo;
  int in = 0;
  for (const WindowSample& w : window) {
    if (!w.in) continue;
    ++in;
    v_lo = std::min(v_lo, w.v);
    v_hi = std::max(v_hi, w.v);
  }
  if (in < 8) return fit;
  // Start: the axis line mid-way between the footprint's extreme edges, the radius the larger of
  // the needle's and the footprint's half width (a shallow bevel does not reach full width within
  // the window: its width then says little about R), the cut reaching the far end of the window.
  const double v_c = 0.5 * (v_lo + v_hi), h_max = std::max({0.5 * (v_hi - v_lo), radius, tau});
  // The cost over φ has local minima where one edge of the silhouette locks onto the wrong
  // edge of the labels: fit first with a sigmoid 4× wider (a smoother cost) from seven rolls
  // −90°…90°, keep the lowest final cost, then refine it at the width asked for.
  auto solve = [&](double* shape, double width, int iterations) {
    ceres::Problem problem;
    auto* cost = new ceres::DynamicAutoDiffCostFunction<FootprintCost, 5>(new FootprintCost(window, width));
    cost->AddParameterBlock(5);
    cost->SetNumResiduals(static_cast<int>(window.size()));
    problem.AddResidualBlock(cost, nullptr, shape);
    problem.SetParameterLowerBound(shape, 0, s_max - length);
    problem.SetParameterUpperBound(shape, 0, s_max + length);
    // k = tan β within 1°…80°: an unbounded log k overflows (inf · 0 in c is NaN).
    problem.SetParameterLowerBound(shape, 1, std::log(std::tan(M_PI / 180.0)));
    problem.SetParameterUpperBound(shape, 1, std::log(std::tan(80.0 * M_PI / 180.0)));
    problem.SetParameterLowerBound(shape, 3, 0.7 * h_max);
    problem.SetParameterUpperBound(shape, 3, 1.4 * h_max);
    problem.SetParameterLowerBound(shape, 4, -0.5 * M_PI);
    problem.SetParameterUpperBound(shape, 4, 0.5 * M_PI);
    ceres::Solver::Options options;
    // Five parameters over ~10³ residuals: the 5×5 normal equations, not a QR of the Jacobian.
    options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    options.max_num_iterations = iterations;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    return summary.IsSolutionUsable() ? summary.final_cost : std::numeric_limits<double>::infinity();
  };
  double best[5], best_cost = std::numeric_limits<double>::infinity();
  const double log_k = std::clamp(std::log(std::min(0.5 * (v_hi - v_lo) + tau, 2.0 * h_max) / length), -4.0, 1.7);
  for (const double roll_deg : {0.0, -30.0, 30.0, -60.0, 60.0, -90.0, 90.0}) {
    double shape[5] = {s_max + 0.25 * tau, log_k, v_c, h_max, roll_deg * M_PI / 180.0};
    const double cost = solve(shape, 4.0 * tau, 50);
    if (cost < best_cost) {
      best_cost = cost;
      std::copy(shape, shape + 5, best);
    }
  }
  if (!std::isfinite(best_cost)) return fit;
  const double cost = solve(best, tau, 200);
  if (!std::isfinite(cost)) return fit;
  fit.s0 = best[0];
  fit.slope = std::exp(best[1]);
  fit.v_c = best[2];
  fit.radius = best[3];
  fit.roll_rad = best[4];
  fit.tip_v = best[2] - best[3] * std::sin(best[4]);
  fit.rms = std::sqrt(2.0 * cost / static_cast<double>(window.size()));
  fit.ok = true;
  return fit;
}

}  // namespace

FootprintFit FitFootprint(const std::vector<WindowSample>& window, double s_max, double tau, double length,
                          double radius, double across_spacing_mm, bool fit_roll) {
  const FootprintFit symmetric = FitSymmetric(window, s_max, tau, length);
  if (!fit_roll) return symmetric;
  const FootprintFit rolled = FitRolled(window, s_max, tau, length, radius);
  if (!rolled.ok) return symmetric;
  if (!symmetric.ok) return rolled;
  // The rolled silhouette replaces the symmetric one only where the labels can tell them apart
  // and it is within the rolls where it is steadier (footprint_fit.h says why):
  // - it fits better (a local minimum of the five-parameter fit can be worse than the four's);
  // - its sharp point lies at least one A-scan spacing across the needle from its axis line
  //   (R |sin φ| ≥ the spacing): a smaller offset is below what the labels resolve;
  // - |φ| ≤ 45°: the cut's chord is nearer horizontal than vertical.
  const bool resolved = rolled.radius * std::abs(std::sin(rolled.roll_rad)) >= across_spacing_mm;
  if (rolled.rms < symmetric.rms && resolved && std::abs(rolled.roll_rad) <= 0.25 * M_PI) return rolled;
  return symmetric;
}

}  // namespace octcal::detection
