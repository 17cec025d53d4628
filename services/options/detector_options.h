#pragma once

/// @file
/// The needle detector's command-line options, shared by `octcal detect|calibrate|evaluate`
/// and octcal-tip-detection: one list of flags, one help text, one way to apply them.

#include <string>

#include <CLI/CLI.hpp>

#include "common/detection/needle_detector.h"

namespace octcal::cli {

/// The tip method (under `method_flag`: "--method" for detect, "--detector" where "--method"
/// is the registration method), --end-window, --insertion-direction, --needle-diameter,
/// --threshold-k, --cluster-tolerance, --voxel-leaf, --clustering, --ellipse-max-minor (choices
/// from the enums' name tables). The method and direction land in the strings (so that a
/// command can tell whether they were given); ApplyDetectorOptions puts them into `o`.
void AddDetectorOptions(CLI::App* cmd, const std::string& method_flag, NeedleDetectorOptions* o, std::string* method,
                        std::string* direction);
void ApplyDetectorOptions(NeedleDetectorOptions* o, const std::string& method, const std::string& direction);

}  // namespace octcal::cli
