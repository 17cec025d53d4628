#include "common/distortion/fan_model.h"

#include <cmath>
#include <sstream>

namespace octcal {

FanModel FanModel::Paper() { return FanModel{1.489, 151.563, 1.068, 428.541}; }

bool FanModel::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!std::isfinite(x_c) || !std::isfinite(z_xc) || !std::isfinite(y_c) || !std::isfinite(z_yc)) {
    why << "distortion parameters must be finite (x_c=" << x_c << ", z_xc=" << z_xc << ", y_c=" << y_c
        << ", z_yc=" << z_yc << ")";
  } else if (z_xc <= 1.0 || z_yc <= 1.0) {
    why << "pivot distances z_xc=" << z_xc << " mm and z_yc=" << z_yc << " mm must both exceed 1 mm";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

Eigen::Vector3d FanModel::Distort(const Eigen::Vector3d& p) const {
  const double dy = p.y() - y_c;
  const double hy = p.z() + z_yc;
  const double phi = std::atan2(dy, hy);
  const double z_star = std::hypot(dy, hy) - z_yc;
  const double dx = p.x() - x_c;
  const double hx = z_star + z_xc;
  const double theta = std::atan2(dx, hx);
  return {x_c + z_xc * theta, y_c + z_yc * phi, std::hypot(dx, hx) - z_xc};
}

Eigen::Vector3d FanModel::BeamDirection(double x_mm, double y_mm) const {
  const double theta = (x_mm - x_c) / z_xc;
  const double phi = (y_mm - y_c) / z_yc;
  // d/dz of Correct: (sin θ, cos θ sin φ, cos θ cos φ), unit length.
  return {std::sin(theta), std::cos(theta) * std::sin(phi), std::cos(theta) * std::cos(phi)};
}

}  // namespace octcal
