#include "common/simulation/random.h"

#include <cmath>

namespace octcal {
namespace {

// Inverse of the standard normal CDF by Newton iterations on erfc (|error| < 1e-12).
double NormalQuantile(double p) {
  double x = 0.0;
  for (int it = 0; it < 60; ++it) {
    const double cdf = 0.5 * std::erfc(-x / std::sqrt(2.0));
    const double pdf = std::exp(-0.5 * x * x) / std::sqrt(2.0 * 3.14159265358979323846);
    const double step = (cdf - p) / pdf;
    x -= step;
    if (std::abs(step) < 1e-13) break;
  }
  return x;
}

}  // namespace

const RandomTables& RandomTables::Get() {
  static const RandomTables tables = [] {
    RandomTables t;
    t.exponential.resize(kSize);
    t.gaussian.resize(kSize);
    for (std::size_t n = 0; n < kSize; ++n) {
      const double p = (static_cast<double>(n) + 0.5) / kSize;
      t.exponential[n] = static_cast<float>(-std::log(1.0 - p));
      t.gaussian[n] = static_cast<float>(NormalQuantile(p));
    }
    return t;
  }();
  return tables;
}

}  // namespace octcal
