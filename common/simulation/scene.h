#pragma once

/// @file
/// What the simulated OCT sees: objects placed in the corrected OCT frame O (mm; x, y lateral,
/// z downward along the beam, origin at the raw depth origin of the scan's pivot lines).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace octcal {

/// A line reflector rigid with a needle, beside and below its shaft: the "second band" of the
/// real Thorlabs recording (docs/simulation.md), which keeps a constant offset from the needle's
/// top line in every frame. Rendered as the specular top line of a second cylinder of the
/// needle's radius whose axis is the needle's moved by `down_mm` along the needle's "down"
/// (+z made normal to the axis) and `side_mm` along axis × down, cut by the bevel plane moved
/// likewise. It reflects but does not stop light (a thin line), and what the needle shadows it
/// does not show.
struct SecondaryLineModel {
  double down_mm = 0.58;
  double side_mm = 0.2;
  double reflectance_db = 0.0;  ///< Relative to the needle's own reflectance.
};

/// A needle: a metal tube (outer diameter, optional lumen) cut by a bevel plane. Only the metal
/// facing the beam reflects — the outer surface, the bevel face and, through the bevel's
/// opening, the lumen's far wall; it shadows everything below it. The default is the paper's 30G
/// needle, bevel up, drawn solid (no lumen): the scene every accuracy figure so far was made on.
struct NeedleModel {
  Eigen::Vector3d p_Tip_O = Eigen::Vector3d(1.5, 1.8, 1.0);  ///< Sharp point of the bevel.
  /// Unit direction from the shaft towards the tip (the insertion direction), in O.
  Eigen::Vector3d axis_O = Eigen::Vector3d(0.0, 0.966, 0.259);
  double diameter_mm = 0.31;
  /// Angle between the bevel plane and the needle axis.
  double bevel_angle_deg = 20.0;
  /// Roll of the bevel about the axis: 0 = the bevel faces up (towards −z).
  double bevel_roll_deg = 0.0;
  /// Lumen (inner) diameter; 0 = a solid rod.
  double inner_diameter_mm = 0.0;
  std::optional<SecondaryLineModel> secondary_line;

  bool IsValid(std::string* error) const;
};

/// The steel reference ball of paper §IV, glued on the needle's end.
struct BallModel {
  Eigen::Vector3d p_Centre_O = Eigen::Vector3d(1.5, 2.0, 1.0);
  double radius_mm = 0.25;
};

/// A glass slide: a flat plate whose top surface is the calibration target of paper §III-A.
struct SlideModel {
  Eigen::Vector3d p_Point_O = Eigen::Vector3d(1.5, 1.55, 1.2);  ///< A point on the top surface.
  Eigen::Vector3d normal_O = Eigen::Vector3d::UnitZ();          ///< Unit, pointing into glass.
  double thickness_mm = 1.0;
  double refractive_index = 1.5;
};

/// Retina on the back of a spherical eye: a concave bowl seen from the objective, with
/// layers of different scattering under its surface.
struct RetinaModel {
  Eigen::Vector3d p_Apex_O = Eigen::Vector3d(1.5, 1.55, 1.7);  ///< Deepest surface point.
  double eye_radius_mm = 12.0;
};

/// A retinal blood vessel: a straight tube in the nerve fibre layer, at a constant depth under the
/// retina's surface (it follows the bowl). Blood scatters strongly and attenuates fast, so the
/// vessel is a bright rim over a dark shadow that runs down through every layer below it.
struct VesselModel {
  Eigen::Vector2d p_Point_O = Eigen::Vector2d(1.5, 1.55);  ///< En-face point on its centre line (x, y mm).
  double direction_deg = 0.0;                              ///< En-face direction of the centre line from +x towards +y.
  double depth_mm = 0.05;                                  ///< Centre below the retina's surface, along its normal.
  double radius_mm = 0.03;
  double relative_db = 4.0;          ///< Backscatter of blood relative to the nerve fibre layer.
  double attenuation_per_mm = 25.0;  ///< μ_t of whole blood (~1 µm wavelength: 20–30 /mm).
};

/// A vitreous floater: a speckled, weakly scattering ellipsoidal cloud (collagen condensation).
struct FloaterModel {
  Eigen::Vector3d p_Centre_O = Eigen::Vector3d(1.0, 1.0, 1.2);
  Eigen::Vector3d radii_mm = Eigen::Vector3d(0.08, 0.15, 0.04);  ///< Half-axes along x, y, z.
  double relative_db = -10.0;                                    ///< Backscatter relative to the nerve fibre layer.
  double attenuation_per_mm = 2.0;
};

struct Scene {
  std::vector<NeedleModel> needles;  ///< Usually one; more to test ambiguity handling.
  std::optional<BallModel> ball;
  std::optional<SlideModel> slide;
  std::optional<RetinaModel> retina;
  std::vector<VesselModel> vessels;  ///< Drawn only with a retina.
  std::vector<FloaterModel> floaters;
  /// Vitreous haze: uniform speckled backscatter between the objective and the retina, dB
  /// relative to the nerve fibre layer (e.g. −20); nullopt = clear vitreous.
  std::optional<double> vitreous_haze_db;
};

}  // namespace octcal
