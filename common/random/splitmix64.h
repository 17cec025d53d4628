#pragma once

/// @file
/// A small, fast, reproducible generator shared by the simulator and the estimators' own
/// randomised steps (RANSAC samples, Monte-Carlo bounds). Header-only.

#include <cmath>
#include <cstdint>

namespace octcal {

/// SplitMix64 (Steele, Lea, Flood 2014): a 64-bit generator that passes BigCrush; any seed.
class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  /// Standard normal, by Box–Muller.
  double Gaussian() {
    const double u = Uniform(), v = Uniform();
    return std::sqrt(-2.0 * std::log(1.0 - u)) * std::cos(2.0 * 3.14159265358979323846 * v);
  }

 private:
  std::uint64_t state_;
};

/// A seed for stream `index` of a run seeded `seed`: streams are decorrelated (a plain offset
/// would only shift SplitMix64's sequence).
inline std::uint64_t MixSeed(std::uint64_t seed, std::uint64_t index) {
  SplitMix64 a(seed);
  SplitMix64 b(a.Next() ^ (index * 0xD1B54A32D192ED03ULL));
  return b.Next();
}

}  // namespace octcal
