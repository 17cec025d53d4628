#include "common/volume/surface_peak.h"

namespace octcal {

std::optional<double> SurfacePeakDepth(const std::uint8_t* a, int nz, int k_first, int saturated) {
  if (k_first < 1 || k_first >= nz - 1) return std::nullopt;
  int k = k_first;
  while (k + 1 < nz && a[k + 1] > a[k]) ++k;
  if (k + 1 >= nz) return std::nullopt;
  if (a[k] >= saturated) {
    // Plateau [k, k_end]; crossings of `level` on both flanks.
    int k_end = k;
    while (k_end + 1 < nz && a[k_end + 1] >= saturated) ++k_end;
    if (k_end + 1 >= nz || a[k - 1] >= saturated) return std::nullopt;  // clipped by an end
    const double level = saturated - 0.5;
    auto crossing = [&](int below, int above) {  // between a sample < level and one ≥ level
      const double lo = a[below], hi = a[above];
      return below + (above - below) * (level - lo) / (hi - lo);
    };
    return 0.5 * (crossing(k - 1, k) + crossing(k_end + 1, k_end));
  }
  if (k < 1) return std::nullopt;
  const double left = a[k - 1], centre = a[k], right = a[k + 1];
  const double curvature = left - 2.0 * centre + right;
  if (!(curvature < 0.0)) return static_cast<double>(k);  // flat top of equal samples
  return k + 0.5 * (left - right) / curvature;
}

}  // namespace octcal
