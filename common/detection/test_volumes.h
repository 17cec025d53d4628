#pragma once

/// @file
/// Synthetic volumes for the detector's stage tests (tests only): objects with sharp, known
/// boundaries, where what each stage must find can be computed from the voxels themselves.

#include <cmath>
#include <cstdint>

#include "common/volume/volume.h"

namespace octcal::detection {

/// A 128 × 64 × 256 uint8 volume of the paper's field (3.01 × 3.10 × 2.6 mm), zero but for:
/// a bright (200) rod of radius 0.155 mm along X from the field's edge (x = 0) to x = `rod_end_mm`,
/// its axis at y = 1.5, z = 1.0 mm; a bright slab (tissue) below z = 2 mm; and, when
/// `artefact_row` ≥ 0, that depth row bright in every A-scan (a fixed-pattern artefact).
inline Volume RodOverSlab(double rod_end_mm, int artefact_row) {
  VolumeGeometry g;
  g.nx = 128;
  g.ny = 64;
  g.nz = 256;
  g.dx_mm = 3.01 / 128;
  g.dy_mm = 3.10 / 64;
  g.dz_mm = 2.6 / 256;
  Volume volume(VoxelType::kUint8, g);
  std::uint8_t* v = volume.data<std::uint8_t>();
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      for (int k = 0; k < g.nz; ++k) {
        const double x = i * g.dx_mm, y = j * g.dy_mm, z = k * g.dz_mm;
        const bool rod = x <= rod_end_mm && std::hypot(y - 1.5, z - 1.0) < 0.155;
        if (rod || z > 2.0 || k == artefact_row) v[volume.Offset(i, j, k)] = 200;
      }
    }
  }
  return volume;
}

}  // namespace octcal::detection
