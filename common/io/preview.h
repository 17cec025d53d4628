#pragma once

/// @file
/// PNG previews of a volume, for eyes: B-scans with depth downward and an en-face projection,
/// each resampled to square pixels so that shapes look as they are in millimetres.

#include <filesystem>

#include <opencv2/core.hpp>

#include "common/volume/volume.h"

namespace octcal {

/// B-scan j as an 8-bit image: depth downward, X to the right, square pixels of the finer of
/// dx and dz. The volume must be uint8.
cv::Mat BScanImage(const Volume& volume, int j);
/// Maximum intensity along depth: X to the right, Y downward, square pixels.
cv::Mat EnFaceImage(const Volume& volume);
/// Writes `prefix`_bscan_first/_middle/_last.png and `prefix`_enface.png.
/// Throws std::runtime_error naming a file that cannot be written.
void WritePreview(const Volume& volume, const std::filesystem::path& prefix);

}  // namespace octcal
