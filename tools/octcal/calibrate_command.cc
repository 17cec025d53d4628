// octcal calibrate: the hand-eye transform from a recorded (or simulated) calibration run.
// octcal evaluate: the error of an existing calibration on other frames (held-out validation).

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <memory>
#include <numeric>
#include <sstream>
#include <thread>

#include <condition_variable>
#include <mutex>

#include "common/io/input_error.h"
#include "octcalPubSubTypes.h"
#include "services/dds/conversions.h"
#include "services/dds/sample_checks.h"
#include "services/dds/service_main.h"
#include "services/options/detector_options.h"
#include "tools/octcal/cli_common.h"
#include "tools/octcal/dataset_detection.h"

namespace octcal::cli {
namespace {

nlohmann::json MatrixJson(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

// ITK/3D Slicer transform file: an AffineTransform whose matrix maps OCT mm to robot mm.
void WriteTfm(const Eigen::Matrix4d& M, const std::string& file) {
  std::ofstream out(file);
  out << std::setprecision(17) << "#Insight Transform File V1.0\n#Transform 0\n"
      << "Transform: AffineTransform_double_3_3\nParameters:";
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out << ' ' << M(r, c);
  for (int r = 0; r < 3; ++r) out << ' ' << M(r, 3);
  out << "\nFixedParameters: 0 0 0\n";
  if (!out) throw std::runtime_error(file + ": cannot write");
}

struct DetectionArgs {
  std::string dataset;
  std::string distortion;
  std::string method = "axis";
  std::string insertion_direction;
  std::string frames;
  NeedleDetectorOptions options;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool json = false;
  CLI::Option* diameter = nullptr;
  CLI::Option* detector_flag = nullptr;
  CLI::Option* end_window_flag = nullptr;
};

void AddDetectionArgs(CLI::App* cmd, DetectionArgs* a) {
  cmd->add_option("--distortion", a->distortion, "Fan model FILE (default: the dataset's oct.distortion)")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--ball", a->options.ball, "Use the reference ball's centre instead of the needle tip");
  cmd->add_option("--frames", a->frames, "Frames A:B (inclusive; default all)");
  cmd->add_option("--threads", a->threads, "Frames detected in parallel")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cli::AddDetectorOptions(cmd, "--detector", &a->options, &a->method, &a->insertion_direction);
  a->diameter = cmd->get_option("--needle-diameter");
  a->detector_flag = cmd->get_option("--detector");
  a->end_window_flag = cmd->get_option("--end-window");
}

struct Detected {
  Dataset dataset;
  std::optional<FanModel> distortion;
  std::vector<FrameDetection> frames;
  double detect_seconds = 0.0;
};

// Detects over the chosen frames. The distortion model: --distortion, else `fallback` (the one
// a calibration was made with), else the dataset's.
Detected DetectAll(DetectionArgs& a, const std::string& label, const std::optional<FanModel>& fallback = std::nullopt) {
  cli::ApplyDetectorOptions(&a.options, a.method, a.insertion_direction);
  Detected d;
  d.dataset = ReadDataset(a.dataset);
  ApplyDatasetHints(d.dataset, a.diameter && a.diameter->count() > 0, &a.options);
  d.distortion = !a.distortion.empty() ? std::optional<FanModel>(ReadFanModel(a.distortion))
                 : fallback            ? fallback
                                       : d.dataset.oct.distortion;
  const auto [first, last] = ParseFrameRange(a.frames, static_cast<int>(d.dataset.frames.size()));
  Progress progress(label, last - first + 1);
  d.frames = DetectFrames(d.dataset, first, last, a.options, d.distortion, a.threads,
                          [&](int done, int) { progress.Update(done); });
  for (const FrameDetection& f : d.frames) d.detect_seconds += f.detection.timings.total_s;
  return d;
}

struct CalibrateArgs : DetectionArgs {
  std::string registration = "robust";
  std::string scale = "rigid";
  std::string tfm;
  std::string out;
  RegistrationOptions registration_options;
  CLI::Option* scale_flag = nullptr;
  // --live
  bool live = false;
  dds::NodeOptions node;
  std::string trajectory = "1";
  bool watch = false;
  double timeout_s = 1800.0;
  double discovery_timeout_s = 30.0;
};

// octcal calibrate --live: starts a calibration run of the running services, shows its
// progress and prints the complete calibration.
int RunLive(const CalibrateArgs& a) {
  dds::BlockStopSignals();  // before the node's threads start; the wait below handles them
  dds::NodeOptions node_options = a.node;
  node_options.name = "octcal calibrate --live";
  dds::Node node(node_options);
  const std::uint32_t run_id = dds::NewRunId();
  std::mutex mutex;
  std::condition_variable cv;
  std::optional<msg::HandEyeCalibration> result;
  std::optional<msg::CalibrationProgress> progress;
  dds::Reader<msg::HandEyeCalibrationPubSubType> calibration_reader(
      node, dds::kCalibration, [&](std::shared_ptr<const msg::HandEyeCalibration> c) {
        // The run's complete calibration (a watch run's tracked estimates are its health's).
        if (c->header().run_id() != run_id || !c->complete() || c->tracked()) return;
        if (std::string why; !dds::IsValidSample(*c, &why)) {
          std::cerr << "octcal calibrate: refused a calibration of run " << run_id << ": " << why << "\n";
          return;
        }
        std::lock_guard<std::mutex> lock(mutex);
        result = *c;
        cv.notify_all();
      });
  // The robot controller's end of the run, when it ended without completing it.
  std::optional<msg::RunStatus> run_end;
  dds::Reader<msg::RunStatusPubSubType> run_reader(node, dds::kRunStatus, [&](std::shared_ptr<const msg::RunStatus> r) {
    if (r->header().run_id() != run_id || r->state() == msg::RUN_STARTED || r->state() == msg::RUN_DONE) return;
    std::lock_guard<std::mutex> lock(mutex);
    run_end = *r;
    cv.notify_all();
  });
  dds::Reader<msg::CalibrationProgressPubSubType> progress_reader(
      node, dds::kProgress, [&](std::shared_ptr<const msg::CalibrationProgress> p) {
        if (p->header().run_id() != run_id) return;
        std::lock_guard<std::mutex> lock(mutex);
        progress = *p;
        cv.notify_all();
      });
  std::optional<msg::CalibrationHealth> health;
  std::size_t health_samples = 0;
  dds::Reader<msg::CalibrationHealthPubSubType> health_reader(node, dds::kHealth,
                                                              [&](std::shared_ptr<const msg::CalibrationHealth> h) {
                                                                if (h->header().run_id() != run_id) return;
                                                                std::lock_guard<std::mutex> lock(mutex);
                                                                health = *h;
                                                                ++health_samples;
                                                                cv.notify_all();
                                                              });
  auto watch_done = [&] {
    return a.watch && progress && progress->pairs_expected() > 0 &&
           progress->observations() >= progress->pairs_expected();
  };
  dds::Writer<msg::CalibrationControlPubSubType> control_writer(node, dds::kControl);
  // The robot controller and the transform estimation read the control.
  if (!control_writer.WaitForReaders(2, std::chrono::milliseconds(static_cast<long>(1000 * a.discovery_timeout_s)))) {
    return Fail(std::to_string(control_writer.matched_readers()) + " of the 2 readers of " +
                    std::string(dds::kControl.name) +
                    " (the robot controller and the transform estimation) matched on DDS domain " +
                    std::to_string(a.node.domain_id) + " within " +
                    std::to_string(static_cast<int>(a.discovery_timeout_s)) + " s (are the services running?)",
                a.json);
  }
  msg::CalibrationControl control;
  control.header(dds::MakeHeader(run_id, 0));
  control.command(a.watch ? msg::CONTROL_WATCH : msg::CONTROL_START);
  control.method(a.registration);
  control.scale_model(a.scale);
  control.trajectory(a.trajectory);
  control_writer.Write(control);

  bool stopped = false;
  dds::RunUntilSignal(
      [&] {
        std::optional<Progress> bar;  // once the run's length is known
        const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.timeout_s);
        std::unique_lock<std::mutex> lock(mutex);
        while (!result && !watch_done() && !stopped && !run_end) {
          if (std::chrono::steady_clock::now() > deadline) return kExitFailure;
          cv.wait_for(lock, std::chrono::milliseconds(100));
          if (progress && progress->pairs_expected() > 0) {
            if (!bar)
              bar.emplace("calibrating (run " + std::to_string(run_id) + ")",
                          static_cast<int>(progress->pairs_expected()));
            bar->Update(static_cast<int>(progress->observations()));
          }
        }
        return kExitOk;
      },
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        stopped = true;
        cv.notify_all();
      });
  if (a.watch && watch_done()) {
    if (!health)
      return Fail("watch run " + std::to_string(run_id) + ": no pair could be checked (" +
                      progress->message().to_string() + ")",
                  a.json);
    nlohmann::json j = dds::ToJson(*health);
    j["status"] = "ok";
    j["run_id"] = run_id;
    j["pairs_checked"] = health_samples;
    std::ostringstream h;
    h << std::fixed << std::setprecision(2) << "calibration health after " << health_samples
      << " checked pairs: running error " << 1000 * health->running_error_mm() << " µm";
    if (health->tracking() != msg::TRACKING_COLLECTING) {
      const auto& rate = health->drift_rate_mm_per_h();
      h << "; tracked calibration: predicted error " << 1000 * health->predicted_error_mm() << " µm, drift "
        << 1000 * Eigen::Vector3d(rate[0], rate[1], rate[2]).norm() << " ± "
        << 1000 * health->drift_rate_sigma_mm_per_h() << " µm/h";
    }
    h << " (threshold " << 1000 * health->threshold_mm() << " µm)" << (health->alarm() ? " — ALARM: " : " — ok: ")
      << health->message().to_string() << "\n";
    Emit(j, h.str(), a.json);
    return kExitOk;
  }
  if (!result) {
    // Tell the robot to stop the run we started.
    control.header(dds::MakeHeader(run_id, 0));
    control.command(msg::CONTROL_STOP);
    control_writer.Write(control);
    control_writer.WaitForAcknowledgments(std::chrono::milliseconds(1000));
    const std::string why =
        stopped   ? "interrupted"
        : run_end ? "the robot controller ended run " + std::to_string(run_id) + " (" +
                        dds::ToJson(*run_end).at("state").get<std::string>() + "): " + run_end->message().to_string()
                  : std::string(a.watch ? "the watch run did not finish" : "no complete calibration") + " within " +
                        std::to_string(static_cast<int>(a.timeout_s)) + " s";
    return Fail(why + (progress ? " (" + std::to_string(progress->observations()) + " of " +
                                      std::to_string(progress->pairs_expected()) +
                                      " moves observed: " + progress->message().to_string() + ")"
                                : std::string(" (no progress from the transform estimation)")),
                a.json);
  }
  nlohmann::json j = dds::ToJson(*result);
  j["status"] = "ok";
  j["run_id"] = run_id;
  const Eigen::Matrix4d M = dds::MatrixOf(*result);
  if (!a.out.empty()) WriteJsonFile(j, a.out);
  if (!a.tfm.empty()) WriteTfm(M, a.tfm);
  std::ostringstream h;
  h << std::fixed << std::setprecision(6) << "hand-eye calibration (" << result->method().to_string() << ", live run "
    << run_id << ") from " << result->frames_used() << " pairs\n  matrix (OCT mm → robot mm) =\n"
    << M << "\n"
    << std::setprecision(2) << "  e_i mean " << 1000 * result->mean_residual_mm() << " µm, leave-one-out mean "
    << 1000 * result->leave_one_out_mean_mm() << " µm, predicted TRE " << 1000 * result->predicted_tre_mm()
    << " µm; rotation ±" << std::setprecision(3) << result->rotation_bound90_deg() << "° (90 %)\n";
  if (!a.out.empty()) h << "  written to " << a.out << "\n";
  Emit(j, h.str(), a.json);
  return kExitOk;
}

double LooRms(const RegistrationSummary& s) {
  double sum = 0.0;
  for (const double e : s.loo_errors_mm) sum += e * e;
  return s.loo_errors_mm.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(s.loo_errors_mm.size()));
}

// The scale model when --scale is not given. A mirrored OCT frame (the affine fit's determinant
// is negative) can only be mapped by the per-axis model, with a sign per axis. Otherwise the
// models are nested, rigid ⊂ similarity ⊂ per-axis; each is fitted and scored by its
// leave-one-out RMS (the error at each frame of the fit made without it: an estimate of the
// held-out error that charges every extra parameter for the noise it fits), and a richer model is
// taken only when it lowers the kept model's figure by more than 10 % (spacings a few per cent off
// raise a rigid fit's errors far more than that; exact spacings leave the three within noise).
// `reason` says what was chosen and why.
RegistrationSummary RegisterChoosingScale(const std::vector<PointPair>& pairs, RegistrationOptions options,
                                          std::string* reason) {
  std::ostringstream why;
  why << std::fixed << std::setprecision(2);
  options.scale = ScaleModel::kRigid;
  RegistrationSummary kept = Register(pairs, options);
  if (kept.status == RegistrationStatus::kMirroredFrame) {
    options.scale = ScaleModel::kPerAxis;
    why << "per-axis (chosen: the OCT frame is mirrored relative to the robot's, which only the per-axis model, a "
           "sign per axis, can map)";
    *reason = why.str();
    return Register(pairs, options);
  }
  if (!kept.ok()) {
    *reason = "rigid (the first candidate; its fit failed, so no other was tried)";
    return kept;
  }
  why << "rigid: leave-one-out RMS " << 1000 * LooRms(kept) << " µm";
  for (const ScaleModel richer : {ScaleModel::kSimilarity, ScaleModel::kPerAxis}) {
    options.scale = richer;
    RegistrationSummary candidate = Register(pairs, options);
    if (!candidate.ok()) {
      why << "; " << ToString(richer) << ": " << candidate.message;
      continue;
    }
    why << "; " << ToString(richer) << ": " << 1000 * LooRms(candidate) << " µm";
    if (LooRms(candidate) < 0.9 * LooRms(kept)) kept = std::move(candidate);
  }
  *reason = ToString(kept.scale_model) + " (chosen from the data — " + why.str() +
            "; a richer model is taken when it lowers the leave-one-out RMS by more than 10 %)";
  return kept;
}

int RunCalibrate(CalibrateArgs& a) {
  if (a.live != a.dataset.empty()) {
    throw InputError(a.live ? "--live calibrates the running services: give no DATASET_DIR"
                            : "give a DATASET_DIR, or --live to calibrate the running services");
  }
  if (a.live) return RunLive(a);
  a.registration_options.method = *Parse(kRegistrationMethodNames, a.registration);
  a.registration_options.scale = *Parse(kScaleModelNames, a.scale);
  // One detector's calibration: its tips paired with the robot, the refusals, the fit.
  struct Attempt {
    Detected d;
    std::vector<PointPair> pairs;
    std::vector<int> frame_of_pair;
    nlohmann::json rejected = nlohmann::json::array();
    std::string scale_reason;
    RegistrationSummary s;
    NeedleDetectorOptions options;
  };
  auto attempt = [&](DetectionArgs& args, const std::string& label) {
    Attempt t;
    t.d = DetectAll(args, label);
    t.options = args.options;
    for (const FrameDetection& f : t.d.frames) {
      if (f.detection.ok()) {
        t.pairs.push_back(f.pair);
        t.frame_of_pair.push_back(f.frame);
      } else {
        t.rejected.push_back({{"frame", f.frame}, {"reason", ToString(f.detection.status)}});
      }
    }
    t.scale_reason = "--scale " + a.scale + " (given)";
    t.s = a.scale_flag->count() > 0 ? Register(t.pairs, a.registration_options)
                                    : RegisterChoosingScale(t.pairs, a.registration_options, &t.scale_reason);
    return t;
  };
  Attempt chosen = attempt(a, "detecting");
  std::string detector_reason = "--detector " + a.method + " (given)";
  // No --detector: the `axis` detector (the default; its footprint model is a bevelled tube seen
  // from above) and the `end` detector (no image model) both run, and the one whose calibration
  // predicts its own frames better — the lower leave-one-out RMS — is kept, provided it keeps at
  // least half as many frames as the other (a detector that refuses the hard frames would
  // otherwise look steadiest).
  if (a.detector_flag->count() == 0 && !a.options.ball) {
    DetectionArgs other_args = a;
    other_args.method = a.method == "end" ? "axis" : "end";
    Attempt other = attempt(other_args, "detecting (" + other_args.method + ")");
    std::ostringstream why;
    why << std::fixed << std::setprecision(2);
    auto describe = [&](const std::string& name, const Attempt& t) {
      why << name << ": ";
      if (t.s.ok())
        why << "leave-one-out RMS " << 1000 * LooRms(t.s) << " µm over " << t.s.loo_errors_mm.size() << " frames";
      else
        why << "no calibration (" << t.s.message << ")";
    };
    describe(a.method, chosen);
    why << "; ";
    describe(other_args.method, other);
    const bool other_better =
        other.s.ok() && (!chosen.s.ok() || (LooRms(other.s) < LooRms(chosen.s) &&
                                            2 * other.s.loo_errors_mm.size() >= chosen.s.loo_errors_mm.size()));
    const std::string name = other_better ? other_args.method : a.method;
    if (other_better) {
      chosen = std::move(other);
      a.options = chosen.options;
    }
    detector_reason = name + " (chosen from the data — " + why.str() +
                      "; the lower leave-one-out RMS is kept if it keeps at least half the other's frames)";
  }
  const Detected& d = chosen.d;
  const std::vector<PointPair>& pairs = chosen.pairs;
  const std::vector<int>& frame_of_pair = chosen.frame_of_pair;
  const nlohmann::json& rejected = chosen.rejected;
  const std::string& scale_reason = chosen.scale_reason;
  const RegistrationSummary& s = chosen.s;
  nlohmann::json j{{"method", ToString(s.method)},
                   {"choice_reason", "detector: " + detector_reason + "; scale model: " + scale_reason},
                   {"scale_choice", scale_reason},
                   {"detector_choice", detector_reason},
                   {"scale_model", ToString(s.scale_model)},
                   {"target", a.options.ball ? "ball" : "needle tip"},
                   {"detector", ToString(a.options.method)},
                   {"end_window_mm", a.options.end_window_mm},
                   {"dataset", a.dataset},
                   {"distortion", d.distortion ? ToJson(*d.distortion) : nlohmann::json(nullptr)},
                   {"frames_detected", pairs.size()},
                   {"rejected_frames", rejected}};
  if (!s.ok()) return Fail("calibration failed: " + s.message, a.json, j);
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (!s.inlier[k]) j["rejected_frames"].push_back({{"frame", frame_of_pair[k]}, {"reason", "outlier"}});
  }
  std::vector<int> used_frames;
  for (std::size_t k = 0; k < pairs.size(); ++k) {
    if (s.inlier[k]) used_frames.push_back(frame_of_pair[k]);
  }
  const Eigen::Quaterniond q(s.R);
  j["status"] = "ok";
  j["matrix"] = MatrixJson(s.Matrix());
  j["rotation"] = MatrixJson(s.R);
  j["scale"] = ToJson(s.scale);
  j["quaternion_wxyz"] = {q.w(), q.x(), q.y(), q.z()};
  j["translation_mm"] = ToJson(s.T);
  if (s.tool_offset_mm) j["tool_offset_mm"] = ToJson(*s.tool_offset_mm);
  j["residuals_mm"] = s.residuals_mm;
  j["frames_used"] = used_frames.size();
  j["used_frames"] = used_frames;
  j["residual_stats_mm"] = StatsJson(Summarise(s.residuals_mm));
  j["leave_one_out_mm"] = s.loo_errors_mm;
  j["leave_one_out_stats_mm"] = StatsJson(Summarise(s.loo_errors_mm));
  j["fle_rms_mm"] = s.fle_rms_mm;
  j["predicted_tre_mm"] = s.predicted_tre_mm;
  j["tre_distance_mm"] = a.registration_options.tre_distance_mm;
  j["rotation_stderr_deg"] = s.rotation_stderr_deg;
  j["rotation_bound90_deg"] = s.rotation_bound90_deg;
  j["detection_seconds_per_frame"] = d.detect_seconds / std::max<std::size_t>(1, d.frames.size());
  if (!a.out.empty()) WriteJsonFile(j, a.out);
  if (!a.tfm.empty()) WriteTfm(s.Matrix(), a.tfm);

  const Stats e = Summarise(s.residuals_mm), loo = Summarise(s.loo_errors_mm);
  std::ostringstream h;
  h << std::fixed << std::setprecision(6) << "hand-eye calibration (" << ToString(s.method) << ", "
    << ToString(s.scale_model) << ") from " << used_frames.size() << " of " << d.frames.size() << " frames\n"
    << "  detector: " << detector_reason << "\n"
    << "  scale model: " << scale_reason << "\n"
    << "  R =\n"
    << s.R << "\n  T = " << s.T.transpose() << " mm\n  q (w x y z) = " << q.w() << ' ' << q.x() << ' ' << q.y() << ' '
    << q.z() << "\n";
  if (s.scale_model != ScaleModel::kRigid) h << "  scale = " << s.scale.transpose() << "\n";
  if (s.tool_offset_mm) h << "  tool offset = " << s.tool_offset_mm->transpose() << " mm\n";
  h << std::setprecision(2) << "  e_i: mean " << 1000 * e.mean << " µm, median " << 1000 * e.median << " µm, max "
    << 1000 * e.max << " µm\n  leave-one-out: mean " << 1000 * loo.mean << " µm, max " << 1000 * loo.max
    << " µm\n  predicted TRE " << 1000 * s.predicted_tre_mm << " µm at " << a.registration_options.tre_distance_mm
    << " mm from the points; rotation ±" << std::setprecision(3) << s.rotation_bound90_deg << "° (90 %)\n";
  h << "  frames rejected: " << j["rejected_frames"].size();
  for (const auto& r : j["rejected_frames"])
    h << "\n    frame " << r["frame"] << ": " << r["reason"].get<std::string>();
  h << "\n";
  if (!a.out.empty()) h << "  written to " << a.out << "\n";
  Emit(j, h.str(), a.json);
  return kExitOk;
}

struct EvaluateArgs : DetectionArgs {
  std::string calibration;
};

int RunEvaluate(EvaluateArgs& a) {
  const nlohmann::json c = ReadJsonFile(a.calibration);
  if (!c.contains("matrix") || !c["matrix"].is_array() || c["matrix"].size() != 4) {
    throw InputError(a.calibration + ": no 4×4 \"matrix\" (is this an octcal calibrate result?)");
  }
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int col = 0; col < 4; ++col) M(r, col) = c["matrix"].at(r).at(col).get<double>();
  std::optional<Eigen::Vector3d> offset;
  if (c.contains("tool_offset_mm")) {
    const auto& o = c["tool_offset_mm"];
    offset = Eigen::Vector3d(o.at(0).get<double>(), o.at(1).get<double>(), o.at(2).get<double>());
  }
  // Detect as the calibration did, unless told otherwise.
  if (c.value("target", "") == "ball") a.options.ball = true;
  if (a.detector_flag->count() == 0 && c.contains("detector")) a.method = c["detector"].get<std::string>();
  if (a.end_window_flag->count() == 0 && c.contains("end_window_mm")) {
    a.options.end_window_mm = c["end_window_mm"].get<double>();
  }
  std::optional<FanModel> calibration_distortion;
  if (a.distortion.empty() && c.contains("distortion") && c["distortion"].is_object()) {
    calibration_distortion = FanModelFromJson(c["distortion"], a.calibration + ": distortion");
  }
  const Detected d = DetectAll(a, "detecting", calibration_distortion);
  if (d.dataset.HasPoses() != offset.has_value()) {
    throw InputError(a.calibration + ": its frames " + (offset ? "had" : "had no") +
                     " full poses, but this dataset's " + (offset ? "have none" : "have them"));
  }
  std::vector<double> errors;
  nlohmann::json frames = nlohmann::json::array(), failed = nlohmann::json::array();
  for (const FrameDetection& f : d.frames) {
    if (!f.detection.ok()) {
      failed.push_back({{"frame", f.frame}, {"reason", ToString(f.detection.status)}});
      continue;
    }
    const Eigen::Vector3d tip_R =
        f.pair.R_flange ? Eigen::Vector3d(*f.pair.R_flange * *offset + f.pair.p_R) : f.pair.p_R;
    const Eigen::Vector3d predicted = M.topLeftCorner<3, 3>() * f.pair.p_O + M.topRightCorner<3, 1>();
    errors.push_back((tip_R - predicted).norm());
    frames.push_back(f.frame);
  }
  if (errors.empty()) return Fail("no frame of " + a.dataset + " gave a tip", a.json, {{"failed_frames", failed}});
  const Stats s = Summarise(errors);
  // Outlying frames: beyond Tukey's far-out fence of the held-out errors, Q3 + 3·IQR (for normal
  // errors one frame in ~1.7 million) — a tip the detector accepted that the calibration does not
  // predict: a wrong tip, or a setup that moved. Reported apart, not hidden.
  std::vector<double> sorted = errors;
  std::sort(sorted.begin(), sorted.end());
  auto quantile = [&](double q) { return sorted[static_cast<std::size_t>(std::lround(q * (sorted.size() - 1)))]; };
  const double fence_mm = quantile(0.75) + 3.0 * (quantile(0.75) - quantile(0.25));
  nlohmann::json outlying = nlohmann::json::array();
  for (std::size_t k = 0; k < errors.size(); ++k) {
    if (errors[k] > fence_mm) outlying.push_back({{"frame", frames[k]}, {"error_mm", errors[k]}});
  }
  nlohmann::json j{{"status", "ok"},
                   {"calibration", a.calibration},
                   {"dataset", a.dataset},
                   {"errors_mm", errors},
                   {"frames", frames},
                   {"failed_frames", failed},
                   {"refused_frames", failed},
                   {"error_stats_mm", StatsJson(s)},
                   {"outlier_fence_mm", fence_mm},
                   {"outlier_frames", outlying}};
  std::ostringstream h;
  h << std::fixed << std::setprecision(2) << "held-out error of " << a.calibration << " on " << errors.size()
    << " frames (" << failed.size() << " without a tip): mean " << 1000 * s.mean << " µm, median " << 1000 * s.median
    << " µm, p95 " << 1000 * quantile(0.95) << " µm, max " << 1000 * s.max << " µm\n";
  for (const auto& f : failed) h << "  refused: frame " << f["frame"] << ": " << f["reason"].get<std::string>() << "\n";
  h << "  outlying (error above Q3 + 3·IQR = " << 1000 * fence_mm << " µm): " << outlying.size() << "\n";
  for (const auto& o : outlying)
    h << "    frame " << o["frame"] << ": " << 1000 * o["error_mm"].get<double>() << " µm\n";
  Emit(j, h.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddCalibrateCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* cmd =
      app.add_subcommand("calibrate",
                         "Detect the tip in every frame of a dataset, pair it with the robot's position and estimate "
                         "the robot←OCT transform with its uncertainty.");
  cmd->add_option("DATASET_DIR", args->dataset, "Dataset folder (docs/design.md §3)")->check(CLI::ExistingDirectory);
  cmd->add_option("--method", args->registration, "svdt, qt, qkt (the paper's) or robust (RANSAC + IRLS)")
      ->check(CLI::IsMember(octcal::Names(octcal::kRegistrationMethodNames)))
      ->capture_default_str();
  args->scale_flag = cmd->add_option("--scale", args->scale,
                                     "rigid, similarity or per-axis (OCT spacings not exactly known); default: chosen "
                                     "from the data (a mirrored frame takes per-axis; else the simplest model whose "
                                     "leave-one-out RMS a richer one does not beat by 10 %)")
                         ->check(CLI::IsMember(octcal::Names(octcal::kScaleModelNames)));
  AddDetectionArgs(cmd, args.get());
  cmd->add_option("--tre-distance", args->registration_options.tre_distance_mm,
                  "Distance from the points' centroid at which TRE is predicted (mm)")
      ->capture_default_str();
  cmd->add_option("--out", args->out, "Write the result JSON here");
  cmd->add_option("--tfm", args->tfm, "Write an ITK/3D Slicer transform file (OCT mm → robot mm)");
  cmd->add_flag("--live", args->live,
                "Calibrate the running services over DDS (start a run, show progress, print the result)");
  AddDdsOptions(cmd, &args->node);
  cmd->add_option("--trajectory", args->trajectory, "--live: the robot's trajectory (1, 2, random, custom, dataset)")
      ->check(CLI::IsMember({"1", "2", "random", "custom", "dataset"}))
      ->capture_default_str();
  cmd->add_flag("--watch", args->watch, "--live: move again and check the calibration (prints its health)");
  cmd->add_option("--timeout", args->timeout_s, "--live: seconds to wait for the complete calibration")
      ->capture_default_str();
  cmd->add_option("--discovery-timeout", args->discovery_timeout_s, "--live: seconds to wait for the services")
      ->capture_default_str();
  OnRun(cmd, &args->json, exit_code, [args] { return RunCalibrate(*args); });
}

void AddEvaluateCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<EvaluateArgs>();
  CLI::App* cmd = app.add_subcommand("evaluate", "The error of an existing calibration on a dataset's frames.");
  cmd->add_option("CALIBRATION", args->calibration, "A calibrate result (JSON)")->required()->check(CLI::ExistingFile);
  cmd->add_option("DATASET_DIR", args->dataset, "Dataset folder")->required()->check(CLI::ExistingDirectory);
  AddDetectionArgs(cmd, args.get());
  OnRun(cmd, &args->json, exit_code, [args] { return RunEvaluate(*args); });
}

}  // namespace octcal::cli
