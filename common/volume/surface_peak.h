#pragma once

/// @file
/// Sub-sample depth of a bright surface in one A-scan.
///
/// Grey levels are log intensity and the axial PSF is (close to) a Gaussian, so a reflector's
/// profile is a parabola in grey levels, symmetric about the reflector's depth. Unsaturated
/// peaks: the vertex of the parabola through the peak sample and its two neighbours.
/// Saturated peaks (a plateau at the maximum grey level): the midpoint of the two crossings of
/// a level just below saturation, each interpolated linearly — also the reflector's depth by
/// symmetry, whatever the plateau's length.

#include <cstdint>
#include <optional>

namespace octcal {

/// Depth (in samples, fractional) of the surface peak that starts at sample `k_first` (the
/// first sample of the bright run) in `a_scan` of `nz` samples. Climbs to the run's first
/// local maximum. `saturated` is the grey level treated as clipped (255 for uint8).
/// Returns nothing if the peak touches either end of the A-scan.
std::optional<double> SurfacePeakDepth(const std::uint8_t* a_scan, int nz, int k_first, int saturated = 255);

}  // namespace octcal
