#pragma once

/// @file
/// A calibration run's logic, without DDS: what the transform estimation service does with the
/// robot's reports and the corrected tips it receives, in whatever order and however often they
/// arrive.
///
/// - Pairing: a robot report and a tip pair up by (run, move). A report or tip received again
///   for the same move replaces the earlier one, so nothing is counted twice; a tip that is not
///   a tip (a refusal) completes its move without a pair.
/// - A calibration run re-estimates robot ← OCT after every new pair once it has `min_pairs`
///   (an online estimate) and is complete when every move of the run has both halves.
/// - A watch run checks every pair against the last complete calibration (the newest error and
///   the running mean over `health_window` pairs) and follows drift: a DriftTracker
///   (drift_tracker.h), started on the complete run's pairs, scores each watch pair with the
///   calibration known before it (the prequential error), takes it in and gives the current
///   calibration (published as tracked), its predicted error at the working point and the
///   drift rate. The alarm: the tracked calibration's predicted error above
///   `health_threshold_mm`, or the median of its last three prequential errors above it (before
///   the tracker has started: the running error above it).
/// - State: every report of the active and of the last complete run, as JSON, from which a
///   restarted estimator re-solves to the same calibration (and restarts the tracker on it: the
///   watch pairs since are not kept).

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/detection/detection_status.h"
#include "common/estimation/drift_tracker.h"
#include "common/registration/registration.h"

namespace octcal {

/// The robot's report of one move (robot base frame, mm).
struct RobotReport {
  std::uint32_t run_id = 0;
  std::uint32_t move_id = 0;
  /// The tool reference point, or with `q_flange` the flange's position.
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  std::optional<Eigen::Quaterniond> q_flange;  ///< Full pose: the flange's rotation.
  std::uint32_t move_count = 0;                ///< Moves in the run.
  bool watch_run = false;
  double time_s = 0.0;  ///< When the robot reported (its clock).
};

/// One corrected tip observation of one move (OCT frame, mm).
struct TipReport {
  std::uint32_t run_id = 0;
  std::uint32_t move_id = 0;
  DetectionStatus status = DetectionStatus::kNoNeedle;
  Eigen::Vector3d p_Tip_O_mm = Eigen::Vector3d::Zero();
};

/// The start of a run: a calibration or a watch, with the registration it asks for.
struct RunCommand {
  std::uint32_t run_id = 0;
  bool watch = false;
  std::optional<RegistrationMethod> method;  ///< Empty: the estimator's default.
  std::optional<ScaleModel> scale;
};

struct CalibrationEstimate {
  std::uint32_t run_id = 0;
  bool complete = false;  ///< Every move of the run is in (else an online estimate).
  bool tracked = false;   ///< The complete calibration followed through a watch run's pairs.
  RegistrationSummary summary;
};

struct RunProgress {
  std::uint32_t run_id = 0;
  std::uint32_t move_id = 0;       ///< The move just handled (watch runs), else 0.
  std::uint32_t pairs = 0;         ///< Pairs with a tip.
  std::uint32_t observations = 0;  ///< Moves with both halves (tip or refusal).
  std::uint32_t pairs_expected = 0;
  double mean_residual_mm = 0.0;
  std::string message;
};

struct HealthReport {
  std::uint32_t run_id = 0;
  std::uint32_t move_id = 0;
  double last_error_mm = 0.0;     ///< |p_robot − X p_oct| of the newest pair.
  double running_error_mm = 0.0;  ///< Mean over the last `window` pairs.
  std::uint32_t window = 0;
  double threshold_mm = 0.0;
  bool alarm = false;
  /// Drift tracking (all zero while the tracker collects its start pairs).
  DriftTrackerStatus tracking = DriftTrackerStatus::kCollecting;
  std::optional<double> prequential_error_mm;                     ///< Newest pair by the tracked calibration before it.
  double predicted_error_mm = 0.0;                                ///< Tracked calibration at the working point (RMS).
  Eigen::Vector3d drift_rate_mm_per_h = Eigen::Vector3d::Zero();  ///< Robot frame, at the working point.
  double drift_rate_sigma_mm_per_h = 0.0;
  std::string message;  ///< The state and what to do (a few moves re-anchor an alarm).
};

/// What one report changed, for the service to publish.
struct RunUpdate {
  std::optional<CalibrationEstimate> calibration;
  std::optional<RunProgress> progress;
  std::optional<HealthReport> health;
};

struct CalibrationRunsOptions {
  RegistrationOptions registration;  ///< Default method and scale; a run's command overrides them.
  int min_pairs = 6;                 ///< Online estimates start with this many pairs.
  /// Alarm when the tracked calibration's predicted error at the working point exceeds this
  /// (the clinical need: the tip placed to ~10 µm).
  double health_threshold_mm = 0.010;
  int health_window = 10;  ///< Pairs in the running error.
  /// The drift tracker of watch runs (its alarm threshold is health_threshold_mm; it starts
  /// with the complete run's registration options).
  DriftTrackerOptions tracking;

  bool IsValid(std::string* error) const;
};

class CalibrationRuns {
 public:
  /// Throws std::invalid_argument naming the first invalid option.
  explicit CalibrationRuns(const CalibrationRunsOptions& options);

  RunUpdate OnCommand(const RunCommand& command);
  RunUpdate OnRobot(const RobotReport& report);
  RunUpdate OnTip(const TipReport& tip);

  /// The last complete calibration, if any.
  const std::optional<CalibrationEstimate>& complete() const { return complete_; }
  /// The run being calibrated, if any.
  std::optional<std::uint32_t> active_run() const { return active_; }

  /// Every report of the active and the last complete run (the state file's content).
  nlohmann::json State() const;
  /// Restores a State() and re-solves: the updates to publish again (the complete calibration
  /// first). Throws std::invalid_argument naming what is wrong with `state`.
  std::vector<RunUpdate> Restore(const nlohmann::json& state);

 private:
  struct Run {
    std::uint32_t run_id = 0;
    bool watch = false;
    bool robot_seen = false;  ///< The robot says whether it is a calibration or a watch.
    std::uint32_t move_count = 0;
    std::uint32_t watched = 0;  ///< Watch run: moves checked so far.
    std::optional<RegistrationMethod> method;
    std::optional<ScaleModel> scale;
    std::map<std::uint32_t, RobotReport> robot;
    std::map<std::uint32_t, TipReport> tips;
  };

  Run& RunFor(std::uint32_t run_id);
  RunUpdate Update(Run& run, std::uint32_t move);
  RunUpdate Solve(Run& run);
  std::optional<HealthReport> CheckHealth(const Run& run, std::uint32_t move, RunUpdate* update);
  void StartTracking(const Run& run);
  RegistrationOptions OptionsFor(const Run& run) const;

  CalibrationRunsOptions options_;
  std::map<std::uint32_t, Run> runs_;  ///< Runs seen (calibration and watch).
  std::optional<std::uint32_t> active_;
  std::optional<Run> complete_run_;
  std::optional<CalibrationEstimate> complete_;
  std::vector<double> health_errors_mm_;  ///< The watch's last `health_window` errors.
  std::optional<DriftTracker> tracker_;   ///< Since the last complete calibration.
  std::vector<double> recent_errors_mm_;  ///< The tracker's last three prequential errors.
};

/// The pair of a robot report and a tip (the tip's point in the OCT frame).
PointPair PairOf(const RobotReport& robot, const TipReport& tip);

}  // namespace octcal
