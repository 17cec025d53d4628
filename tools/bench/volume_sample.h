#pragma once

/// @file
/// The volume the DDS benchmarks send: full size (512 × 128 × 1024 uint8, 64 MiB), the paper
/// scanner's spacings, every voxel 7.

#include <cstddef>

#include "octcal.h"

namespace octcal {

inline constexpr std::size_t kVolumeBytes = std::size_t{512} * 128 * 1024;

inline msg::OctVolume FullSizeVolumeSample() {
  msg::OctVolume sample;
  sample.nx(512);
  sample.ny(128);
  sample.nz(1024);
  sample.dx_mm(0.0059);
  sample.dy_mm(0.0244);
  sample.dz_mm(0.0025);
  sample.data().assign(kVolumeBytes, 7);
  return sample;
}

}  // namespace octcal
