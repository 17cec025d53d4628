#pragma once

/// @file
/// The transform estimation's samples ↔ its run logic (common/estimation/calibration_runs.h).
/// What arrives from the network is validated here: a sample that cannot be honoured is refused
/// with the reason in *why (std::nullopt), never passed on.

#include <cstdint>
#include <optional>
#include <string>

#include "common/estimation/calibration_runs.h"
#include "octcal.h"

namespace octcal::dds {

/// The most moves a run may have (a bound on what a sample may ask the estimator to hold).
inline constexpr std::uint32_t kMaxRunMoves = 100000;

/// Refused: a position that is not finite, a rotation that is not a unit quaternion, a move
/// count of 0 or above kMaxRunMoves, a move id not below the move count, run id 0.
std::optional<RobotReport> FromMsg(const msg::RobotState& state, std::string* why);
/// Refused: an unknown status, a tip reported found whose position is not finite, run id 0.
std::optional<TipReport> FromMsg(const msg::TipObservation& tip, std::string* why);
/// Start and watch; std::nullopt with an empty *why for a stop (not the estimator's), refused
/// for an unknown command, method or scale model, or run id 0.
std::optional<RunCommand> FromMsg(const msg::CalibrationControl& control, std::string* why);

msg::HandEyeCalibration ToMsg(const CalibrationEstimate& estimate);
msg::CalibrationProgress ToMsg(const RunProgress& progress);
msg::CalibrationHealth ToMsg(const HealthReport& health);
msg::TrackingStatus ToMsg(DriftTrackerStatus status);

}  // namespace octcal::dds
