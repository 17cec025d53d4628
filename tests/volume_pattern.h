#pragma once

/// @file
/// The volumes that the fault tests' writers send: every voxel a function of the move and its
/// offset, so that a reader can check each byte it read (a volume overwritten or unmapped under
/// it cannot pass), and big enough to span many pages (1 MiB).

#include <cstddef>
#include <cstdint>

#include "octcal.h"
#include "services/dds/conversions.h"

namespace octcal::testing {

inline constexpr std::uint32_t kPatternNx = 64, kPatternNy = 16, kPatternNz = 1024;

inline std::uint8_t PatternVoxel(std::uint32_t move, std::size_t offset) {
  return static_cast<std::uint8_t>((offset * 131 + (offset >> 12) * 7 + move * 29) & 0xff);
}

inline msg::OctVolume PatternVolume(std::uint32_t move) {
  msg::OctVolume s;
  s.header(dds::MakeHeader(7, move, move + 1));
  s.nx(kPatternNx);
  s.ny(kPatternNy);
  s.nz(kPatternNz);
  s.dx_mm(0.0059);
  s.dy_mm(0.0244);
  s.dz_mm(0.0025);
  s.voxel_type(msg::VOXEL_UINT8);
  s.data().resize(std::size_t{kPatternNx} * kPatternNy * kPatternNz);
  for (std::size_t n = 0; n < s.data().size(); ++n) s.data()[n] = PatternVoxel(move, n);
  return s;
}

/// The first offset in [begin, end) of `voxels` that is not move's pattern, or `end` if none.
inline std::size_t FirstWrongVoxel(const std::uint8_t* voxels, std::uint32_t move, std::size_t begin, std::size_t end) {
  for (std::size_t n = begin; n < end; ++n) {
    if (voxels[n] != PatternVoxel(move, n)) return n;
  }
  return end;
}

}  // namespace octcal::testing
