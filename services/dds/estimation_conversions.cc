#include "services/dds/estimation_conversions.h"

#include <cmath>

#include "services/dds/conversions.h"
#include "services/dds/registration_conversions.h"

namespace octcal::dds {

namespace {

bool Finite(const std::array<double, 3>& a) {
  return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]);
}

template <typename T>
std::optional<T> Refuse(std::string* why, const std::string& reason) {
  if (why) *why = reason;
  return std::nullopt;
}

}  // namespace

std::optional<RobotReport> FromMsg(const msg::RobotState& s, std::string* why) {
  const auto& h = s.header();
  if (h.run_id() == 0) return Refuse<RobotReport>(why, "robot state without a run id");
  if (!Finite(s.position_mm())) return Refuse<RobotReport>(why, "robot state with a position that is not finite");
  if (s.move_count() == 0 || s.move_count() > kMaxRunMoves) {
    return Refuse<RobotReport>(why, "robot state with " + std::to_string(s.move_count()) + " moves (1 … " +
                                        std::to_string(kMaxRunMoves) + ")");
  }
  if (h.move_id() >= s.move_count()) {
    return Refuse<RobotReport>(why, "robot state of move " + std::to_string(h.move_id()) + " in a run of " +
                                        std::to_string(s.move_count()) + " moves");
  }
  RobotReport r;
  r.run_id = h.run_id();
  r.move_id = h.move_id();
  r.position_mm = ToEigen(s.position_mm());
  r.move_count = s.move_count();
  r.watch_run = s.watch_run();
  r.time_s = 1e-9 * static_cast<double>(h.source_time_ns());
  if (s.has_rotation()) {
    const auto& q = s.quaternion_wxyz();
    const Eigen::Quaterniond rotation(q[0], q[1], q[2], q[3]);
    // A unit quaternion to single precision at least: anything else is not a rotation.
    if (!rotation.coeffs().allFinite() || std::abs(rotation.norm() - 1.0) > 1e-6) {
      return Refuse<RobotReport>(why, "robot state with a rotation that is not a unit quaternion");
    }
    r.q_flange = rotation;
  }
  return r;
}

std::optional<TipReport> FromMsg(const msg::TipObservation& t, std::string* why) {
  if (t.header().run_id() == 0) return Refuse<TipReport>(why, "tip without a run id");
  const std::optional<DetectionStatus> status = FromMsg(t.status());
  if (!status) {
    return Refuse<TipReport>(why,
                             "tip with an unknown status " + std::to_string(static_cast<std::uint32_t>(t.status())));
  }
  if (*status == DetectionStatus::kOk && !Finite(t.tip_mm())) {
    return Refuse<TipReport>(why, "tip reported found at a position that is not finite");
  }
  TipReport r;
  r.run_id = t.header().run_id();
  r.move_id = t.header().move_id();
  r.status = *status;
  r.p_Tip_O_mm = ToEigen(t.tip_mm());
  return r;
}

std::optional<RunCommand> FromMsg(const msg::CalibrationControl& c, std::string* why) {
  if (why) why->clear();
  if (c.command() == msg::CONTROL_STOP) return std::nullopt;
  if (c.command() != msg::CONTROL_START && c.command() != msg::CONTROL_WATCH) {
    return Refuse<RunCommand>(
        why, "control with an unknown command " + std::to_string(static_cast<std::uint32_t>(c.command())));
  }
  if (c.header().run_id() == 0) return Refuse<RunCommand>(why, "control without a run id");
  RunCommand command;
  command.run_id = c.header().run_id();
  command.watch = c.command() == msg::CONTROL_WATCH;
  if (const std::string method = c.method().to_string(); !method.empty()) {
    command.method = Parse(kRegistrationMethodNames, method);
    if (!command.method) return Refuse<RunCommand>(why, "control with an unknown method \"" + method + "\"");
  }
  if (const std::string scale = c.scale_model().to_string(); !scale.empty()) {
    command.scale = Parse(kScaleModelNames, scale);
    if (!command.scale) return Refuse<RunCommand>(why, "control with an unknown scale model \"" + scale + "\"");
  }
  return command;
}

msg::TrackingStatus ToMsg(DriftTrackerStatus status) {
  switch (status) {
    case DriftTrackerStatus::kCollecting:
      return msg::TRACKING_COLLECTING;
    case DriftTrackerStatus::kTracking:
      return msg::TRACKING_OK;
    case DriftTrackerStatus::kAlarm:
      return msg::TRACKING_ALARM;
  }
  throw std::logic_error("drift tracker status " + std::to_string(static_cast<int>(status)) + " has no message value");
}

msg::HandEyeCalibration ToMsg(const CalibrationEstimate& e) {
  msg::HandEyeCalibration s = ToMsg(e.summary, e.complete, MakeHeader(e.run_id, 0));
  s.tracked(e.tracked);
  return s;
}

msg::CalibrationProgress ToMsg(const RunProgress& p) {
  msg::CalibrationProgress s;
  s.header(MakeHeader(p.run_id, p.move_id));
  s.pairs(p.pairs);
  s.observations(p.observations);
  s.pairs_expected(p.pairs_expected);
  s.mean_residual_mm(p.mean_residual_mm);
  s.message(p.message);
  return s;
}

msg::CalibrationHealth ToMsg(const HealthReport& h) {
  msg::CalibrationHealth s;
  s.header(MakeHeader(h.run_id, h.move_id));
  s.last_error_mm(h.last_error_mm);
  s.running_error_mm(h.running_error_mm);
  s.window(h.window);
  s.threshold_mm(h.threshold_mm);
  s.alarm(h.alarm);
  s.tracking(ToMsg(h.tracking));
  s.prequential_error_mm(h.prequential_error_mm.value_or(-1.0));
  s.predicted_error_mm(h.predicted_error_mm);
  s.drift_rate_mm_per_h({h.drift_rate_mm_per_h.x(), h.drift_rate_mm_per_h.y(), h.drift_rate_mm_per_h.z()});
  s.drift_rate_sigma_mm_per_h(h.drift_rate_sigma_mm_per_h);
  s.message(h.message.substr(0, 255));
  return s;
}

}  // namespace octcal::dds
