#pragma once

/// @file
/// Variety in the simulated world: needles of any gauge, bevel and roll, in any pose within the
/// surgical range, and tissue distractors — drawn per scene from a seed, or fixed field by field.
/// The default scene (the paper's 30G needle, bevel up, no distractors) is not drawn from here.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/simulation/scene.h"
#include "common/volume/volume.h"

namespace octcal {

/// A hypodermic gauge with its nominal outer and inner (lumen) diameters, regular wall.
struct NeedleGauge {
  int gauge = 30;
  double outer_mm = 0.3112;
  double inner_mm = 0.1588;
};
/// Gauges 25G–33G; nullopt for any other.
std::optional<NeedleGauge> FindGauge(int gauge);

/// The needle's unit direction towards the tip in O for a pitch θ below the horizontal (towards
/// +z, the depth) and a yaw ψ from +y towards +x: (sin ψ cos θ, cos ψ cos θ, sin θ).
Eigen::Vector3d NeedleAxis(double pitch_deg, double yaw_deg);

/// The needle's variable fields; a field left unset is drawn (RandomNeedle) or kept (FixNeedle).
struct NeedleVariety {
  std::optional<double> bevel_roll_deg;   ///< Any angle (0 = bevel up).
  std::optional<double> bevel_angle_deg;  ///< In (5, 90].
  std::optional<int> gauge;               ///< 25–33, with its lumen.
  std::optional<double> pitch_deg;        ///< In [0, 60].
  std::optional<double> yaw_deg;          ///< In [−60, 60].

  bool IsValid(std::string* error) const;
};

/// The ranges RandomNeedle draws from (the needles surgeons use and how they hold them).
struct NeedleRanges {
  double bevel_angle_min_deg = 12.0, bevel_angle_max_deg = 30.0;
  int gauge_min = 25, gauge_max = 33;
  double pitch_min_deg = 3.0, pitch_max_deg = 25.0;
  double yaw_max_deg = 15.0;  ///< Symmetric: [−yaw_max, yaw_max].
};

/// `base` with the fields of `fixed` that are set (a gauge sets the diameter and the lumen; pitch
/// and yaw set the axis together: an unset one of the two is taken from base's axis).
/// Throws std::invalid_argument if `fixed` is invalid.
NeedleModel FixNeedle(const NeedleModel& base, const NeedleVariety& fixed);

/// A needle drawn from `seed`: roll uniform over [0°, 360°), bevel angle, gauge (with its lumen),
/// pitch and yaw uniform over `ranges`; the fields set in `fixed` are taken as given. The sharp
/// point stays at base.p_Tip_O. Throws std::invalid_argument if `fixed` is invalid.
NeedleModel RandomNeedle(const NeedleModel& base, const NeedleVariety& fixed, std::uint64_t seed,
                         const NeedleRanges& ranges = {});

/// Tissue distractors of one scene.
struct Distractors {
  std::vector<VesselModel> vessels;
  std::vector<FloaterModel> floaters;
  std::optional<double> vitreous_haze_db;
};

/// Distractors drawn from `seed` for a scanned box `geometry` over `retina`: 1–3 vessels crossing
/// the field (radius 15–50 µm, centre 30–80 µm under the surface), 1–4 floaters (half-axes
/// 40–200 µm, −16…−6 dB) in the vitreous between 0.3 mm and 0.25 mm above the retina's apex,
/// and vitreous haze at −24…−16 dB. With `keep_clear`, floaters are drawn again until each lies
/// at least 0.5 mm (beyond its largest half-axis and the needle's radius) from that needle's
/// shaft, which a trajectory of a few tenths of a mm does not then bring into contact.
Distractors RandomDistractors(const VolumeGeometry& geometry, const RetinaModel& retina, std::uint64_t seed,
                              const NeedleModel* keep_clear = nullptr);

}  // namespace octcal
