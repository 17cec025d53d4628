#pragma once

/// @file
/// The transform estimation service: the DDS face of a calibration run's logic
/// (common/estimation/calibration_runs.h: pairing by run and move, online solves,
/// completeness, the watch's health). It validates every sample it takes
/// (services/dds/estimation_conversions.h), feeds the run logic in order on its own thread, and
/// publishes what changed: the calibration (durable: late joiners get the latest), the progress
/// and the health.
///
/// With a state file it persists every report of the active and the last complete run
/// (atomically, after each change), and on restart re-solves and republishes: nothing is lost.
///
/// Subscribes: octcal/tip/corrected, octcal/robot/state, octcal/calibration/control.
/// Publishes: octcal/calibration/result, octcal/calibration/progress, octcal/calibration/health.

#include <string>

#include "common/estimation/calibration_runs.h"
#include "octcalPubSubTypes.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"

namespace octcal {

struct TransformEstimationOptions {
  dds::NodeOptions node;
  CalibrationRunsOptions runs;
  std::string state_file;  ///< Persist and restore here (empty: in memory only).

  bool IsValid(std::string* error) const;
};

class TransformEstimation {
 public:
  /// Restores the state file if it exists. Throws std::invalid_argument for invalid options,
  /// std::runtime_error naming the state file when it cannot be read, and when a DDS entity
  /// cannot be created.
  explicit TransformEstimation(const TransformEstimationOptions& options);
  int Run();
  void Stop();

 private:
  void Publish(const RunUpdate& update);
  void Save() const;

  TransformEstimationOptions options_;
  CalibrationRuns runs_;  ///< Touched on the work queue's thread only.
  dds::WorkQueue queue_;

  dds::Node node_;
  dds::Writer<msg::HandEyeCalibrationPubSubType> calibration_writer_;
  dds::Writer<msg::CalibrationProgressPubSubType> progress_writer_;
  dds::Writer<msg::CalibrationHealthPubSubType> health_writer_;
  dds::Reader<msg::CalibrationControlPubSubType> control_reader_;
  dds::Reader<msg::RobotStatePubSubType> robot_reader_;
  dds::Reader<msg::TipObservationPubSubType> tip_reader_;
};

}  // namespace octcal
