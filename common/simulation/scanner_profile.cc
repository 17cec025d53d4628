#include "common/simulation/scanner_profile.h"

#include "common/simulation/scene_variety.h"

namespace octcal {

void EnableBlooming(OctRealism* realism) {
  realism->saturation_db = realism->dynamic_range_db;
  realism->blooming_fraction = 1e-3;
  realism->blooming_length_mm = 0.008;
  realism->streak_fraction = 3e-5;
  realism->streak_length_mm = 0.3;
}

void ApplyScannerProfile(ScannerProfile profile, VolumeSize size, SimulatedWorldOptions* options) {
  const double added_noise_sigma = options->realism.added_noise_sigma;
  const int threads = options->realism.threads;
  if (profile == ScannerProfile::kZeiss) {
    const SimulatedWorldOptions defaults;
    options->geometry = PaperGeometry(size);
    options->distortion = FanModel::Paper();
    options->realism = defaults.realism;
    options->mirrored_frame = false;
    options->header_spacing_scale = Eigen::Vector3d::Ones();
  } else {
    // Header spacings: the recording's nominal 3 mm over the sample counts. True spacings: those
    // times the per-axis scales that `octcal calibrate --scale per-axis` estimates on frames
    // 0–199 of the recording (README: 1.61 / 1.09 / −0.97; the sign is the mirrored frame).
    const Eigen::Vector3d scale(1.61, 1.09, 0.97);
    options->geometry = VolumeGeometry{64, 64, 512, scale.x() * 3.0 / 64, scale.y() * 3.0 / 64, scale.z() * 3.0 / 512};
    options->header_spacing_scale = scale;
    options->mirrored_frame = true;
    // No fan model is known for this scanner; a mild one of the same kind as the paper's.
    const Eigen::Vector3d extent = options->geometry.Extent_mm();
    options->distortion = FanModel{0.5 * extent.x(), 150.0, 0.5 * extent.y(), 300.0};
    // Tuned so that a frame's statistics match the recording's (scanner_profile_test,
    // docs/simulation.md): the zeroed background, the fixed rows, the needle's bright, thick,
    // mostly saturated arc and its second band.
    OctRealism r;
    // The recording's fixed rows fall ~23 dB from one 5.7 µm sample to the next (row 21 → 20),
    // which a 12 µm PSF (the scanner's datasheet) cannot do: 5 µm FWHM.
    r.axial_resolution_fwhm_mm = 0.005;
    r.beam_waist_mm = 0.0125;  // OCS1300SS: ~25 µm lateral resolution
    // Grey = −170 + 21.25 grey/dB: the zeroing level 10 is 8.5 dB above the floor (0.09 % of pure
    // noise samples pass it, the recording's specks), 255 is 20 dB above: metal saturates.
    r.noise_floor_grey = -170.0;
    r.dynamic_range_db = 20.0;
    r.zero_below_grey = 10.0;
    // Rough tubing: a wide specular lobe, so most of the upper half of the needle saturates
    // (70 % of the recording's needle voxels are 255).
    r.metal_specular_db = 58.0;
    r.metal_specular_exponent = 5.0;
    r.metal_diffuse_db = 18.0;
    // The recording's fixed rows: 0–6 saturated, 21–22 saturated with 20 and 23 in about half
    // the A-scans, 134 in about a fifth (every frame).
    const double dz = options->geometry.dz_mm;
    r.fixed_reflections = {{0.5 * dz, 45.0}, {2.0 * dz, 45.0},  {3.5 * dz, 45.0},
                           {4.8 * dz, 31.0}, {21.5 * dz, 32.0}, {134.0 * dz, 8.0}};
    // Its saturated echoes are 8–10 samples (~50 µm) thick and a few A-scans streak deep down:
    // strong blooming, a faint long streak.
    EnableBlooming(&r);
    r.blooming_fraction = 3e-3;
    r.blooming_length_mm = 0.009;
    r.streak_fraction = 5e-6;
    r.streak_length_mm = 1.0;
    options->realism = r;
    options->retina = false;  // the needle moves in air
    NeedleModel n;
    const NeedleGauge g = *FindGauge(25);
    n.diameter_mm = g.outer_mm;
    n.inner_diameter_mm = g.inner_mm;
    n.bevel_angle_deg = 20.0;
    // The recording's needle enters from the field's low-x, low-y corner, its tip near the
    // centre, its top line 0.65–1.6 mm deep: in true mm the axis is ~56° from +y towards +x and ~8° down.
    n.axis_O = NeedleAxis(8.0, 56.0);
    n.p_Tip_O = Eigen::Vector3d(0.6 * extent.x(), 0.75 * extent.y(), 1.55);
    n.secondary_line = SecondaryLineModel{};
    options->needle = n;
  }
  options->realism.added_noise_sigma = added_noise_sigma;
  options->realism.threads = threads;
}

}  // namespace octcal
