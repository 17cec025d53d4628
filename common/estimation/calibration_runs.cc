#include "common/estimation/calibration_runs.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace octcal {

namespace {

constexpr const char* kStateFormat = "octcal calibration runs 1";

double Mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

nlohmann::json Vector(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

Eigen::Vector3d VectorFrom(const nlohmann::json& j, const char* what) {
  const auto a = j.at(what).get<std::array<double, 3>>();
  const Eigen::Vector3d v(a[0], a[1], a[2]);
  if (!v.allFinite()) throw std::invalid_argument(std::string(what) + " is not finite");
  return v;
}

// The watch runs' tracker alarms at the health threshold.
DriftTrackerOptions TrackerOptions(const CalibrationRunsOptions& o) {
  DriftTrackerOptions t = o.tracking;
  t.alarm_threshold_mm = o.health_threshold_mm;
  return t;
}

}  // namespace

bool CalibrationRunsOptions::IsValid(std::string* error) const {
  std::string why;
  if (!registration.IsValid(&why)) {
    why = "registration: " + why;
  } else if (min_pairs < 3 || min_pairs > 10000) {
    why = "min pairs " + std::to_string(min_pairs) + " is outside [3, 10000]";
  } else if (!(health_threshold_mm > 0.0 && health_threshold_mm < 100.0)) {
    why = "health threshold " + std::to_string(health_threshold_mm) + " mm is outside (0, 100)";
  } else if (health_window < 1 || health_window > 10000) {
    why = "health window " + std::to_string(health_window) + " is outside [1, 10000]";
  } else if (!TrackerOptions(*this).IsValid(&why)) {
    why = "tracking: " + why;
  } else {
    return true;
  }
  if (error) *error = why;
  return false;
}

CalibrationRuns::CalibrationRuns(const CalibrationRunsOptions& options) : options_(options) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("calibration runs: " + why);
}

PointPair PairOf(const RobotReport& robot, const TipReport& tip) {
  PointPair pair;
  pair.p_O = tip.p_Tip_O_mm;
  pair.p_R = robot.position_mm;
  if (robot.q_flange) pair.R_flange = robot.q_flange->normalized().toRotationMatrix();
  return pair;
}

CalibrationRuns::Run& CalibrationRuns::RunFor(std::uint32_t run_id) {
  Run& run = runs_[run_id];
  run.run_id = run_id;
  return run;
}

std::optional<RunUpdate> CalibrationRuns::IfSuperseded(std::uint32_t run_id) const {
  if (std::find(superseded_.begin(), superseded_.end(), run_id) == superseded_.end()) return std::nullopt;
  RunUpdate update;
  update.ignored = "run " + std::to_string(run_id) + " was superseded by run " +
                   (active_ ? std::to_string(*active_) : std::string("a newer one")) + ": its late sample is ignored";
  return update;
}

RunUpdate CalibrationRuns::OnCommand(const RunCommand& command) {
  if (auto ignored = IfSuperseded(command.run_id)) return *ignored;
  Run& run = RunFor(command.run_id);
  run.method = command.method;
  run.scale = command.scale;
  return {};
}

RunUpdate CalibrationRuns::OnRobot(const RobotReport& report) {
  if (auto ignored = IfSuperseded(report.run_id)) return *ignored;
  Run& run = RunFor(report.run_id);
  run.robot_seen = true;
  run.watch = report.watch_run;
  run.move_count = report.move_count;
  run.robot[report.move_id] = report;
  return Update(run, report.move_id);
}

RunUpdate CalibrationRuns::OnTip(const TipReport& tip) {
  if (auto ignored = IfSuperseded(tip.run_id)) return *ignored;
  Run& run = RunFor(tip.run_id);
  run.tips[tip.move_id] = tip;
  return Update(run, tip.move_id);
}

RunUpdate CalibrationRuns::Update(Run& run, std::uint32_t move) {
  if (!run.robot_seen) return {};  // calibration or watch: the robot says which
  if (run.watch) {
    RunUpdate update;
    if (!run.robot.count(move) || !run.tips.count(move)) return update;
    update.health = CheckHealth(run, move, &update);
    run.robot.erase(move);  // checked: a long watch keeps nothing
    run.tips.erase(move);
    ++run.watched;
    RunProgress progress;
    progress.run_id = run.run_id;
    progress.move_id = move;
    progress.observations = run.watched;
    progress.pairs_expected = run.move_count;
    progress.message = complete_ ? "watching" : "watching, but there is no complete calibration";
    update.progress = progress;
    return update;
  }
  if (active_ != run.run_id) {
    if (active_) {  // a new calibration run supersedes the one before
      runs_.erase(*active_);
      superseded_.push_back(*active_);
      constexpr std::size_t kSupersededKept = 1024;
      if (superseded_.size() > kSupersededKept) superseded_.erase(superseded_.begin());
    }
    active_ = run.run_id;
  }
  return Solve(run);
}

RegistrationOptions CalibrationRuns::OptionsFor(const Run& run) const {
  RegistrationOptions o = options_.registration;
  if (run.method) o.method = *run.method;
  if (run.scale) o.scale = *run.scale;
  return o;
}

RunUpdate CalibrationRuns::Solve(Run& run) {
  std::vector<PointPair> pairs;
  std::uint32_t observed = 0;  // moves with both halves
  for (const auto& [move, tip] : run.tips) {
    const auto robot = run.robot.find(move);
    if (robot == run.robot.end()) continue;
    ++observed;
    if (tip.status == DetectionStatus::kOk) pairs.push_back(PairOf(robot->second, tip));
  }
  const bool complete = run.move_count > 0 && observed >= run.move_count;
  RunUpdate update;
  RunProgress progress;
  progress.run_id = run.run_id;
  progress.pairs = static_cast<std::uint32_t>(pairs.size());
  progress.observations = observed;
  progress.pairs_expected = run.move_count;
  if (static_cast<int>(pairs.size()) >= options_.min_pairs || complete) {
    const RegistrationSummary s = Register(pairs, OptionsFor(run));
    if (s.ok()) {
      update.calibration = CalibrationEstimate{run.run_id, complete, false, s};
      progress.mean_residual_mm = Mean(s.residuals_mm);
      progress.message = complete ? "complete" : "online estimate";
      if (complete) {
        // A report received again (a durable resend) re-solves to the same calibration: the
        // watch and its tracker go on; only a changed calibration restarts them.
        const bool changed = !complete_ || complete_->run_id != run.run_id || complete_->summary.Matrix() != s.Matrix();
        complete_ = update.calibration;
        complete_run_ = run;
        if (changed) {
          health_errors_mm_.clear();
          recent_errors_mm_.clear();
          StartTracking(run);
        }
      }
    } else {
      progress.message = s.message;
    }
  } else {
    progress.message = "waiting for " + std::to_string(options_.min_pairs) + " pairs";
  }
  update.progress = progress;
  return update;
}

// The tracker starts on the complete run's pairs, in move order at the robot's times, with the
// registration the run was calibrated with.
void CalibrationRuns::StartTracking(const Run& run) {
  DriftTrackerOptions o = TrackerOptions(options_);
  o.start = OptionsFor(run);
  tracker_.emplace(o);
  for (const auto& [move, tip] : run.tips) {
    const auto robot = run.robot.find(move);
    if (robot == run.robot.end() || tip.status != DetectionStatus::kOk) continue;
    tracker_->Add(robot->second.time_s, PairOf(robot->second, tip));
  }
}

std::optional<HealthReport> CalibrationRuns::CheckHealth(const Run& run, std::uint32_t move, RunUpdate* update) {
  const TipReport& tip = run.tips.at(move);
  if (!complete_ || tip.status != DetectionStatus::kOk) return std::nullopt;
  const RobotReport& robot = run.robot.at(move);
  const PointPair pair = PairOf(robot, tip);
  const RegistrationSummary& s = complete_->summary;
  // A pair of another kind (tip position vs full pose) than the calibration's cannot be checked.
  if (pair.R_flange.has_value() != s.tool_offset_mm.has_value()) return std::nullopt;
  const Eigen::Vector3d p_Tip_R =
      pair.R_flange ? Eigen::Vector3d(*pair.R_flange * *s.tool_offset_mm + pair.p_R) : pair.p_R;
  const double error = (p_Tip_R - s.Apply(pair.p_O)).norm();
  health_errors_mm_.push_back(error);
  if (static_cast<int>(health_errors_mm_.size()) > options_.health_window)
    health_errors_mm_.erase(health_errors_mm_.begin());
  HealthReport h;
  h.run_id = run.run_id;
  h.move_id = move;
  h.last_error_mm = error;
  h.running_error_mm = Mean(health_errors_mm_);
  h.window = static_cast<std::uint32_t>(health_errors_mm_.size());
  h.threshold_mm = options_.health_threshold_mm;
  h.alarm = h.running_error_mm > options_.health_threshold_mm;
  if (!tracker_) {
    h.message = "no drift tracking";
    return h;
  }
  const DriftTrackerUpdate scored = tracker_->Add(robot.time_s, pair);
  const DriftTrackerSummary now = tracker_->Summary(robot.time_s);
  h.tracking = now.status;
  h.message = now.message;
  if (!tracker_->started()) return h;
  h.prequential_error_mm = scored.error_mm;
  h.predicted_error_mm = now.predicted_error_mm;
  h.drift_rate_mm_per_h = now.drift_rate_mm_per_h;
  h.drift_rate_sigma_mm_per_h = now.drift_rate_sigma_mm_per_h;
  // The alarm: the model's claim (the predicted error) or the evidence against it — the median
  // of the last three prequential errors above the threshold: two pairs in a row that disagree
  // (a step the tracker has not yet taken in, before it has learned its noise to test steps)
  // raise it, one wrong tip does not, and it falls two pairs after the pairs agree again.
  if (scored.error_mm) {
    recent_errors_mm_.push_back(*scored.error_mm);
    if (recent_errors_mm_.size() > 3) recent_errors_mm_.erase(recent_errors_mm_.begin());
  }
  std::vector<double> sorted = recent_errors_mm_;
  std::sort(sorted.begin(), sorted.end());
  const bool disagree = sorted.size() == 3 && sorted[1] > options_.health_threshold_mm;
  h.alarm = now.alarm || disagree;
  if (disagree && !now.alarm) {
    std::ostringstream why;
    why << std::fixed << std::setprecision(1) << "the last pairs disagree with the tracked calibration by "
        << 1000 * sorted[1] << " µm (median of 3): re-anchor with a few moves, or check the tips";
    h.message = why.str();
  }
  if (now.calibration.ok()) update->calibration = CalibrationEstimate{run.run_id, true, true, now.calibration};
  return h;
}

namespace {

nlohmann::json RunJson(std::uint32_t run_id, std::uint32_t move_count, const std::optional<RegistrationMethod>& method,
                       const std::optional<ScaleModel>& scale, const std::map<std::uint32_t, RobotReport>& robot,
                       const std::map<std::uint32_t, TipReport>& tips) {
  nlohmann::json j{{"run_id", run_id},
                   {"move_count", move_count},
                   {"method", method ? nlohmann::json(ToString(*method)) : nlohmann::json(nullptr)},
                   {"scale_model", scale ? nlohmann::json(ToString(*scale)) : nlohmann::json(nullptr)},
                   {"robot", nlohmann::json::array()},
                   {"tips", nlohmann::json::array()}};
  for (const auto& [move, r] : robot) {
    nlohmann::json report{{"move_id", move}, {"position_mm", Vector(r.position_mm)}, {"time_s", r.time_s}};
    if (r.q_flange) report["quaternion_wxyz"] = {r.q_flange->w(), r.q_flange->x(), r.q_flange->y(), r.q_flange->z()};
    j["robot"].push_back(report);
  }
  for (const auto& [move, t] : tips) {
    j["tips"].push_back({{"move_id", move}, {"status", ToString(t.status)}, {"p_Tip_O_mm", Vector(t.p_Tip_O_mm)}});
  }
  return j;
}

}  // namespace

nlohmann::json CalibrationRuns::State() const {
  nlohmann::json j{{"format", kStateFormat}};
  if (active_ && runs_.count(*active_)) {
    const Run& r = runs_.at(*active_);
    j["active"] = RunJson(r.run_id, r.move_count, r.method, r.scale, r.robot, r.tips);
  }
  if (complete_run_) {
    const Run& r = *complete_run_;
    j["complete"] = RunJson(r.run_id, r.move_count, r.method, r.scale, r.robot, r.tips);
  }
  return j;
}

namespace {

// A run id, move count or move id of a state file: an unsigned 32-bit integer (a float there
// converted with undefined behaviour: found by fuzz/state_fuzzer).
std::uint32_t IdFrom(const nlohmann::json& j, const char* key) {
  const nlohmann::json& v = j.at(key);
  if (!v.is_number_unsigned() || v.get<std::uint64_t>() > std::numeric_limits<std::uint32_t>::max()) {
    throw std::invalid_argument(std::string(key) + " " + v.dump() + " is not an unsigned 32-bit integer");
  }
  return static_cast<std::uint32_t>(v.get<std::uint64_t>());
}

}  // namespace

std::vector<RunUpdate> CalibrationRuns::Restore(const nlohmann::json& state) {
  auto restore = [](const nlohmann::json& r) {
    Run run;
    run.run_id = IdFrom(r, "run_id");
    run.move_count = IdFrom(r, "move_count");
    if (!r.at("method").is_null()) {
      run.method = Parse(kRegistrationMethodNames, r.at("method").get<std::string>());
      if (!run.method) throw std::invalid_argument("method " + r.at("method").dump() + " is unknown");
    }
    if (!r.at("scale_model").is_null()) {
      run.scale = Parse(kScaleModelNames, r.at("scale_model").get<std::string>());
      if (!run.scale) throw std::invalid_argument("scale model " + r.at("scale_model").dump() + " is unknown");
    }
    run.robot_seen = true;
    for (const auto& s : r.at("robot")) {
      RobotReport report;
      report.run_id = run.run_id;
      report.move_id = IdFrom(s, "move_id");
      report.position_mm = VectorFrom(s, "position_mm");
      report.move_count = run.move_count;
      report.time_s = s.value("time_s", 0.0);
      if (!std::isfinite(report.time_s))
        throw std::invalid_argument("time_s of move " + std::to_string(report.move_id) + " is not finite");
      if (s.contains("quaternion_wxyz")) {
        const auto q = s.at("quaternion_wxyz").get<std::array<double, 4>>();
        report.q_flange = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
        if (!report.q_flange->coeffs().allFinite() || report.q_flange->norm() < 0.5) {
          throw std::invalid_argument("quaternion_wxyz of move " + std::to_string(report.move_id) +
                                      " is not a rotation");
        }
      }
      run.robot[report.move_id] = report;
    }
    for (const auto& t : r.at("tips")) {
      TipReport tip;
      tip.run_id = run.run_id;
      tip.move_id = IdFrom(t, "move_id");
      const std::optional<DetectionStatus> status = Parse(kDetectionStatusNames, t.at("status").get<std::string>());
      if (!status) throw std::invalid_argument("tip status " + t.at("status").dump() + " is unknown");
      tip.status = *status;
      tip.p_Tip_O_mm = VectorFrom(t, "p_Tip_O_mm");
      run.tips[tip.move_id] = tip;
    }
    return run;
  };
  std::vector<RunUpdate> updates;
  try {
    if (state.at("format").get<std::string>() != kStateFormat) {
      throw std::invalid_argument("format " + state.at("format").dump() + " is not \"" + kStateFormat + "\"");
    }
    if (state.contains("complete")) {
      Run run = restore(state.at("complete"));
      const std::uint32_t id = run.run_id;
      runs_[id] = std::move(run);
      updates.push_back(Solve(runs_[id]));  // makes it the complete calibration again
    }
    if (state.contains("active")) {
      Run run = restore(state.at("active"));
      const std::uint32_t id = run.run_id;
      active_ = id;
      runs_[id] = std::move(run);
      if (!complete_ || complete_->run_id != id) updates.push_back(Solve(runs_[id]));
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::invalid_argument(std::string("not a calibration runs state: ") + e.what());
  }
  return updates;
}

}  // namespace octcal
