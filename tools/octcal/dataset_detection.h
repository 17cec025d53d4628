#pragma once

/// @file
/// Detection over a dataset's frames (calibrate and evaluate share it): every frame's tip or
/// the reason it has none, paired with the robot's report for that frame.

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "common/detection/needle_detector.h"
#include "common/io/dataset.h"
#include "common/registration/registration.h"

namespace octcal::cli {

struct FrameDetection {
  int frame = 0;
  NeedleDetection detection;
  PointPair pair;  ///< Valid when detection.ok().
};

/// Frames [first, last] (inclusive, clamped to the dataset). Detects in parallel on `threads`
/// threads; `progress(done, total)` after each frame. Throws InputError for unreadable volumes.
std::vector<FrameDetection> DetectFrames(const Dataset& dataset, int first, int last,
                                         const NeedleDetectorOptions& options,
                                         const std::optional<FanModel>& distortion, int threads,
                                         const std::function<void(int, int)>& progress);

/// "A:B" → [A, B] (either side may be empty: start, end of the dataset). Throws InputError.
std::pair<int, int> ParseFrameRange(const std::string& range, int frame_count);

/// Detector options completed from the dataset's oct section (insertion direction, needle
/// diameter) where the command line left them unset.
void ApplyDatasetHints(const Dataset& dataset, bool diameter_given, NeedleDetectorOptions* options);

}  // namespace octcal::cli
