#pragma once

/// @file
/// The 4 × 4 matrix of a calibration as `octcal … --json` prints it (design.md §3).

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace octcal::testing {

inline Eigen::Matrix4d MatrixOf(const nlohmann::json& calibration) {
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = calibration.at("matrix").at(r).at(c).get<double>();
  return M;
}

}  // namespace octcal::testing
