#pragma once

/// @file
/// Scanner profiles: the simulated OCT's sampling, fan distortion, image model settings and the
/// way its frame relates to the robot's, for two scanners.
///   - `zeiss`: the paper's Zeiss RESCAN 700 (3.01 × 3.10 × 2.60 mm at 512 × 128 × 1024 full
///     size, the paper's fan model, speckle and a noise floor, a retina). The default.
///   - `thorlabs`: the Thorlabs OCS1300SS swept source of the real hexapod recording
///     (../shared/data/hexapod-needle-oct; docs/simulation.md compares the two side by side):
///     64 × 64 × 512, header spacings 3/64, 3/64, 3/512 mm ("about 3 × 3 × 3 mm") while the true
///     ones are those × 1.61, 1.09, 0.97 (the per-axis scales calibration estimates on that
///     recording), a mirrored frame, the background zeroed, fixed reflections in the top rows
///     and one deeper, a saturating needle in air with the recording's second band.

#include "common/base/enum_names.h"
#include "common/simulation/simulated_world.h"

namespace octcal {

enum class ScannerProfile { kZeiss, kThorlabs };

inline constexpr EnumNames<ScannerProfile, 2> kScannerProfileNames{
    {{ScannerProfile::kZeiss, "zeiss"}, {ScannerProfile::kThorlabs, "thorlabs"}}};

/// Sets the fields of `options` that belong to the scanner: geometry (zeiss: at `size`; thorlabs
/// has one size), distortion, realism (keeping options->realism's added noise and threads),
/// mirroring and header spacings; for thorlabs also the scene it was recorded on (its needle in
/// air: no retina). Leaves the rest (seed, ball, poses, encoder noise) as it was.
void ApplyScannerProfile(ScannerProfile profile, VolumeSize size, SimulatedWorldOptions* options);

/// Saturation and blooming under specular echoes, for either profile: I_sat at the level the
/// display clamps (dynamic_range_db above the floor), η_n = 10⁻³ over ℓ_n = 8 µm and a streak
/// η_s = 3·10⁻⁵ over ℓ_s = 0.3 mm (oct_renderer.h).
void EnableBlooming(OctRealism* realism);

}  // namespace octcal
