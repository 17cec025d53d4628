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
///          + I_bloom(z)                                  saturation streak (below)
///          + Σ_f R_f · PSF(z − z_f)                      fixed reflections inside the scanner
///          + μ_b(z) · exp(−2 ∫ μ_t) · V(z) · S           tissue, S ~ Exp(1) (developed speckle)
///          + N,  N ~ Exp(1)                              detector noise floor
///
/// with the axial PSF a Gaussian integrated over each depth sample, V(z) the fraction of the
/// lateral beam not yet stopped by metal (a Gaussian beam traced as sub-rays near metal edges,
/// which gives soft silhouettes and partial shadows), and metal reflectance
/// R = R_spec·cos^m(α) + R_diff·cos(α) for the angle α between surface normal and beam.
///
/// Metal (scene.h): a needle is a tube — the beam's first entry into ([a0, a1] \ (b0, b1)) ∩ H,
/// with [a0, a1] its interval inside the outer cylinder, (b0, b1) inside the lumen and H the
/// bevel's half-space — so a beam through the bevel's opening meets the lumen's far wall (normal
/// towards the axis) instead of the outer surface. A secondary line (the Thorlabs needle's second
/// band) is such a cylinder displaced rigidly with the needle: it adds R·PSF where it is met
/// before the needle, and stops nothing.
///
/// Tissue: μ_b and μ_t of the retina's layers along the beam (depth under the surface measured
/// along its normal); a vessel replaces them with blood's (μ_b +4 dB, μ_t 25 /mm) over the depth
/// interval d_v ± √(r² − ℓ²) for an A-scan ℓ from its centre line, so a shadow runs down from
/// it; a floater is an ellipsoid of speckled μ_b with μ_t, and everything below it is weakened by
/// exp(−2 μ_t L) for its chord L; vitreous haze is a constant speckled μ_b from the top of the
/// A-scan to the retina.
///
/// Saturation (off unless `saturation_db` is set): an A-scan whose strongest specular echo P, at
/// z_P, exceeds the detector's I_sat clips its interferogram, and the clipped power spreads over
/// the A-scan:
///     I_bloom(z) = (P − I_sat) · (η_n · exp(−|z − z_P| / ℓ_n) + η_s · exp(−|z − z_P| / ℓ_s))
/// — a short term that thickens the echo (blooming, ℓ_n ~ 10 µm) and a long faint streak along
/// the A-scan (ℓ_s ~ 0.3–1 mm). The display clamps at 255 in any case.
///
/// Grey levels are log-compressed: g = g_floor + (255 − g_floor)/DR_dB · 10·log10(I). A scanner
/// that zeroes its background (`zero_below_grey` > 0) writes round(g) with every level below that
/// as 0. Then the paper's test noise N(0, σ²) is added per voxel, rounded and clamped to [0, 255].

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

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
  /// Detector saturation I_sat (dB); nullopt = not modelled (no blooming).
  std::optional<double> saturation_db;
  double blooming_fraction = 1e-3;    ///< η_n: the clipped power's share at the echo (blooming).
  double blooming_length_mm = 0.008;  ///< ℓ_n: its decay length.
  double streak_fraction = 3e-5;      ///< η_s: the clipped power's share in the streak.
  double streak_length_mm = 0.3;      ///< ℓ_s: the streak's decay length along the A-scan.
  /// A reflection inside the scanner at a fixed raw depth (a fixed-pattern row in every A-scan).
  struct FixedReflection {
    double depth_mm = 0.0;
    double db = 0.0;
  };
  std::vector<FixedReflection> fixed_reflections;
  /// Grey levels below this are written as 0 (a scanner that zeroes its background); 0 = none.
  double zero_below_grey = 0.0;
  int threads = 1;  ///< B-scans rendered in parallel.

  bool IsValid(std::string* error) const;
};

/// Renders `scene` with the scanner's sampling `geometry` and fan distortion `distortion`.
/// Deterministic for a given seed (whatever `threads`). Throws std::invalid_argument if the
/// geometry, the distortion or the realism settings are invalid.
Volume RenderOctVolume(const Scene& scene, const VolumeGeometry& geometry, const FanModel& distortion,
                       const OctRealism& realism, std::uint64_t seed);

/// Adds zero-mean Gaussian noise of `sigma` grey levels to every voxel of a uint8 volume
/// (rounded, clamped), as in the paper's noise test. Deterministic for a given seed.
void AddGaussianNoise(Volume* volume, double sigma, std::uint64_t seed);

}  // namespace octcal
