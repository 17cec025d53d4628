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

/// A 30G needle: a metal cylinder cut by a bevel plane. Only its upper surface reflects; it
/// shadows everything below it.
struct NeedleModel {
  Eigen::Vector3d p_Tip_O = Eigen::Vector3d(1.5, 1.8, 1.0);  ///< Sharp point of the bevel.
  /// Unit direction from the shaft towards the tip (the insertion direction), in O.
  Eigen::Vector3d axis_O = Eigen::Vector3d(0.0, 0.966, 0.259);
  double diameter_mm = 0.31;
  /// Angle between the bevel plane and the needle axis.
  double bevel_angle_deg = 20.0;
  /// Roll of the bevel about the axis: 0 = the bevel faces up (towards −z).
  double bevel_roll_deg = 0.0;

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
  Eigen::Vector3d normal_O = Eigen::Vector3d::UnitZ();           ///< Unit, pointing into glass.
  double thickness_mm = 1.0;
  double refractive_index = 1.5;
};

/// Retina on the back of a spherical eye: a concave bowl seen from the objective, with
/// layers of different scattering under its surface.
struct RetinaModel {
  Eigen::Vector3d p_Apex_O = Eigen::Vector3d(1.5, 1.55, 1.7);  ///< Deepest surface point.
  double eye_radius_mm = 12.0;
};

struct Scene {
  std::vector<NeedleModel> needles;  ///< Usually one; more to test ambiguity handling.
  std::optional<BallModel> ball;
  std::optional<SlideModel> slide;
  std::optional<RetinaModel> retina;
};

}  // namespace octcal
