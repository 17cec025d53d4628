#include "services/dds/registration_conversions.h"

#include <Eigen/Geometry>

#include "services/dds/conversions.h"

namespace octcal::dds {

msg::HandEyeCalibration ToMsg(const RegistrationSummary& r, bool complete, const msg::SampleHeader& header) {
  msg::HandEyeCalibration s;
  s.header(header);
  s.complete(complete);
  s.method(ToString(r.method));
  const Eigen::Matrix4d M = r.Matrix();
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) s.matrix()[static_cast<std::size_t>(4 * row + col)] = M(row, col);
  const Eigen::Quaterniond q(r.R);
  s.quaternion_wxyz({q.w(), q.x(), q.y(), q.z()});
  s.translation_mm(ToArray(r.T));
  s.scale(ToArray(r.scale));
  s.has_tool_offset(r.tool_offset_mm.has_value());
  s.tool_offset_mm(ToArray(r.tool_offset_mm.value_or(Eigen::Vector3d::Zero())));
  s.frames_used(static_cast<std::uint32_t>(r.residuals_mm.size()));
  double sum = 0.0;
  for (double e : r.residuals_mm) sum += e;
  s.mean_residual_mm(r.residuals_mm.empty() ? 0.0 : sum / static_cast<double>(r.residuals_mm.size()));
  double loo = 0.0;
  for (double e : r.loo_errors_mm) loo += e;
  s.leave_one_out_mean_mm(r.loo_errors_mm.empty() ? 0.0 : loo / static_cast<double>(r.loo_errors_mm.size()));
  s.predicted_tre_mm(r.predicted_tre_mm);
  s.rotation_bound90_deg(r.rotation_bound90_deg);
  return s;
}

}  // namespace octcal::dds
