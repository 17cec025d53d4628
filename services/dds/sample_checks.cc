#include "services/dds/sample_checks.h"

#include <cmath>

#include "services/dds/conversions.h"

namespace octcal::dds {
namespace {

template <std::size_t N>
bool Finite(const std::array<double, N>& a) {
  for (double v : a) {
    if (!std::isfinite(v)) return false;
  }
  return true;
}

template <std::size_t N>
bool Within(const std::array<double, N>& a, double bound) {
  for (double v : a) {
    if (!(std::abs(v) <= bound)) return false;
  }
  return true;
}

bool Refuse(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return false;
}

}  // namespace

bool IsValidSample(const msg::TipObservation& t, std::string* why) {
  if (t.header().run_id() == 0) return Refuse(why, "tip without a run id");
  if (!FromMsg(t.status())) {
    return Refuse(why, "tip with an unknown status " + std::to_string(static_cast<std::uint32_t>(t.status())));
  }
  if (t.status() != msg::TIP_OK) return true;  // no tip: its coordinates are not used
  if (!Finite(t.tip_mm()) || !Finite(t.tip_raw_mm()))
    return Refuse(why, "tip reported found at a position that is not finite");
  if (!Within(t.tip_mm(), kMaxCoordinateMm) || !Within(t.tip_raw_mm(), kMaxCoordinateMm)) {
    return Refuse(why,
                  "tip reported found farther than " + std::to_string(kMaxCoordinateMm) + " mm from the OCT's origin");
  }
  return true;
}

bool IsValidSample(const msg::HandEyeCalibration& c, std::string* why) {
  if (c.header().run_id() == 0) return Refuse(why, "calibration without a run id");
  if (!Finite(c.matrix()) || !Finite(c.quaternion_wxyz()) || !Finite(c.translation_mm()) || !Finite(c.scale())) {
    return Refuse(why, "calibration with a matrix, rotation, translation or scale that is not finite");
  }
  const auto& m = c.matrix();
  if (m[12] != 0.0 || m[13] != 0.0 || m[14] != 0.0 || m[15] != 1.0) {
    return Refuse(why, "calibration whose matrix's last row is not (0, 0, 0, 1)");
  }
  const auto& q = c.quaternion_wxyz();
  if (std::abs(std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1.0) > 1e-6) {
    return Refuse(why, "calibration with a rotation that is not a unit quaternion");
  }
  for (double s : c.scale()) {
    if (!(std::abs(s) >= 1e-3 && std::abs(s) <= 1e3)) {
      return Refuse(why, "calibration with a scale of " + std::to_string(s) + " (|scale| must be in [0.001, 1000])");
    }
  }
  if (!Within(c.translation_mm(), kMaxCoordinateMm) ||
      !Within(std::array<double, 3>{m[3], m[7], m[11]}, kMaxCoordinateMm)) {
    return Refuse(why, "calibration with a translation farther than " + std::to_string(kMaxCoordinateMm) + " mm");
  }
  return true;
}

}  // namespace octcal::dds
