#include "services/robot_controller/robot_controller.h"

#include <algorithm>
#include <chrono>
#include <sstream>
#include <thread>

#include <spdlog/fmt/ranges.h>
#include <spdlog/spdlog.h>

#include "common/simulation/simulate_dataset.h"
#include "services/dds/conversions.h"

namespace octcal {

bool RobotControllerOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  std::string sub;
  if (!node.IsValid(&sub)) {
    why << sub;
  } else if (!(step_mm > 0.0 && step_mm < 1.0)) {
    why << "step " << step_mm << " mm is outside (0, 1)";
  } else if (random_moves < 4 || random_moves > 100000) {
    why << "random moves " << random_moves << " is outside [4, 100000]";
  } else if (!(cube_mm > 0.0 && cube_mm < 3.0)) {
    why << "cube " << cube_mm << " mm is outside (0, 3)";
  } else if (slides < 0 || slides > 100) {
    why << "slides " << slides << " is outside [0, 100]";
  } else if (!(acquisition_timeout_s > 0.0)) {
    why << "acquisition timeout " << acquisition_timeout_s << " s must be positive";
  } else if (!(request_resend_s > 0.0 && request_resend_s <= acquisition_timeout_s)) {
    why << "request re-send interval " << request_resend_s << " s is outside (0, the acquisition timeout "
        << acquisition_timeout_s << " s]";
  } else if (retries < 0 || retries > 100) {
    why << "retries " << retries << " is outside [0, 100]";
  } else if (!(settle_s >= 0.0 && settle_s < 60.0)) {
    why << "settle time " << settle_s << " s is outside [0, 60)";
  } else if (!(tip_wait_s >= 0.0 && tip_wait_s <= 3600.0)) {
    why << "tip wait " << tip_wait_s << " s is outside [0, 3600]";
  } else if (!autostart.empty() && autostart != "1" && autostart != "2" && autostart != "random" &&
             autostart != "custom" && autostart != "dataset") {
    why << "autostart trajectory \"" << autostart << "\" is not 1, 2, random, custom or dataset";
  } else if (autostart == "custom" && custom_trajectory_file.empty()) {
    why << "autostart trajectory \"custom\" needs a trajectory file";
  } else if (autostart == "dataset" && dataset.empty()) {
    why << "autostart trajectory \"dataset\" needs a dataset";
  } else if (!truth_out.empty() && !dataset.empty()) {
    why << "a dataset's robot has no hidden truth to write";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

RobotController::RobotController(const RobotControllerOptions& options)
    : options_(dds::Validated(options, "robot controller")),
      node_(dds::NamedNode(options.node, "octcal robot controller", "robot")),
      state_writer_(node_, dds::kRobotState),
      run_writer_(node_, dds::kRunStatus),
      request_writer_(node_, dds::kAcquisitionRequest),
      motion_writer_(node_, dds::kSimRobotMotion),
      status_reader_(node_, dds::kAcquisitionStatus,
                     [this](std::shared_ptr<const msg::AcquisitionStatus> s) { OnStatus(*s); }),
      control_reader_(node_, dds::kControl,
                      [this](std::shared_ptr<const msg::CalibrationControl> c) { OnControl(*c); }),
      tip_reader_(node_, dds::kTipRaw, [this](std::shared_ptr<const msg::TipObservation> t) {
        {
          std::lock_guard<std::mutex> lock(tips_mutex_);
          tips_seen_.emplace(t->header().run_id(), t->header().move_id());
        }
        tips_cv_.notify_all();
      }) {
  if (!options_.dataset.empty()) {
    dataset_ = ReadDataset(options_.dataset);
  } else {
    world_.emplace(options_.world.ToOptions());
  }
  if (!options_.custom_trajectory_file.empty()) {
    const nlohmann::json j = ReadJsonFile(options_.custom_trajectory_file);
    try {
      for (const auto& p : j) custom_.emplace_back(p.at(0).get<double>(), p.at(1).get<double>(), p.at(2).get<double>());
    } catch (const nlohmann::json::exception&) {
      throw std::invalid_argument(options_.custom_trajectory_file +
                                  ": expected a JSON array of [x, y, z] offsets (mm)");
    }
    if (custom_.empty()) throw std::invalid_argument(options_.custom_trajectory_file + ": no offsets");
  }
}

void RobotController::OnStatus(const msg::AcquisitionStatus& status) {
  {
    std::lock_guard<std::mutex> lock(status_mutex_);
    last_status_ = status;
  }
  status_cv_.notify_all();
}

void RobotController::OnControl(const msg::CalibrationControl& control) {
  if (control.command() == msg::CONTROL_STOP) {
    abort_run_ = true;
    WakeWaiters();
    return;
  }
  queue_.Post([this, control] {
    const std::uint32_t run = control.header().run_id();
    if (control.command() != msg::CONTROL_START && control.command() != msg::CONTROL_WATCH) {
      spdlog::warn("control: unknown command {} ignored", static_cast<std::uint32_t>(control.command()));
      return;
    }
    if (runs_done_.count(run)) return;  // a durable control seen again (late join, restart of a peer)
    runs_done_.insert(run);
    const std::string trajectory = control.trajectory().to_string();
    RunTrajectory(run, trajectory.empty() ? (dataset_ ? "dataset" : "1") : trajectory,
                  control.command() == msg::CONTROL_WATCH);
  });
}

std::vector<RobotController::Move> RobotController::Trajectory(const std::string& name) const {
  std::vector<Move> moves;
  if (name == "dataset") {
    if (!dataset_) throw std::invalid_argument("trajectory \"dataset\": this robot replays no dataset");
    for (std::size_t f = 0; f < dataset_->frames.size(); ++f) moves.push_back({Eigen::Vector3d::Zero(), f});
    return moves;
  }
  if (dataset_) throw std::invalid_argument("trajectory \"" + name + "\": a dataset robot can only replay it");
  std::vector<Eigen::Vector3d> offsets;
  if (name == "1")
    offsets = PaperTrajectory1(options_.step_mm);
  else if (name == "2")
    offsets = PaperTrajectory2(options_.step_mm);
  else if (name == "random")
    offsets = world_->RandomTrajectory(options_.random_moves, options_.cube_mm);
  else if (name == "custom" && !custom_.empty())
    offsets = custom_;
  else if (name == "custom")
    throw std::invalid_argument("trajectory \"custom\": this robot has no trajectory file");
  else
    throw std::invalid_argument("trajectory \"" + name + "\" is not 1, 2, random, custom or dataset");
  for (std::size_t k = 0; k < offsets.size(); ++k) moves.push_back({offsets[k], k});
  return moves;
}

bool RobotController::Acquire(const msg::SampleHeader& header, bool flat_slide, msg::SimRobotMotion* motion) {
  const std::uint32_t run_id = header.run_id(), move_id = header.move_id();
  const auto timeout = std::chrono::duration<double>(options_.acquisition_timeout_s);
  const auto timeout_ms = std::chrono::duration_cast<std::chrono::milliseconds>(timeout);
  for (int attempt = 0; attempt <= options_.retries; ++attempt) {
    if (queue_.stopped() || abort_run_) return false;
    if (!request_writer_.WaitForReaders(1, timeout_ms, queue_.stop_flag())) {
      acquire_failure_ = "no volume acquisition running";
      spdlog::warn("run {} move {}: {} (try {} of {})", run_id, move_id, acquire_failure_, attempt + 1,
                   options_.retries + 1);
      continue;
    }
    std::unique_lock<std::mutex> lock(status_mutex_);
    last_status_.reset();
    msg::AcquisitionRequest request;
    request.header(header);
    request.flat_slide(flat_slide);
    using Clock = std::chrono::steady_clock;
    const Clock::time_point deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(timeout);
    const auto resend =
        std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(options_.request_resend_s));
    bool answered = false;
    while (!answered && Clock::now() < deadline) {
      lock.unlock();
      if (motion) motion_writer_.Write(*motion);
      request_writer_.Write(request);
      lock.lock();
      answered = status_cv_.wait_until(lock, std::min(deadline, Clock::now() + resend), [&] {
        return queue_.stopped() || abort_run_ ||
               (last_status_ && last_status_->header().run_id() == run_id &&
                last_status_->header().move_id() == move_id);
      });
    }
    if (!answered) {
      acquire_failure_ = fmt::format("no volume within {} s of the request", options_.acquisition_timeout_s);
      spdlog::warn("run {} move {}: {} (try {} of {})", run_id, move_id, acquire_failure_, attempt + 1,
                   options_.retries + 1);
      continue;
    }
    if (!last_status_) return false;  // stopped
    if (last_status_->outcome() == msg::ACQUISITION_OK) return true;
    acquire_failure_ = "the acquisition failed: " + last_status_->message().to_string();
    spdlog::warn("run {} move {}: {} (try {} of {})", run_id, move_id, acquire_failure_, attempt + 1,
                 options_.retries + 1);
  }
  return false;
}

// Revisits of a move get acquisition ids of their own (the acquisition serves a request once).
constexpr std::uint32_t kRevisitIdStride = 1u << 20;

bool RobotController::Visit(std::uint32_t run_id, const std::vector<Move>& moves, std::size_t k, int round, bool watch,
                            std::vector<FrameTruth>* truths) {
  const auto move_id = static_cast<std::uint32_t>(k);
  std::optional<msg::SimRobotMotion> motion;
  msg::RobotState state;
  state.header(dds::MakeHeader(run_id, move_id, move_id + 1 + static_cast<std::uint32_t>(round) * kRevisitIdStride));
  state.settled(true);
  state.watch_run(watch);
  state.move_count(static_cast<std::uint32_t>(moves.size()));
  if (world_) {
    // Each run has its own noise draws: frame index = run-salted move number.
    const int frame_index = static_cast<int>(k) + (watch ? 100000 : 0);
    const SimulatedFrame f = world_->Move(moves[k].offset_mm, frame_index);
    if (truths) truths->push_back(f.truth);
    state.position_mm(dds::ToArray(f.reported_position_mm));
    if (f.reported_rotation) {
      state.has_rotation(true);
      state.quaternion_wxyz(
          {f.reported_rotation->w(), f.reported_rotation->x(), f.reported_rotation->y(), f.reported_rotation->z()});
    }
    motion.emplace();
    motion->header(state.header());
    motion->offset_mm(dds::ToArray(moves[k].offset_mm));
    motion->frame_index(frame_index);
  } else {
    const DatasetFrame& frame = dataset_->frames[moves[k].frame];
    if (frame.robot_pose) {
      state.position_mm(dds::ToArray(frame.robot_pose->position_mm));
      state.has_rotation(true);
      const Eigen::Quaterniond& q = frame.robot_pose->rotation;
      state.quaternion_wxyz({q.w(), q.x(), q.y(), q.z()});
    } else {
      state.position_mm(dds::ToArray(*frame.robot_position_mm));
    }
  }
  if (options_.settle_s > 0.0) std::this_thread::sleep_for(std::chrono::duration<double>(options_.settle_s));
  state_writer_.Write(state);
  return Acquire(state.header(), false, motion ? &*motion : nullptr);
}

std::vector<std::uint32_t> RobotController::WaitForTips(std::uint32_t run_id, std::size_t move_count) {
  std::vector<std::uint32_t> missing;
  if (options_.tip_wait_s <= 0.0) return missing;
  const auto missing_now = [&] {
    missing.clear();
    for (std::uint32_t k = 0; k < move_count; ++k) {
      if (!tips_seen_.count({run_id, k})) missing.push_back(k);
    }
    return missing.empty() || queue_.stopped() || abort_run_;
  };
  std::unique_lock<std::mutex> lock(tips_mutex_);
  tips_cv_.wait_for(lock, std::chrono::duration<double>(options_.tip_wait_s), missing_now);
  missing_now();
  if (queue_.stopped() || abort_run_) missing.clear();
  return missing;
}

RobotController::RunEnd RobotController::RunTrajectory(std::uint32_t run_id, const std::string& name, bool watch) {
  abort_run_ = false;
  std::vector<Move> moves;
  try {
    moves = Trajectory(name);
  } catch (const std::invalid_argument& e) {
    RunEnd failed{msg::RUN_FAILED, e.what()};
    Report(run_id, 0, failed);
    return failed;
  }
  const std::size_t n = moves.size();
  Report(run_id, n,
         {msg::RUN_STARTED,
          fmt::format("{} trajectory {} ({} moves)", watch ? "watching with" : "calibrating with", name, n)});
  const auto stopped = [&](std::size_t k) {
    return RunEnd{msg::RUN_STOPPED, fmt::format("stopped after {} of {} moves", k, n)};
  };
  const auto end = [&](RunEnd e) {
    Report(run_id, n, e);
    return e;
  };
  // Flat-slide volumes first (distortion calibration); their move ids follow the trajectory's.
  if (!watch && world_) {
    for (int s = 0; s < options_.slides; ++s) {
      const auto slide_id = static_cast<std::uint32_t>(n + s);
      if (!Acquire(dds::MakeHeader(run_id, slide_id, slide_id + 1), true, nullptr)) {
        if (queue_.stopped() || abort_run_) return end(stopped(0));
        return end({msg::RUN_FAILED, fmt::format("flat slide {} was not acquired after {} tries ({})", s,
                                                 options_.retries + 1, acquire_failure_)});
      }
    }
  }
  std::vector<FrameTruth> truths;
  for (std::size_t k = 0; k < n; ++k) {
    if (queue_.stopped() || abort_run_) return end(stopped(k));
    if (!Visit(run_id, moves, k, 0, watch, &truths)) {
      if (queue_.stopped() || abort_run_) return end(stopped(k));
      return end({msg::RUN_FAILED, fmt::format("move {} was not acquired after {} tries ({})", k, options_.retries + 1,
                                               acquire_failure_)});
    }
  }
  RunEnd done{msg::RUN_DONE, "trajectory done"};
  for (int round = 1;; ++round) {
    const std::vector<std::uint32_t> missing = WaitForTips(run_id, n);
    if (missing.empty()) break;
    const std::string list = fmt::format("{}", fmt::join(missing, ", "));
    if (round > options_.retries) {
      done = {msg::RUN_INCOMPLETE, fmt::format("no tip for move(s) {} after {} visits", list, round)};
      break;
    }
    spdlog::warn("run {}: no tip for move(s) {} within {} s: visiting them again (round {} of {})", run_id, list,
                 options_.tip_wait_s, round, options_.retries);
    for (const std::uint32_t k : missing) {
      if (queue_.stopped() || abort_run_) return end(stopped(n));
      if (!Visit(run_id, moves, k, round, watch, nullptr)) {
        if (queue_.stopped() || abort_run_) return end(stopped(n));
        return end({msg::RUN_FAILED, fmt::format("move {} was not acquired again after {} tries ({})", k,
                                                 options_.retries + 1, acquire_failure_)});
      }
    }
  }
  {
    std::lock_guard<std::mutex> lock(tips_mutex_);
    for (auto it = tips_seen_.begin(); it != tips_seen_.end();) it = it->first == run_id ? tips_seen_.erase(it) : ++it;
  }
  if (world_ && !options_.truth_out.empty()) WriteJsonFile(TruthJson(*world_, truths), options_.truth_out);
  return end(done);
}

void RobotController::Report(std::uint32_t run_id, std::size_t move_count, const RunEnd& end) {
  switch (end.state) {
    case msg::RUN_STARTED:
    case msg::RUN_DONE:
      spdlog::info("run {}: {}", run_id, end.message);
      break;
    case msg::RUN_INCOMPLETE:
    case msg::RUN_STOPPED:
      spdlog::warn("run {}: {}", run_id, end.message);
      break;
    default:
      spdlog::error("run {}: {}; run aborted", run_id, end.message);
      break;
  }
  msg::RunStatus status;
  status.header(dds::MakeHeader(run_id, 0));
  status.state(end.state);
  status.move_count(static_cast<std::uint32_t>(move_count));
  status.message(end.message.substr(0, 256));
  run_writer_.Write(status);
}

int RobotController::Run() {
  int code = 0;
  if (!options_.autostart.empty()) {
    const std::uint32_t run = dds::NewRunId();
    runs_done_.insert(run);
    if (RunTrajectory(run, options_.autostart, false).state != msg::RUN_DONE) code = 1;
  }
  queue_.Run();
  return code;
}

void RobotController::WakeWaiters() {
  { std::lock_guard<std::mutex> lock(status_mutex_); }  // a waiter between its check and its wait sees the flag
  status_cv_.notify_all();
  { std::lock_guard<std::mutex> lock(tips_mutex_); }
  tips_cv_.notify_all();
}

void RobotController::Stop() {
  queue_.Stop();
  WakeWaiters();
}

}  // namespace octcal
