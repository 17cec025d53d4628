#pragma once

/// @file
/// The dataset folder of design.md §3: `dataset.json` plus one NRRD volume per frame.
///
///     { "oct": { "distortion": {"x_c":…, "z_xc":…, "y_c":…, "z_yc":…},
///                "insertion_direction": "+y", "needle_diameter_mm": 0.31 },
///       "frames": [ { "volume": "frame_000.nrrd", "robot_position_mm": [x, y, z] }, … ] }
///
/// A frame gives either the robot's tip position (mm, robot base frame) or a full flange pose
/// `"robot_pose": {"position_mm": [...], "quaternion_wxyz": [...]}`. Extra keys are kept
/// (round-tripped) and otherwise ignored.

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/distortion/fan_model.h"

namespace octcal {

/// Pose of the robot flange in the robot base frame: p_base = R · p_flange + position.
struct RobotPose {
  Eigen::Vector3d position_mm = Eigen::Vector3d::Zero();
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();
};

struct DatasetFrame {
  std::string volume;  ///< Path of the NRRD volume, relative to the dataset folder.
  /// Exactly one of the two is set.
  std::optional<Eigen::Vector3d> robot_position_mm;
  std::optional<RobotPose> robot_pose;
  nlohmann::json extra = nlohmann::json::object();  ///< Keys octcal does not interpret.
};

struct DatasetOct {
  std::optional<FanModel> distortion;
  /// "+x", "-x", "+y" or "-y"; absent means unknown (the detector then finds the axis).
  std::optional<std::string> insertion_direction;
  double needle_diameter_mm = 0.31;
  nlohmann::json extra = nlohmann::json::object();
};

struct Dataset {
  std::filesystem::path folder;
  DatasetOct oct;
  std::vector<DatasetFrame> frames;
  nlohmann::json extra = nlohmann::json::object();

  /// Absolute path of frame f's volume.
  std::filesystem::path VolumePath(std::size_t f) const { return folder / frames.at(f).volume; }
  /// True if every frame gives a full pose (then a tool offset must be estimated).
  bool HasPoses() const;
};

/// Reads `folder/dataset.json` and checks that every frame's volume file exists.
/// Throws InputError naming the file and the field when anything is missing or malformed.
Dataset ReadDataset(const std::filesystem::path& folder);

/// Writes `folder/dataset.json` (creating the folder). Volumes are written by the caller.
void WriteDataset(const Dataset& dataset, const std::filesystem::path& folder);

/// Parses a distortion model from JSON {x_c, z_xc, y_c, z_yc} (extra keys allowed). `where`
/// names the input in error messages. Throws InputError.
FanModel FanModelFromJson(const nlohmann::json& json, const std::string& where);
nlohmann::json ToJson(const FanModel& model);
/// [x, y, z].
nlohmann::json ToJson(const Eigen::Vector3d& v);

/// Reads a distortion FILE (design.md §3): JSON with at least x_c, z_xc, y_c, z_yc, either at the
/// top level or under "oct.distortion" (a dataset.json). Throws InputError.
FanModel ReadFanModel(const std::filesystem::path& file);

/// Reads a JSON file; throws InputError naming the file if it cannot be read or parsed.
nlohmann::json ReadJsonFile(const std::filesystem::path& file);
/// Writes pretty JSON; throws std::runtime_error naming the file on failure.
void WriteJsonFile(const nlohmann::json& json, const std::filesystem::path& file);

}  // namespace octcal
