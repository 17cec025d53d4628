#pragma once

/// @file
/// A simulated spectral-domain OCT: renders a Scene into a raw (fan-distorted) uint8 volume.
///
/// Per A-scan (i, j) the beam is the straight line p(z) = Correct(i·dx, j·dy, 0) + z·d in the
/// corrected frame (FanModel: unit speed along the beam), so every object is intersected
/// analytically and the fan distortion is exact. Intensity along the beam, in units of the
/// mean noise floor:
///
///     I(z) = Σ_surfaces R_s · PSF(z − z_s)               metal and glass (specular, no speckle)
///          + μ_b(z) · exp(−2 ∫ μ_t) · V(z) · S           tissue, S ~ Exp(1) (developed speckle)
///          + N,  N ~ Exp(1)                              detector noise floor
///
/// with the axial PSF a Gaussian integrated over each depth sample, V(z) the fraction of the
/// lateral beam not yet stopped by metal (a Gaussian beam traced as sub-rays near metal edges,
/// which gives soft silhouettes and partial shadows), and metal reflectance
/// R = R_spec·cos^m(α) + R_diff·cos(α) for the angle α between surface normal and beam.
/// Grey levels are log-compressed: g = g_floor + (255 − g_floor)/DR_dB · 10·log10(I), then
/// the paper's test noise N(0, σ²) is added per voxel, rounded and clamped to [0, 255].

#include <cstdint>
#include <string>

#include "common/distortion/fan_model.h"
#include "common/simulation/scene.h"
#include "common/volume/volume.h"

namespace octcal {

/// Realism settings of the simulated OCT. Reflectivities are in dB above the noise floor.
struct OctRealism {
  double axial_resolution_fwhm_mm = 0.006;  ///< Axial PSF FWHM (RESCAN 700: ~5.5 µm in tissue).
  double beam_waist_mm = 0.008;             ///< 1/e² intensity radius of the lateral beam.
  bool speckle = true;                      ///< Fully developed speckle in tissue and noise.
  double noise_floor_grey = 28.0;           ///< Grey level of the mean noise floor.
  double dynamic_range_db = 50.0;           ///< dB mapped onto [noise_floor_grey, 255].
  double added_noise_sigma = 0.0;           ///< Paper's test: Gaussian noise, grey levels.
  double metal_specular_db = 58.0;          ///< Metal facing the beam (saturates).
  double metal_specular_exponent = 30.0;    ///< Width of the specular lobe (cos^m).
  double metal_diffuse_db = 36.0;           ///< Rough-metal return, ∝ cos α.
  double glass_surface_db = 40.0;           ///< Air–glass Fresnel reflection (~4 %).
  double tissue_db = 30.0;                  ///< Brightest retinal layer (nerve fibre layer).
  int threads = 1;                          ///< B-scans rendered in parallel.

  bool IsValid(std::string* error) const;
};

/// Renders `scene` with the scanner's sampling `geometry` and fan distortion `distortion`.
/// Deterministic for a given seed (whatever `threads`). Throws std::invalid_argument if the
/// geometry, the distortion or the realism settings are invalid.
Volume RenderOctVolume(const Scene& scene, const VolumeGeometry& geometry,
                       const FanModel& distortion, const OctRealism& realism, std::uint64_t seed);

/// Adds zero-mean Gaussian noise of `sigma` grey levels to every voxel of a uint8 volume
/// (rounded, clamped), as in the paper's noise test. Deterministic for a given seed.
void AddGaussianNoise(Volume* volume, double sigma, std::uint64_t seed);

}  // namespace octcal
