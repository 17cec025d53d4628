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

#include "common/random/splitmix64.h"

namespace octcal {

/// Quantile tables of Exp(1) and N(0, 1), built once.
struct RandomTables {
  static constexpr std::size_t kSize = 65536;
  static constexpr std::uint64_t kMask = kSize - 1;
  std::vector<float> exponential;
  std::vector<float> gaussian;
  static const RandomTables& Get();
};

}  // namespace octcal
