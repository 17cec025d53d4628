#include "services/transform_estimation/transform_estimation.h"

#include <filesystem>
#include <numeric>
#include <sstream>

#include <spdlog/spdlog.h>

#include "common/io/dataset.h"
#include "services/support/conversions.h"

namespace octcal {

bool TransformEstimationOptions::IsValid(std::string* error) const {
  std::string sub;
  if (!node.IsValid(&sub)) {
  } else if (!registration.IsValid(&sub)) {
    sub = "registration: " + sub;
  } else if (min_pairs < 3 || min_pairs > 10000) {
    sub = "min pairs " + std::to_string(min_pairs) + " is outside [3, 10000]";
  } else if (!(health_threshold_mm > 0.0 && health_threshold_mm < 100.0)) {
    sub = "health threshold " + std::to_string(health_threshold_mm) + " mm is outside (0, 100)";
  } else if (health_window < 1 || health_window > 10000) {
    sub = "health window " + std::to_string(health_window) + " is outside [1, 10000]";
  } else {
    return true;
  }
  if (error) *error = sub;
  return false;
}

TransformEstimation::TransformEstimation(const TransformEstimationOptions& options)
    : options_(dds::Validated(options, "transform estimation")),
      node_(dds::NamedNode(options.node, "octcal transform estimation", "estimation")),
      calibration_writer_(node_, dds::kCalibration),
      progress_writer_(node_, dds::kProgress),
      health_writer_(node_, dds::kHealth),
      control_reader_(node_, dds::kControl,
                      [this](std::shared_ptr<const msg::CalibrationControl> c) {
                        queue_.Post([this, c] { OnControl(*c); });
                      }),
      robot_reader_(node_, dds::kRobotState,
                    [this](std::shared_ptr<const msg::RobotState> s) { queue_.Post([this, s] { OnRobot(*s); }); }),
      tip_reader_(node_, dds::kTipCorrected, [this](std::shared_ptr<const msg::TipObservation> t) {
        queue_.Post([this, t] { OnTip(*t); });
      }) {
  // Restore before any sample is handled: samples wait in the queue until Run.
  if (!options_.state_file.empty() && std::filesystem::exists(options_.state_file)) Load();
}

TransformEstimation::RunData& TransformEstimation::RunFor(std::uint32_t run_id) {
  RunData& run = runs_[run_id];
  run.run_id = run_id;
  return run;
}

void TransformEstimation::OnControl(const msg::CalibrationControl& control) {
  if (control.command() != "start" && control.command() != "watch") return;
  RunData& run = RunFor(control.header().run_id());
  run.method = control.method();
  run.scale_model = control.scale_model();
}

void TransformEstimation::OnRobot(const msg::RobotState& state) {
  RunData& run = RunFor(state.header().run_id());
  run.robot_seen = true;
  run.watch = state.watch_run();
  run.move_count = state.move_count();
  run.robot[state.header().move_id()] = state;
  Update(run, state.header().move_id());
}

void TransformEstimation::OnTip(const msg::TipObservation& tip) {
  if (!tip.corrected()) spdlog::warn("move {}: the tip is not distortion-corrected", tip.header().move_id());
  RunData& run = RunFor(tip.header().run_id());
  run.tips[tip.header().move_id()] = tip;
  Update(run, tip.header().move_id());
  // The pipeline's latency: from the volume's acquisition to its tip's use here.
  if (tip.volume_time_ns() > 0) {
    spdlog::info("run {} move {}: tip used {:.3f} s after its volume", tip.header().run_id(), tip.header().move_id(),
                 dds::SecondsBetween(tip.volume_time_ns(), dds::NowNs()));
  }
}

void TransformEstimation::Update(RunData& run, std::uint32_t move) {
  if (!run.robot_seen) return;  // calibration or watch: the robot says which
  if (run.watch) {
    if (run.robot.count(move) && run.tips.count(move)) {
      CheckHealth(run, move);
      run.robot.erase(move);  // checked: a long watch keeps nothing
      run.tips.erase(move);
      ++run.watched;
      msg::CalibrationProgress progress;
      progress.header(dds::MakeHeader(run.run_id, move));
      progress.observations(run.watched);
      progress.pairs_expected(run.move_count);
      progress.message(complete_ ? "watching" : "watching, but there is no complete calibration");
      progress_writer_.Write(progress);
    }
    return;
  }
  if (!active_ || *active_ != run.run_id) {
    spdlog::info("run {}: calibrating ({} moves)", run.run_id, run.move_count);
    if (active_ && *active_ != run.run_id) runs_.erase(*active_);
    active_ = run.run_id;
  }
  Solve(run);
  Save();
}

RegistrationOptions TransformEstimation::OptionsFor(const RunData& run) const {
  RegistrationOptions o = options_.registration;
  if (auto m = ParseRegistrationMethod(run.method)) o.method = *m;
  if (auto s = ParseScaleModel(run.scale_model)) o.scale = *s;
  return o;
}

void TransformEstimation::Solve(RunData& run) {
  std::vector<PointPair> pairs;
  for (const auto& [move, tip] : run.tips) {
    const auto robot = run.robot.find(move);
    if (robot == run.robot.end() || tip.status() != "ok") continue;
    PointPair pair;
    pair.p_O = dds::ToEigen(tip.tip_mm());
    dds::FillRobotSide(robot->second, &pair);
    pairs.push_back(pair);
  }
  // Complete when every move has both its robot state and its observation.
  std::size_t observed = 0;
  for (const auto& [move, tip] : run.tips) observed += run.robot.count(move);
  const bool complete = run.move_count > 0 && observed >= run.move_count;

  msg::CalibrationProgress progress;
  progress.header(dds::MakeHeader(run.run_id, 0));
  progress.pairs(static_cast<std::uint32_t>(pairs.size()));
  progress.observations(static_cast<std::uint32_t>(observed));
  progress.pairs_expected(run.move_count);
  if (static_cast<int>(pairs.size()) >= options_.min_pairs || complete) {
    const RegistrationSummary s = Register(pairs, OptionsFor(run));
    if (s.ok) {
      msg::HandEyeCalibration c = dds::ToMsg(s, complete, dds::MakeHeader(run.run_id, 0));
      calibration_writer_.Write(c);
      progress.mean_residual_mm(c.mean_residual_mm());
      progress.message(complete ? "complete" : "online estimate");
      if (complete) {
        complete_ = Calibration{run, s};
        health_errors_mm_.clear();
        spdlog::info("run {}: complete, {} pairs, mean e_i {:.2f} µm", run.run_id, pairs.size(),
                     1000 * c.mean_residual_mm());
      }
    } else {
      progress.message(s.message);
    }
  } else {
    progress.message("waiting for " + std::to_string(options_.min_pairs) + " pairs");
  }
  progress_writer_.Write(progress);
}

void TransformEstimation::CheckHealth(const RunData& run, std::uint32_t move) {
  const msg::TipObservation& tip = run.tips.at(move);
  if (!complete_ || tip.status() != "ok") return;
  PointPair pair;
  pair.p_O = dds::ToEigen(tip.tip_mm());
  dds::FillRobotSide(run.robot.at(move), &pair);
  const RegistrationSummary& s = complete_->summary;
  if (pair.R_flange.has_value() != s.tool_offset_mm.has_value()) {
    spdlog::warn("run {} move {}: the robot's pose kind differs from the calibration's; not checked", run.run_id, move);
    return;
  }
  const Eigen::Vector3d tip_R = pair.R_flange ? Eigen::Vector3d(*pair.R_flange * *s.tool_offset_mm + pair.p_R) : pair.p_R;
  const double error = (tip_R - s.Apply(pair.p_O)).norm();
  health_errors_mm_.push_back(error);
  while (static_cast<int>(health_errors_mm_.size()) > options_.health_window) health_errors_mm_.pop_front();
  const double running = std::accumulate(health_errors_mm_.begin(), health_errors_mm_.end(), 0.0) /
                         static_cast<double>(health_errors_mm_.size());
  msg::CalibrationHealth h;
  h.header(dds::MakeHeader(run.run_id, move));
  h.last_error_mm(error);
  h.running_error_mm(running);
  h.window(static_cast<std::uint32_t>(health_errors_mm_.size()));
  h.threshold_mm(options_.health_threshold_mm);
  h.alarm(running > options_.health_threshold_mm);
  health_writer_.Write(h);
  if (h.alarm()) {
    spdlog::warn("calibration health: running error {:.1f} µm exceeds {:.1f} µm", 1000 * running,
                 1000 * options_.health_threshold_mm);
  }
}

namespace {

nlohmann::json RunJson(const std::map<std::uint32_t, msg::RobotState>& robot,
                       const std::map<std::uint32_t, msg::TipObservation>& tips, std::uint32_t run_id,
                       std::uint32_t move_count, const std::string& method, const std::string& scale) {
  nlohmann::json j{{"run_id", run_id},  {"move_count", move_count},          {"method", method},
                   {"scale_model", scale}, {"robot", nlohmann::json::array()}, {"tips", nlohmann::json::array()}};
  for (const auto& [move, s] : robot) j["robot"].push_back(dds::ToJson(s));
  for (const auto& [move, t] : tips) j["tips"].push_back(dds::ToJson(t));
  return j;
}

}  // namespace

void TransformEstimation::Save() const {
  if (options_.state_file.empty()) return;
  nlohmann::json j{{"format", "octcal transform estimation state 1"}};
  if (active_) {
    const RunData& r = runs_.at(*active_);
    j["active"] = RunJson(r.robot, r.tips, r.run_id, r.move_count, r.method, r.scale_model);
  }
  if (complete_) {
    const RunData& r = complete_->run;
    j["complete"] = RunJson(r.robot, r.tips, r.run_id, r.move_count, r.method, r.scale_model);
  }
  // Atomic: a crash mid-write leaves the previous state.
  const std::string tmp = options_.state_file + ".tmp";
  WriteJsonFile(j, tmp);
  std::filesystem::rename(tmp, options_.state_file);
}

void TransformEstimation::Load() {
  const nlohmann::json j = ReadJsonFile(options_.state_file);
  auto restore = [&](const nlohmann::json& r) {
    RunData run;
    run.run_id = r.at("run_id").get<std::uint32_t>();
    run.move_count = r.at("move_count").get<std::uint32_t>();
    run.method = r.at("method").get<std::string>();
    run.scale_model = r.at("scale_model").get<std::string>();
    run.robot_seen = true;
    for (const auto& s : r.at("robot")) {
      const msg::RobotState state = dds::RobotStateFromJson(s);
      run.robot[state.header().move_id()] = state;
    }
    for (const auto& t : r.at("tips")) {
      const msg::TipObservation tip = dds::TipObservationFromJson(t);
      run.tips[tip.header().move_id()] = tip;
    }
    return run;
  };
  try {
    if (j.contains("complete")) {
      RunData run = restore(j.at("complete"));
      runs_[run.run_id] = run;
      Solve(runs_[run.run_id]);  // republishes it and makes it the complete calibration
    }
    if (j.contains("active")) {
      RunData run = restore(j.at("active"));
      active_ = run.run_id;
      runs_[run.run_id] = run;
      if (!complete_ || complete_->run.run_id != run.run_id) Solve(runs_[run.run_id]);
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(options_.state_file + ": not an estimation state file (" + e.what() + ")");
  }
  spdlog::info("restored {}", options_.state_file);
}

int TransformEstimation::Run() {
  queue_.Run();
  return 0;
}

void TransformEstimation::Stop() { queue_.Stop(); }

}  // namespace octcal
