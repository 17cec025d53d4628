#pragma once

/// @file
/// NRRD volume files (design.md §3), read and written with Teem's nrrd library.
///
/// Accepted: `dimension: 3`, `type` uint8 / uint16 / float (any spelling Teem knows), `encoding`
/// raw or gzip, `sizes`, positive finite `spacings` in mm. The axis order (fastest first) is
/// given by `labels` — any permutation of "z" "x" "y"; without labels it is z x y — and the
/// volume is reordered into octcal's depth-fastest layout. Anything else is refused with an
/// InputError that names the file and the problem, before any voxel memory is allocated.

#include <filesystem>

#include "common/volume/volume.h"

namespace octcal {

enum class NrrdEncoding { kRaw, kGzip };

/// Reads a volume. Throws InputError (file missing, malformed header, unsupported type,
/// dimension, encoding or labels, absurd sizes, bad spacings, data shorter or longer than the
/// sizes say).
Volume ReadNrrd(const std::filesystem::path& file);

/// Reads only the header: geometry and voxel type (same checks as ReadNrrd, no voxel data).
struct NrrdHeader {
  VolumeGeometry geometry;
  VoxelType type = VoxelType::kUint8;
};
NrrdHeader ReadNrrdHeader(const std::filesystem::path& file);

/// Writes a volume with labels "z" "x" "y" and spacings in mm. Throws std::runtime_error
/// naming the file if it cannot be written.
void WriteNrrd(const Volume& volume, const std::filesystem::path& file, NrrdEncoding encoding = NrrdEncoding::kGzip);

}  // namespace octcal
