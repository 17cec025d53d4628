// octcal track: online calibration over a recording in time order (design.md §3). Every frame
// is first scored by the calibration known before it (the prequential error), then taken in,
// by the same DriftTracker the live estimator runs.

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <memory>
#include <sstream>
#include <thread>

#include "common/estimation/drift_tracker.h"
#include "common/io/input_error.h"
#include "services/options/detector_options.h"
#include "tools/octcal/cli_common.h"
#include "tools/octcal/dataset_detection.h"
#include "tools/octcal/track_plot.h"

namespace octcal::cli {
namespace {

struct TrackArgs {
  std::vector<std::string> datasets;
  std::string distortion;
  // The best explicit choice on real scanners today (the hexapod's): the needle's end, and a
  // per-axis scale with signs. `calibrate`'s automatic choice can replace these defaults.
  std::string method = "end";
  std::string scale = "per-axis";
  std::string insertion_direction;
  NeedleDetectorOptions detector;
  DriftTrackerOptions tracker;
  std::vector<double> working_point;
  std::string noise_file;
  bool no_learning = false;
  std::string plot;
  std::string out;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool json = false;
  CLI::Option* diameter = nullptr;
};

struct Frame {
  std::size_t folder = 0;
  int index = 0;
  double time_s = 0.0;
  const FrameDetection* detection = nullptr;
};

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1)];
}

nlohmann::json NoiseJson(const DriftNoise& n) {
  return {{"tip_sigma_O_mm", ToJson(n.tip_sigma_O_mm)},
          {"robot_sigma_mm", n.robot_sigma_mm},
          {"translation_mm2_per_s", n.translation_mm2_per_s},
          {"rate_mm2_per_s3", n.rate_mm2_per_s3},
          {"rotation_rad2_per_s", n.rotation_rad2_per_s},
          {"log_scale_per_s", n.log_scale_per_s},
          {"offset_mm2_per_s", n.offset_mm2_per_s}};
}

// A noise model from a file: a track result's "noise" or the object itself.
DriftNoise ReadNoise(const std::string& file) {
  const nlohmann::json j0 = ReadJsonFile(file);
  const nlohmann::json& j = j0.contains("noise") ? j0.at("noise") : j0;
  try {
    DriftNoise n;
    const auto& s = j.at("tip_sigma_O_mm");
    n.tip_sigma_O_mm = Eigen::Vector3d(s.at(0).get<double>(), s.at(1).get<double>(), s.at(2).get<double>());
    n.robot_sigma_mm = j.at("robot_sigma_mm").get<double>();
    n.translation_mm2_per_s = j.at("translation_mm2_per_s").get<double>();
    n.rate_mm2_per_s3 = j.at("rate_mm2_per_s3").get<double>();
    n.rotation_rad2_per_s = j.at("rotation_rad2_per_s").get<double>();
    n.log_scale_per_s = j.at("log_scale_per_s").get<double>();
    n.offset_mm2_per_s = j.at("offset_mm2_per_s").get<double>();
    if (std::string why; !n.IsValid(&why)) throw InputError(file + ": noise: " + why);
    return n;
  } catch (const nlohmann::json::exception& e) {
    throw InputError(file + ": not a noise model (" + std::string(e.what()) + ")");
  }
}

nlohmann::json MatrixRows(const Eigen::Matrix4d& M) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return rows;
}

int Run(TrackArgs& a) {
  ApplyDetectorOptions(&a.detector, a.method, a.insertion_direction);
  a.tracker.start.scale = *Parse(kScaleModelNames, a.scale);
  if (!a.working_point.empty()) {
    a.tracker.working_point_O_mm = Eigen::Vector3d(a.working_point[0], a.working_point[1], a.working_point[2]);
  }
  if (!a.noise_file.empty()) a.tracker.noise = ReadNoise(a.noise_file);
  a.tracker.learn_noise = !a.no_learning;
  if (std::string why; !a.tracker.IsValid(&why)) throw InputError(why);
  DriftTracker tracker(a.tracker);

  // Every folder's frames, detected; then merged in time order (folders of one recording share
  // its clock; ties keep the order given).
  std::vector<Dataset> datasets;
  std::vector<std::vector<FrameDetection>> detections;
  std::vector<Frame> frames;
  int total = 0;
  for (const std::string& folder : a.datasets) {
    datasets.push_back(ReadDataset(folder));
    total += static_cast<int>(datasets.back().frames.size());
  }
  Progress progress("detecting", total);
  int done_before = 0;
  for (std::size_t d = 0; d < datasets.size(); ++d) {
    const Dataset& dataset = datasets[d];
    if (dataset.frames.empty()) throw InputError(a.datasets[d] + ": no frames");
    if (dataset.HasPoses() != datasets.front().HasPoses()) {
      throw InputError(a.datasets[d] + ": its frames " + (dataset.HasPoses() ? "give" : "do not give") +
                       " full robot poses, unlike " + a.datasets.front() + "'s");
    }
    for (std::size_t f = 0; f < dataset.frames.size(); ++f) {
      const nlohmann::json& extra = dataset.frames[f].extra;
      if (!extra.contains("time_s") || !extra["time_s"].is_number() || !std::isfinite(extra["time_s"].get<double>())) {
        throw InputError(a.datasets[d] + ": frame " + std::to_string(f) +
                         " has no time_s (track needs every frame's acquisition time, design.md §3)");
      }
    }
    NeedleDetectorOptions options = a.detector;
    ApplyDatasetHints(dataset, a.diameter && a.diameter->count() > 0, &options);
    const std::optional<FanModel> distortion =
        !a.distortion.empty() ? std::optional<FanModel>(ReadFanModel(a.distortion)) : dataset.oct.distortion;
    detections.push_back(DetectFrames(dataset, 0, static_cast<int>(dataset.frames.size()) - 1, options, distortion,
                                      a.threads, [&](int done, int) { progress.Update(done_before + done); }));
    done_before += static_cast<int>(dataset.frames.size());
  }
  for (std::size_t d = 0; d < datasets.size(); ++d) {
    for (const FrameDetection& fd : detections[d]) {
      const double t = datasets[d].frames[static_cast<std::size_t>(fd.frame)].extra["time_s"].get<double>();
      frames.push_back(Frame{d, fd.frame, t, &fd});
    }
  }
  std::stable_sort(frames.begin(), frames.end(), [](const Frame& x, const Frame& y) { return x.time_s < y.time_s; });

  nlohmann::json out_frames = nlohmann::json::array();
  nlohmann::json steps = nlohmann::json::array();
  std::vector<double> errors;
  std::vector<TrackPlotPoint> plot_points;
  int alarms = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const Frame& f = frames[k];
    const NeedleDetection& det = f.detection->detection;
    nlohmann::json jf{{"folder", a.datasets[f.folder]},
                      {"volume", datasets[f.folder].frames[static_cast<std::size_t>(f.index)].volume},
                      {"time_s", f.time_s},
                      {"error_mm", nullptr},
                      {"refused", nullptr}};
    std::optional<DriftTrackerUpdate> update;
    if (det.ok()) {
      update = tracker.Add(f.time_s, f.detection->pair);
      jf["tip_mm"] = ToJson(f.detection->pair.p_O);  // the pair's OCT side (its robot side is the dataset's)
      jf["outcome"] = ToString(update->outcome);
      if (update->error_mm) {
        jf["error_mm"] = *update->error_mm;
        jf["nis"] = update->nis;
        errors.push_back(*update->error_mm);
      }
      if (update->step_mm) {
        jf["step_mm"] = ToJson(*update->step_mm);
        steps.push_back({{"frame", k},
                         {"time_s", f.time_s},
                         {"step_mm", ToJson(*update->step_mm)},
                         {"onset_pair", *update->step_onset_pair}});
      }
    } else {
      jf["refused"] = ToString(det.status) + (det.message.empty() ? "" : ": " + det.message);
    }
    const DriftTrackerSummary s = tracker.Summary(f.time_s);
    jf["alarm"] = s.alarm;
    alarms += s.alarm && tracker.started();
    if (tracker.started()) {
      jf["predicted_error_mm"] = s.predicted_error_mm;
      jf["drift_mm"] = ToJson(s.drift_since_start_mm);
      jf["tool_at_working_point_mm"] = ToJson(s.tool_at_working_point_mm);
    }
    out_frames.push_back(jf);
    TrackPlotPoint p;
    p.time_h = f.time_s / 3600.0;
    p.error_mm = update && update->error_mm ? *update->error_mm : std::nan("");
    p.outlier = update && update->outcome == PairOutcome::kOutlier;
    p.step = update && update->outcome == PairOutcome::kStep;
    p.started = tracker.started();
    p.predicted_error_mm = s.predicted_error_mm;
    p.drift_mm = s.drift_since_start_mm;
    p.alarm = s.alarm && tracker.started();
    plot_points.push_back(p);
  }
  const double end_time = frames.back().time_s;
  const DriftTrackerSummary s = tracker.Summary(end_time);
  nlohmann::json j{{"datasets", a.datasets},
                   {"frames", out_frames},
                   {"detector", ToString(a.detector.method)},
                   {"end_window_mm", a.detector.end_window_mm},
                   {"scale_model", a.scale},
                   {"alarm_threshold_mm", a.tracker.alarm_threshold_mm},
                   {"steps", steps},
                   {"frames_in_alarm", alarms},
                   {"noise", NoiseJson(s.noise)},
                   {"noise_learned_at_pairs", s.noise_learned_at},
                   {"tracker_status", ToString(s.status)},
                   {"message", s.message}};
  if (!tracker.started()) return Fail("no calibration: " + s.message, a.json, j);
  const Stats e = Summarise(errors);
  const double p95 = Percentile(errors, 0.95);
  const Eigen::Quaterniond q(s.calibration.R);
  j["status"] = "ok";
  j["median_error_mm"] = e.median;
  j["mean_error_mm"] = e.mean;
  j["p95_error_mm"] = p95;
  j["max_error_mm"] = e.max;
  j["frames_scored"] = errors.size();
  j["calibration"] = {{"matrix", MatrixRows(s.calibration.Matrix())},
                      {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}},
                      {"translation_mm", ToJson(s.calibration.T)},
                      {"scale", ToJson(s.calibration.scale)},
                      {"time_s", end_time},
                      {"online", true}};
  if (s.calibration.tool_offset_mm) j["calibration"]["tool_offset_mm"] = ToJson(*s.calibration.tool_offset_mm);
  j["working_point_O_mm"] = ToJson(s.working_point_O_mm);
  if (s.working_rotation_F) {
    const Eigen::Matrix3d& W = *s.working_rotation_F;
    j["working_rotation_F"] = {{W(0, 0), W(0, 1), W(0, 2)}, {W(1, 0), W(1, 1), W(1, 2)}, {W(2, 0), W(2, 1), W(2, 2)}};
  }
  j["predicted_error_mm"] = s.predicted_error_mm;
  j["drift_rate_mm_per_h"] = ToJson(s.drift_rate_mm_per_h);
  j["drift_rate_sigma_mm_per_h"] = s.drift_rate_sigma_mm_per_h;
  j["drift_since_start_mm"] = ToJson(s.drift_since_start_mm);
  j["pairs"] = s.pairs;
  j["pairs_used"] = s.pairs_used;
  j["outliers"] = s.outliers;
  if (!a.out.empty()) WriteJsonFile(j, a.out);
  if (!a.plot.empty()) WriteTrackPlot(plot_points, a.tracker.alarm_threshold_mm, a.plot);

  std::ostringstream h;
  h << std::fixed << std::setprecision(1) << "tracked " << frames.size() << " frames of " << a.datasets.size()
    << " folder(s) over " << std::setprecision(2) << (end_time - frames.front().time_s) / 3600.0
    << " h: " << errors.size() << " scored, prequential error median " << std::setprecision(1) << 1000 * e.median
    << " µm, p95 " << 1000 * p95 << " µm, max " << 1000 * e.max << " µm; " << s.outliers << " outliers, "
    << steps.size() << " steps taken in, " << alarms << " frames in alarm\n  now: " << s.message << "\n  drift "
    << 1000 * s.drift_since_start_mm.norm() << " µm since the start; noise learned at " << s.noise_learned_at
    << " pairs (tip σ " << 1000 * s.noise.tip_sigma_O_mm.transpose() << " µm)\n";
  if (!a.out.empty()) h << "  written to " << a.out << "\n";
  if (!a.plot.empty()) h << "  plot: " << a.plot << "\n";
  Emit(j, h.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddTrackCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<TrackArgs>();
  CLI::App* cmd = app.add_subcommand(
      "track",
      "Online calibration over a recording in time order: each frame's error by the calibration known "
      "before it (prequential), then the update; drift, steps and the alarm of the predicted error.");
  cmd->add_option("DATASET_DIR", args->datasets, "Dataset folders of one recording (merged by time_s)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--scale", args->scale, "rigid or per-axis (with signs: a mirrored scanner)")
      ->check(CLI::IsMember({"rigid", "per-axis"}))
      ->capture_default_str();
  cmd->add_option("--distortion", args->distortion, "Fan model FILE (default: each dataset's oct.distortion)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--threads", args->threads, "Frames detected in parallel")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  AddDetectorOptions(cmd, "--detector", &args->detector, &args->method, &args->insertion_direction);
  args->diameter = cmd->get_option("--needle-diameter");
  cmd->add_option("--alarm-threshold-mm", args->tracker.alarm_threshold_mm,
                  "Alarm when the predicted error at the working point exceeds this (mm)")
      ->check(CLI::Range(1e-6, 0.999))
      ->capture_default_str();
  cmd->add_option("--working-point", args->working_point,
                  "X Y Z: where the error is predicted (OCT mm; default "
                  "the first pairs' centroid)")
      ->expected(3);
  cmd->add_option("--start-pairs", args->tracker.start_pairs, "Pairs of the first (batch) calibration")
      ->check(CLI::Range(6, 1000))
      ->capture_default_str();
  cmd->add_option("--noise", args->noise_file, "Start from this noise model (a track result's \"noise\")")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--no-learning", args->no_learning, "Keep the noise model fixed (no maximum likelihood on the past)");
  cmd->add_option("--plot", args->plot, "Write a PNG of the error, the predicted error and the drift over time");
  cmd->add_option("--out", args->out, "Write the result JSON here");
  OnRun(cmd, &args->json, exit_code, [args] { return Run(*args); });
}

}  // namespace octcal::cli
