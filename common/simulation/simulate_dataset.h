#pragma once

/// @file
/// Writes a simulated calibration run as a dataset folder (design.md §3) and its ground truth in
/// a separate JSON file beside the folder, where no estimator looks.

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "common/simulation/simulated_world.h"

namespace octcal {

struct SimulateDatasetSummary {
  std::filesystem::path dataset_folder;
  std::filesystem::path truth_file;
  int frames = 0;
  double render_seconds = 0.0;  ///< Total time spent rendering volumes.
};

/// The truth file's path for a dataset folder: `<folder>.truth.json` beside it.
std::filesystem::path TruthFileFor(const std::filesystem::path& dataset_folder);

/// Acquires one frame per trajectory offset and writes `folder/dataset.json`,
/// `folder/frame_NNN.nrrd` and the truth file. `write_distortion` puts the scanner's fan
/// model into `oct.distortion` (as a calibrated scanner would have it). With `preview_prefix`
/// non-empty, PNG previews of the first frame are written there. `progress(done, total)` is
/// called after each frame. Throws on I/O failure.
SimulateDatasetSummary SimulateDataset(const SimulatedWorld& world, const std::vector<Eigen::Vector3d>& trajectory_mm,
                                       const std::filesystem::path& folder, bool write_distortion,
                                       const std::string& preview_prefix = "",
                                       const std::function<void(int, int)>& progress = {});

/// The truth of a world as JSON: X_RO (4×4 row-major, quaternion, translation), tool offset,
/// and per frame the tip (corrected and raw OCT, robot) and ball centre.
nlohmann::json TruthJson(const SimulatedWorld& world, const std::vector<FrameTruth>& frames);

}  // namespace octcal
