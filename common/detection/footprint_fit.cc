#include "common/detection/footprint_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <ceres/ceres.h>

namespace octcal::detection {
namespace {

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

}  // namespace

FootprintFit FitFootprint(const std::vector<WindowSample>& window, double s_max, double tau, double length,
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
  auto solve = [&](double* shape, double width, int iterations, bool roll_free = true) {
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
    if (roll_free) {
      problem.SetParameterLowerBound(shape, 4, -0.5 * M_PI);
      problem.SetParameterUpperBound(shape, 4, 0.5 * M_PI);
    } else {
      problem.SetManifold(shape, new ceres::SubsetManifold(5, {4}));
    }
    ceres::Solver::Options options;
    // Five parameters over ~10³ residuals: the 5×5 normal equations, not a QR of the Jacobian.
    options.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
    options.max_num_iterations = iterations;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    return summary.IsSolutionUsable() ? summary.final_cost : std::numeric_limits<double>::infinity();
  };
  double best[5], best_cost = std::numeric_limits<double>::infinity();
  for (const double roll_deg : {0.0, -30.0, 30.0, -60.0, 60.0, -90.0, 90.0}) {
    const double log_k = std::clamp(std::log(std::min(0.5 * (v_hi - v_lo) + tau, 2.0 * h_max) / length), -4.0, 1.7);
    double shape[5] = {s_max + 0.25 * tau, log_k, v_c, h_max, roll_deg * M_PI / 180.0};
    const double cost = solve(shape, 4.0 * tau, 50);
    if (cost < best_cost) {
      best_cost = cost;
      std::copy(shape, shape + 5, best);
    }
  }
  if (!std::isfinite(best_cost)) return fit;
  double cost = solve(best, tau, 200);
  // The symmetric silhouette (φ = 0: a bevel facing up or down, main's model) is kept unless the
  // rolled one fits clearly better (final cost 20 % lower): a free roll trades with the axis line
  // and adds across-needle scatter where the bevel is not rolled.
  double symmetric[5] = {s_max + 0.25 * tau,
                         std::clamp(std::log(std::min(0.5 * (v_hi - v_lo) + tau, 2.0 * h_max) / length), -4.0, 1.7),
                         v_c, h_max, 0.0};
  solve(symmetric, 4.0 * tau, 50, false);
  const double symmetric_cost = solve(symmetric, tau, 200, false);
  if (std::isfinite(symmetric_cost) && !(cost < 0.8 * symmetric_cost)) {
    std::copy(symmetric, symmetric + 5, best);
    cost = symmetric_cost;
  }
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

}  // namespace octcal::detection
