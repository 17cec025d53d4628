#include "tools/octcal/dataset_detection.h"

#include <atomic>
#include <mutex>

#include "common/io/input_error.h"
#include "common/io/nrrd.h"
#include "common/parallel/parallel_for.h"

namespace octcal::cli {

std::vector<FrameDetection> DetectFrames(const Dataset& dataset, int first, int last,
                                         const NeedleDetectorOptions& options,
                                         const std::optional<FanModel>& distortion, int threads,
                                         const std::function<void(int, int)>& progress) {
  const int count = last - first + 1;
  std::vector<FrameDetection> out(static_cast<std::size_t>(std::max(0, count)));
  std::atomic<int> done{0};
  std::mutex progress_mutex;
  try {
    std::vector<NeedleDetector> detectors;
    for (int t = 0; t < std::max(1, threads); ++t) detectors.emplace_back(options);
    ParallelForWithWorker(count, threads, [&](int n, int worker) {
      const int f = first + n;
      FrameDetection& fd = out[static_cast<std::size_t>(n)];
      fd.frame = f;
      const Volume volume = ReadNrrd(dataset.VolumePath(static_cast<std::size_t>(f)));
      if (volume.type() != VoxelType::kUint8) {
        throw InputError(dataset.VolumePath(static_cast<std::size_t>(f)).string() +
                         ": the detector needs uint8 volumes, this one is " + ToString(volume.type()));
      }
      fd.detection = detectors[static_cast<std::size_t>(worker)].Detect(volume, distortion);
      const DatasetFrame& df = dataset.frames[static_cast<std::size_t>(f)];
      fd.pair.p_O = fd.detection.tip_mm;
      if (df.robot_pose) {
        fd.pair.p_R = df.robot_pose->position_mm;
        fd.pair.R_flange = df.robot_pose->rotation.toRotationMatrix();
      } else {
        fd.pair.p_R = *df.robot_position_mm;
      }
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(d, count);
      }
    });
  } catch (const std::exception& e) {
    throw InputError(e.what());
  }
  return out;
}

std::pair<int, int> ParseFrameRange(const std::string& range, int frame_count) {
  if (range.empty()) return {0, frame_count - 1};
  const std::size_t colon = range.find(':');
  if (colon == std::string::npos) throw InputError("--frames \"" + range + "\": expected A:B (e.g. 0:199)");
  try {
    const std::string a = range.substr(0, colon), b = range.substr(colon + 1);
    const int first = a.empty() ? 0 : std::stoi(a);
    const int last = b.empty() ? frame_count - 1 : std::stoi(b);
    if (first < 0 || last < first || first >= frame_count) {
      throw InputError("--frames " + range + ": outside the dataset's " + std::to_string(frame_count) + " frames");
    }
    return {first, std::min(last, frame_count - 1)};
  } catch (const std::logic_error&) {
    throw InputError("--frames \"" + range + "\": A and B must be frame numbers");
  }
}

void ApplyDatasetHints(const Dataset& dataset, bool diameter_given, NeedleDetectorOptions* options) {
  if (!options->insertion_direction && dataset.oct.insertion_direction) {
    options->insertion_direction = Parse(kInsertionDirectionNames, *dataset.oct.insertion_direction);
  }
  if (!diameter_given) options->needle_diameter_mm = dataset.oct.needle_diameter_mm;
}

}  // namespace octcal::cli
