#pragma once

/// @file
/// Where IDL samples (octcal::msg) and library types meet: times, ids, Eigen vectors, Volume and
/// FanModel here; detections in detection_conversions.h, registrations in
/// registration_conversions.h (apart, so that a service links only the libraries it uses). Also
/// each sample as JSON, for `octcal echo` and logs.

#include <cstdint>
#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/base/enum_names.h"
#include "common/detection/detection_status.h"
#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"
#include "octcal.h"

namespace octcal::dds {

/// Nanoseconds since the Unix epoch.
std::uint64_t NowNs();
/// Seconds from `from_ns` to `to_ns` (negative if the clocks of two hosts disagree that way).
double SecondsBetween(std::uint64_t from_ns, std::uint64_t to_ns);
/// A fresh run id (ms since the epoch, folded into [1, 4e9]; 0 means "no run").
std::uint32_t NewRunId();
msg::SampleHeader MakeHeader(std::uint32_t run_id, std::uint32_t move_id, std::uint32_t acquisition_id = 0);

Eigen::Vector3d ToEigen(const std::array<double, 3>& a);
std::array<double, 3> ToArray(const Eigen::Vector3d& v);

/// Throws std::invalid_argument naming the field when the sample's sizes, spacings or data
/// length do not describe a volume.
Volume FromMsg(const msg::OctVolume& sample);
/// The volume of `sample` without copying its voxels: they move into the Volume. Throws
/// std::invalid_argument like FromMsg (the sample keeps its voxels then).
Volume TakeVoxels(msg::OctVolume* sample);
/// A read-only view (Volume::View) over voxels that are not in the sample's `data`: `fields`
/// gives the sizes, spacings and voxel type, `voxels` the `voxel_bytes` bytes read in place
/// (services/dds/in_place_volume.h). Throws std::invalid_argument like FromMsg.
Volume ViewOf(const msg::OctVolume& fields, const std::uint8_t* voxels, std::size_t voxel_bytes);
/// Throws std::invalid_argument when the voxels exceed dds::kMaxVolumeBytes.
msg::OctVolume ToMsg(const Volume& volume, const msg::SampleHeader& header, bool flat_slide);
/// The same, moving the voxels into the sample (the volume is empty afterwards): no 64 MiB copy,
/// and no fresh 64 MiB to fault in. Throws like the above (the volume keeps its voxels then).
msg::OctVolume ToMsg(Volume&& volume, const msg::SampleHeader& header, bool flat_slide);

/// A tip's status on the wire and back; std::nullopt for a value the IDL does not define (a
/// sample from a newer or hostile writer).
msg::TipStatus ToMsg(DetectionStatus status);
std::optional<DetectionStatus> FromMsg(msg::TipStatus status);

/// The names of the IDL's own enums (in JSON and logs).
inline constexpr EnumNames<msg::ControlCommand, 3> kControlCommandNames{
    {{msg::CONTROL_START, "start"}, {msg::CONTROL_WATCH, "watch"}, {msg::CONTROL_STOP, "stop"}}};
inline constexpr EnumNames<msg::RunState, 5> kRunStateNames{{{msg::RUN_STARTED, "started"},
                                                             {msg::RUN_DONE, "done"},
                                                             {msg::RUN_INCOMPLETE, "incomplete"},
                                                             {msg::RUN_STOPPED, "stopped"},
                                                             {msg::RUN_FAILED, "failed"}}};
inline constexpr EnumNames<msg::AcquisitionOutcome, 2> kAcquisitionOutcomeNames{
    {{msg::ACQUISITION_OK, "ok"}, {msg::ACQUISITION_FAILED, "failed"}}};
/// As the drift tracker's statuses are named (common/estimation/drift_tracker.h).
inline constexpr EnumNames<msg::TrackingStatus, 3> kTrackingStatusNames{
    {{msg::TRACKING_COLLECTING, "collecting"}, {msg::TRACKING_OK, "tracking"}, {msg::TRACKING_ALARM, "alarm"}}};

FanModel FromMsg(const msg::DistortionModel& sample);
msg::DistortionModel ToMsg(const FanModel& model, double flatness_rms_mm, const msg::SampleHeader& header);

/// The 4×4 OCT → robot matrix of a calibration sample.
Eigen::Matrix4d MatrixOf(const msg::HandEyeCalibration& calibration);

nlohmann::json ToJson(const msg::SampleHeader& s);
nlohmann::json ToJson(const msg::RobotState& s);
nlohmann::json ToJson(const msg::RunStatus& s);
nlohmann::json ToJson(const msg::AcquisitionRequest& s);
nlohmann::json ToJson(const msg::AcquisitionStatus& s);
nlohmann::json ToJson(const msg::SimRobotMotion& s);
nlohmann::json ToJson(const msg::OctVolume& s);  ///< Header and geometry; not the voxels.
nlohmann::json ToJson(const msg::TipObservation& s);
nlohmann::json ToJson(const msg::DistortionModel& s);
nlohmann::json ToJson(const msg::CalibrationControl& s);
nlohmann::json ToJson(const msg::HandEyeCalibration& s);
nlohmann::json ToJson(const msg::CalibrationProgress& s);
nlohmann::json ToJson(const msg::CalibrationHealth& s);

}  // namespace octcal::dds
