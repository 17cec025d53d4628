#pragma once

/// @file
/// What `octcal … --json` prints: one JSON object a line (design.md §3), and a calibration's
/// 4 × 4 matrix in it.

#include <string>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace octcal::testing {

/// One line of `who`'s stdout as JSON; a line that is not (a library's log line on stdout)
/// fails the test naming it, and gives a discarded value.
inline nlohmann::json LineJson(const std::string& line, const std::string& who) {
  nlohmann::json j = nlohmann::json::parse(line, nullptr, false);
  if (j.is_discarded()) ADD_FAILURE() << who << " printed a line that is not JSON: " << line;
  return j;
}

/// The first line of `who`'s stdout as JSON (LineJson).
inline nlohmann::json FirstLineJson(const std::string& out, const std::string& who) {
  return LineJson(out.substr(0, out.find('\n')), who);
}

inline Eigen::Matrix4d MatrixOf(const nlohmann::json& calibration) {
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = calibration.at("matrix").at(r).at(c).get<double>();
  return M;
}

}  // namespace octcal::testing
