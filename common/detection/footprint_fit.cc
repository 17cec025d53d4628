#include "common/detection/footprint_fit.h"

#include <algorithm>
#include <cmath>

#include <ceres/ceres.h>

namespace octcal::detection {
namespace {

// Residual per A-scan: label − σ((h(s) − |v − v_c|) / τ). All the window's residuals are one
// cost function (one block of ~10³ rows instead of ~10³ blocks of one: Ceres's per-block work
// was most of the fit).
struct FootprintCost {
  FootprintCost(const std::vector<WindowSample>& samples, double tau_mm) : window(samples), tau(tau_mm) {}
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

}  // namespace

FootprintFit FitFootprint(const std::vector<WindowSample>& window, double s_max, double tau, double length) {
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
  auto* cost = new ceres::DynamicAutoDiffCostFunction<FootprintCost, 4>(new FootprintCost(window, tau));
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
  fit.rms = std::sqrt(2.0 * summary.final_cost / static_cast<double>(window.size()));
  fit.ok = true;
  return fit;
}

}  // namespace octcal::detection
