#pragma once

/// @file
/// The transform estimation service: pairs corrected tips with robot states by (run, move),
/// re-estimates robot ← OCT after every new pair (any registration method), and publishes the
/// calibration (durable: late joiners get the latest) and the progress. When every move of a
/// run has its observation the calibration is complete.
///
/// Then it keeps watch: every pair of a watch run is checked against the complete calibration,
/// and octcal/calibration/health carries the newest error, the running mean over a window and
/// an alarm past a threshold (a calibration goes stale as the setup drifts).
///
/// With a state file it persists every observation of the active and the last complete run
/// (atomically, after each one), and on restart re-solves and republishes: nothing is lost.
///
/// Subscribes: octcal/tip/corrected, octcal/robot/state, octcal/calibration/control.
/// Publishes: octcal/calibration/result, octcal/calibration/progress, octcal/calibration/health.

#include <deque>
#include <map>
#include <optional>
#include <string>

#include "common/registration/registration.h"
#include "octcalPubSubTypes.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"

namespace octcal {

struct TransformEstimationOptions {
  dds::NodeOptions node;
  RegistrationOptions registration;  ///< Default method and scale; a run's control overrides them.
  int min_pairs = 6;                 ///< Online estimates start with this many pairs.
  std::string state_file;            ///< Persist and restore here (empty: in memory only).
  double health_threshold_mm = 0.02; ///< Alarm when the running error exceeds this.
  int health_window = 10;            ///< Pairs in the running error.

  bool IsValid(std::string* error) const;
};

class TransformEstimation {
 public:
  /// Restores the state file if it exists (throws std::runtime_error if it cannot be read).
  explicit TransformEstimation(const TransformEstimationOptions& options);
  int Run();
  void Stop();

 private:
  struct RunData {
    std::uint32_t run_id = 0;
    bool watch = false;
    bool robot_seen = false;
    std::uint32_t move_count = 0;
    std::uint32_t watched = 0;  ///< Watch run: moves with both halves handled.
    std::string method, scale_model;  ///< From the run's control; empty = the defaults.
    std::map<std::uint32_t, msg::RobotState> robot;
    std::map<std::uint32_t, msg::TipObservation> tips;
  };
  struct Calibration {
    RunData run;
    RegistrationSummary summary;
  };

  RunData& RunFor(std::uint32_t run_id);
  void OnRobot(const msg::RobotState& state);
  void OnTip(const msg::TipObservation& tip);
  void OnControl(const msg::CalibrationControl& control);
  void Update(RunData& run, std::uint32_t move);
  void Solve(RunData& run);
  void CheckHealth(const RunData& run, std::uint32_t move);
  RegistrationOptions OptionsFor(const RunData& run) const;
  void Save() const;
  void Load();

  TransformEstimationOptions options_;
  dds::WorkQueue queue_;
  std::map<std::uint32_t, RunData> runs_;  ///< Runs seen (calibration and watch).
  std::optional<std::uint32_t> active_;    ///< The calibration run being estimated.
  std::optional<Calibration> complete_;    ///< The last complete calibration.
  std::deque<double> health_errors_mm_;

  dds::Node node_;
  dds::Writer<msg::HandEyeCalibrationPubSubType> calibration_writer_;
  dds::Writer<msg::CalibrationProgressPubSubType> progress_writer_;
  dds::Writer<msg::CalibrationHealthPubSubType> health_writer_;
  dds::Reader<msg::CalibrationControlPubSubType> control_reader_;
  dds::Reader<msg::RobotStatePubSubType> robot_reader_;
  dds::Reader<msg::TipObservationPubSubType> tip_reader_;
};

}  // namespace octcal
