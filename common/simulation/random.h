#pragma once

/// @file
/// Fast, reproducible random numbers for rendering tens of millions of voxels.
///
/// Written by hand rather than with <random> because the renderer draws ~10^8 variates per
/// full-size volume: std::exponential_distribution and std::normal_distribution cost
/// 10–20 ns each, a table lookup indexed by 16 random bits ~1 ns. The tables hold 65,536
/// quantiles of each distribution (equal-probability bins), so the mean and variance are exact
/// to better than 10^-4 and the tails are truncated at about ±4.3 σ (normal) and 11.1 (Exp(1)).

#include <cstddef>
#include <cstdint>
#include <vector>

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

/// Quantile tables of Exp(1) and N(0, 1), built once.
struct RandomTables {
  static constexpr std::size_t kSize = 65536;
  static constexpr std::uint64_t kMask = kSize - 1;
  std::vector<float> exponential;
  std::vector<float> gaussian;
  static const RandomTables& Get();
};

}  // namespace octcal
