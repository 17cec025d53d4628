#pragma once

/// @file
/// The fan (galvo-mirror) distortion model of design.md §2 and paper §III-A.
///
/// Two scan mirrors deflect the beam about virtual pivots: the X mirror at lateral x_c, a
/// distance z_xc above the raw depth origin, the Y mirror at y_c, z_yc above it. A raw OCT
/// sample (x, y, z) — lateral positions proportional to the mirror angles, z the optical path
/// along the beam — maps to Cartesian corrected coordinates (x', y', z'):
///
///     X stage:  θ = (x − x_c) / z_xc      ρ  = z_xc + z
///               x' = x_c + ρ sin θ        z* = ρ cos θ − z_xc
///     Y stage:  φ = (y − y_c) / z_yc      ρ' = z_yc + z*
///               y' = y_c + ρ' sin φ       z' = ρ' cos φ − z_yc
///
/// The inverse is exact: ρ' = |(y' − y_c, z' + z_yc)|, φ = atan2(y' − y_c, z' + z_yc),
/// z* = ρ' − z_yc, y = y_c + z_yc φ; then ρ = |(x' − x_c, z* + z_xc)|,
/// θ = atan2(x' − x_c, z* + z_xc), z = ρ − z_xc, x = x_c + z_xc θ.
///
/// For a fixed A-scan (x, y) the corrected samples lie on a straight line with unit speed in z
/// (the beam), which the simulator uses to render volumes exactly.
///
/// Identifiability: seen from flat planes of unknown tilt, an error in x_c is, to first order,
/// a rotation of the corrected space by δx_c / z_xc about Y (likewise y_c about X), which both
/// the slide's tilt and the hand-eye transform absorb. Judge an estimate by the correction it
/// produces, not by x_c and y_c themselves.

#include <string>

#include <Eigen/Core>

namespace octcal {

/// Virtual pivot parameters of the two scan mirrors (paper Table I), all in mm.
struct FanModel {
  double x_c = 0.0;
  double z_xc = 0.0;
  double y_c = 0.0;
  double z_yc = 0.0;

  /// The paper's RESCAN 700 calibration: x_c = 1.489, z_xc = 151.563, y_c = 1.068,
  /// z_yc = 428.541 (mm).
  static FanModel Paper();

  /// True if all parameters are finite and both pivot distances are positive and larger
  /// than any depth we image (> 1 mm); otherwise false with the reason in *error.
  bool IsValid(std::string* error) const;

  /// Raw (x, y, z) mm → corrected (x', y', z') mm.
  template <typename T>
  Eigen::Matrix<T, 3, 1> Correct(const Eigen::Matrix<T, 3, 1>& p_raw) const;
  Eigen::Vector3d Correct(const Eigen::Vector3d& p_raw) const { return Correct<double>(p_raw); }

  /// Corrected (x', y', z') mm → raw (x, y, z) mm; the exact inverse of Correct.
  Eigen::Vector3d Distort(const Eigen::Vector3d& p_corrected) const;

  /// Direction (unit) of the beam for the A-scan at raw lateral (x, y), in corrected space.
  Eigen::Vector3d BeamDirection(double x_mm, double y_mm) const;
};

/// The forward model with parameters {x_c, z_xc, y_c, z_yc} of type T (automatic
/// differentiation in fits differentiates with respect to them).
template <typename T>
Eigen::Matrix<T, 3, 1> CorrectWith(const T* x_c_z_xc_y_c_z_yc, const Eigen::Matrix<T, 3, 1>& p) {
  using std::cos;
  using std::sin;
  const T& x_c = x_c_z_xc_y_c_z_yc[0];
  const T& z_xc = x_c_z_xc_y_c_z_yc[1];
  const T& y_c = x_c_z_xc_y_c_z_yc[2];
  const T& z_yc = x_c_z_xc_y_c_z_yc[3];
  const T theta = (p.x() - x_c) / z_xc;
  const T rho = z_xc + p.z();
  const T z_star = rho * cos(theta) - z_xc;
  const T phi = (p.y() - y_c) / z_yc;
  const T rho_prime = z_yc + z_star;
  return {x_c + rho * sin(theta), y_c + rho_prime * sin(phi), rho_prime * cos(phi) - z_yc};
}

template <typename T>
Eigen::Matrix<T, 3, 1> FanModel::Correct(const Eigen::Matrix<T, 3, 1>& p_raw) const {
  const T parameters[4] = {T(x_c), T(z_xc), T(y_c), T(z_yc)};
  return CorrectWith(parameters, p_raw);
}

}  // namespace octcal
