#pragma once

/// @file
/// The robot controller service: on a calibration control ("start" or "watch") it runs a
/// trajectory; after each settled move it publishes the robot state, asks for an acquisition
/// and waits for it (timeout, then retries), so that every volume is taken at rest.
///
/// An unanswered request is sent again every `request_resend_s`: Fast DDS 2.9 loses a volatile
/// sample written to a reader that the writer has matched but that has not matched the writer
/// yet (eProsima/Fast-DDS#2641), which a service's first request right after start-up often is.
/// The acquisition answers a repeat of a request it has served with the same status, and never
/// takes a second volume for it.
///
/// A move is done when its tip is observed (octcal/tip/raw, whatever the detection's outcome):
/// a tip detection killed while it held a volume, or a volume lost on the way, leaves a move
/// without one. After the last move the robot waits up to `tip_wait_s` for every move's tip and
/// visits the moves still without one again (their state again, a request with a new
/// acquisition id, so a new volume), up to `retries` rounds; the estimator pairs by (run, move)
/// and replaces a repeated report, so nothing is counted twice. A restarted robot runs a run
/// seen on the durable control topic again from its first move: the moves served before get
/// their statuses again at once (same acquisition ids), without new volumes.
///
/// The robot: the simulated one (the simulated world's robot, which also tells the simulated
/// OCT where it physically is, on octcal/sim/robot_motion), or the positions of a recorded
/// dataset (move k = frame k) for replaying it through the pipeline.
///
/// Subscribes: octcal/calibration/control, octcal/acquisition/status, octcal/tip/raw.
/// Publishes: octcal/robot/state, octcal/acquisition/request, octcal/sim/robot_motion.

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "common/io/dataset.h"
#include "octcalPubSubTypes.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"
#include "services/options/world_options.h"

namespace octcal {

struct RobotControllerOptions {
  dds::NodeOptions node;
  std::string dataset;  ///< Replay this dataset's robot positions; empty = the simulated robot.
  cli::WorldArgs world;
  double step_mm = 0.02;  ///< Paper trajectories' step.
  int random_moves = 31;  ///< Trajectory "random": moves in a cube …
  double cube_mm = 1.0;   ///< … of this side around the start.
  /// Trajectory "custom": offsets from the start (robot frame, mm), a JSON array of [x, y, z].
  std::string custom_trajectory_file;
  int slides = 0;  ///< Flat-slide acquisitions before a calibration run (simulated OCT).
  double acquisition_timeout_s = 60.0;
  double request_resend_s = 1.0;  ///< An unanswered request is sent again this often.
  int retries = 2;                ///< Requests re-sent after a timeout before the run is aborted.
  double settle_s = 0.0;          ///< Wait after each move before acquiring.
  /// After the last move, how long to wait for every move's tip before visiting the moves
  /// without one again; 0: do not wait (no tip detection is expected).
  double tip_wait_s = 10.0;
  /// Run this trajectory ("1", "2", "random", "custom", "dataset") once at start, without a control.
  std::string autostart;
  /// Simulated robot only: write the hidden truth of each run here (demos compare against it;
  /// nothing that estimates reads it).
  std::string truth_out;

  bool IsValid(std::string* error) const;
};

class RobotController {
 public:
  /// Throws std::invalid_argument (options) or std::runtime_error (DDS, dataset).
  explicit RobotController(const RobotControllerOptions& options);
  /// Runs trajectories as controls ask, until Stop(). Returns 0, or 1 when an autostart run
  /// failed.
  int Run();
  void Stop();

 private:
  struct Move {
    Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();  ///< Simulated robot: from the start.
    std::size_t frame = 0;                                ///< Dataset: frame number.
  };
  /// How a run ended, as octcal/robot/run reports it.
  struct RunEnd {
    msg::RunState state = msg::RUN_DONE;
    std::string message;
  };
  std::vector<Move> Trajectory(const std::string& name) const;
  RunEnd RunTrajectory(std::uint32_t run_id, const std::string& trajectory, bool watch);
  /// Logs and publishes a run's state on octcal/robot/run.
  void Report(std::uint32_t run_id, std::size_t move_count, const RunEnd& end);
  /// Moves to `moves[k]`, publishes its state and acquires its volume (acquisition id
  /// k + 1 + round · kRevisitIdStride); false when it was not acquired. Appends the simulated
  /// frame's truth to *truths when given.
  bool Visit(std::uint32_t run_id, const std::vector<Move>& moves, std::size_t k, int round, bool watch,
             std::vector<FrameTruth>* truths);
  /// Waits up to tip_wait_s for a tip of every move in [0, move_count); the moves still without one.
  std::vector<std::uint32_t> WaitForTips(std::uint32_t run_id, std::size_t move_count);
  /// Publishes the request (after the simulated motion, if any: both again on every try, so
  /// that nothing depends on a late joiner receiving history) and waits for its status; false
  /// when every try timed out or failed (acquire_failure_ then says how the last one did).
  bool Acquire(const msg::SampleHeader& header, bool flat_slide, msg::SimRobotMotion* motion);
  void OnControl(const msg::CalibrationControl& control);
  void OnStatus(const msg::AcquisitionStatus& status);
  /// Wakes the waits for a status or tips after Stop() or an abort.
  void WakeWaiters();

  RobotControllerOptions options_;
  std::optional<Dataset> dataset_;
  std::optional<SimulatedWorld> world_;
  std::vector<Eigen::Vector3d> custom_;

  dds::WorkQueue queue_;
  std::atomic<bool> abort_run_{false};
  std::mutex status_mutex_;
  std::condition_variable status_cv_;
  std::optional<msg::AcquisitionStatus> last_status_;
  std::string acquire_failure_;  ///< Why the last try of Acquire failed (the queue's thread only).
  std::set<std::uint32_t> runs_done_;
  std::mutex tips_mutex_;
  std::condition_variable tips_cv_;
  std::set<std::pair<std::uint32_t, std::uint32_t>> tips_seen_;  ///< (run, move) of the runs in progress

  dds::Node node_;
  dds::Writer<msg::RobotStatePubSubType> state_writer_;
  dds::Writer<msg::RunStatusPubSubType> run_writer_;
  dds::Writer<msg::AcquisitionRequestPubSubType> request_writer_;
  dds::Writer<msg::SimRobotMotionPubSubType> motion_writer_;
  dds::Reader<msg::AcquisitionStatusPubSubType> status_reader_;
  dds::Reader<msg::CalibrationControlPubSubType> control_reader_;
  dds::Reader<msg::TipObservationPubSubType> tip_reader_;
};

}  // namespace octcal
