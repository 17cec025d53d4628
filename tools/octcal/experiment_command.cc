// octcal experiment: the paper's experiments (§IV–V) on the simulated world, in one command —
// trajectories #1 and #2 × SVDT / QT / QKT / robust × needle / ball, the noise test, the
// detection time, and the honesty of the predicted uncertainty over many seeds. Writes
// experiment.json (everything, for tools/plot_experiment.py) and report.md (the tables beside
// the paper's figures).
//
// This is an evaluation harness: it builds the simulated world and, unlike every estimator,
// reads its truth — to score the estimates, never to make them.

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <memory>
#include <numeric>
#include <sstream>
#include <thread>

#include "common/io/dataset.h"
#include "common/parallel/parallel_for.h"
#include "common/registration/registration.h"
#include "common/simulation/simulated_world.h"
#include "tools/octcal/cli_common.h"
#include "tools/octcal/experiment_sweep.h"

namespace octcal::cli {
namespace {

struct ExperimentArgs {
  std::string out = "out/experiment";
  std::string size = "small";
  std::uint64_t seed = 1;
  int threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  double noise_step = 4.0;
  double noise_max = 40.0;
  int uncertainty_seeds = 20;
  int held_out_frames = 20;
  double held_out_cube_mm = 1.6;
  std::string part = "paper";
  SweepArgs sweep;
  bool json = false;
};

// One simulated calibration run, detected.
struct DetectedRun {
  std::vector<PointPair> pairs;
  std::vector<Eigen::Vector3d> truth_O;  // the detected target's true position, per pair
  int failed = 0;
  std::map<std::string, int> refusals;  // status → frames
  double detect_s = 0.0;                // total detection time
  Eigen::Matrix4d M_true;               // the calibration a perfect method would find (OCT → reported robot)
};

DetectedRun Detect(const SimulatedWorldOptions& world_options, const std::vector<Eigen::Vector3d>& trajectory,
                   bool ball, int threads) {
  const SimulatedWorld world(world_options);
  NeedleDetectorOptions o;
  o.ball = ball;
  struct Frame {
    DetectionStatus status = DetectionStatus::kNoNeedle;  // the detection's
    PointPair pair;
    Eigen::Vector3d truth_O;
    Eigen::Vector3d target_from_tip_O = Eigen::Vector3d::Zero();
    double seconds = 0.0;
  };
  std::vector<Frame> frames(trajectory.size());
  std::vector<NeedleDetector> detectors;
  for (int t = 0; t < std::max(1, threads); ++t) detectors.emplace_back(o);
  ParallelForWithWorker(static_cast<int>(frames.size()), threads, [&](int index, int worker) {
    const auto f = static_cast<std::size_t>(index);
    const SimulatedFrame s = world.Acquire(trajectory[f], index);
    const NeedleDetection d =
        detectors[static_cast<std::size_t>(worker)].Detect(s.volume, world_options.distortion);  // a calibrated OCT
    frames[f].status = d.status;
    frames[f].seconds = d.timings.total_s;
    frames[f].pair = {d.tip_mm, s.reported_position_mm, std::nullopt};
    frames[f].truth_O = ball ? *s.truth.p_Ball_O : s.truth.p_Tip_O;
    frames[f].target_from_tip_O = frames[f].truth_O - s.truth.p_Tip_O;
  });
  DetectedRun run;
  for (const Frame& f : frames) {
    run.detect_s += f.seconds;
    if (f.status != DetectionStatus::kOk) {
      ++run.failed;
      ++run.refusals[ToString(f.status)];
      continue;
    }
    run.pairs.push_back(f.pair);
    run.truth_O.push_back(f.truth_O);
  }
  // The robot reports a point tool_offset from the tip: p_reported = X_RO · p_tip − o; the ball's
  // centre sits a constant δ from the tip (pure translations), so p_reported = X_RO · (p_ball − δ) − o.
  run.M_true = world.X_RO().matrix();
  run.M_true.topRightCorner<3, 1>() -=
      world.tool_offset_mm() + world.X_RO().linear() * frames.front().target_from_tip_O;
  return run;
}

struct Score {
  RegistrationSummary summary;
  double mean_um = 0, median_um = 0, max_um = 0;
  double rotation_error_deg = 0;
  double truth_error_um = 0;  // mean |M p − M_true p| over the true target positions
};

Score Evaluate(const DetectedRun& run, RegistrationMethod method) {
  RegistrationOptions o;
  o.method = method;
  Score s;
  s.summary = Register(run.pairs, o);
  if (!s.summary.ok()) return s;
  const Stats e = Summarise(s.summary.residuals_mm);
  s.mean_um = 1000 * e.mean;
  s.median_um = 1000 * e.median;
  s.max_um = 1000 * e.max;
  const Eigen::AngleAxisd delta(s.summary.R * run.M_true.topLeftCorner<3, 3>().transpose());
  s.rotation_error_deg = delta.angle() * 180.0 / M_PI;
  const Eigen::Matrix4d M = s.summary.Matrix();
  double sum = 0.0;
  for (const Eigen::Vector3d& p : run.truth_O) sum += ((M - run.M_true) * p.homogeneous()).head<3>().norm();
  s.truth_error_um = 1000 * sum / static_cast<double>(run.truth_O.size());
  return s;
}

nlohmann::json ScoreJson(const Score& s) {
  if (!s.summary.ok()) return {{"status", s.summary.message}};
  return {{"status", "ok"},
          {"residuals_mm", s.summary.residuals_mm},
          {"mean_um", s.mean_um},
          {"median_um", s.median_um},
          {"max_um", s.max_um},
          {"rotation_error_deg", s.rotation_error_deg},
          {"rotation_bound90_deg", s.summary.rotation_bound90_deg},
          {"truth_error_um", s.truth_error_um},
          {"predicted_tre_um", 1000 * s.summary.predicted_tre_mm}};
}

int RunExperiment(const ExperimentArgs& a) {
  std::filesystem::create_directories(a.out);
  SimulatedWorldOptions base;
  base.geometry = PaperGeometry(*Parse(kVolumeSizeNames, a.size));
  base.seed = a.seed;
  base.realism.threads = 1;  // frames run in parallel instead
  const std::vector<RegistrationMethod> methods{RegistrationMethod::kSvdt, RegistrationMethod::kQt,
                                                RegistrationMethod::kQkt, RegistrationMethod::kRobust};
  nlohmann::json j{{"status", "ok"}, {"size", a.size}, {"seed", a.seed}, {"trajectories", nlohmann::json::object()}};
  std::ostringstream report;
  report << std::fixed << std::setprecision(2);
  report << "# octcal experiment — the paper's §IV–V on the simulated world\n\n"
         << "Volumes: " << a.size << " (" << base.geometry.nx << " × " << base.geometry.ny << " × " << base.geometry.nz
         << "), seed " << a.seed
         << ". Every number below was measured by this run; the paper's are in the last column.\n\n"
         << "## e_i per point (paper Fig. 10)\n\n"
         << "| trajectory | target | method | mean e_i µm | median | max | rotation error ° (90 % bound) | error vs "
            "truth µm | paper mean e_i |\n"
         << "|---|---|---|---|---|---|---|---|---|\n";
  std::ostringstream timing;
  Progress progress("experiment",
                    5 + 2 * static_cast<int>(std::floor(a.noise_max / a.noise_step + 1e-9) + 1) + a.uncertainty_seeds);
  int step = 0;
  RegistrationSummary needle_1;  // the default method's calibration on trajectory #1, for held-out
  for (const std::string traj : {"1", "2"}) {
    const std::vector<Eigen::Vector3d> trajectory = traj == "1" ? PaperTrajectory1() : PaperTrajectory2();
    for (const bool ball : {false, true}) {
      SimulatedWorldOptions w = base;
      w.ball = ball;
      const DetectedRun run = Detect(w, trajectory, ball, a.threads);
      progress.Update(++step);
      const std::string target = ball ? "ball" : "needle";
      nlohmann::json& t = j["trajectories"][traj][target];
      t["frames"] = trajectory.size();
      t["failed"] = run.failed;
      t["detection_s_per_frame"] = run.detect_s / static_cast<double>(trajectory.size());
      t["robot_mm"] = nlohmann::json::array();
      for (const PointPair& p : run.pairs) t["robot_mm"].push_back(ToJson(p.p_R));
      for (RegistrationMethod m : methods) {
        const Score s = Evaluate(run, m);
        t["methods"][ToString(m)] = ScoreJson(s);
        if (traj == "1" && !ball && m == RegistrationOptions{}.method) needle_1 = s.summary;
        if (s.summary.ok() && m == RegistrationMethod::kQkt) {
          t["oct_in_robot_mm"] = nlohmann::json::array();
          for (const PointPair& p : run.pairs) t["oct_in_robot_mm"].push_back(ToJson(s.summary.Apply(p.p_O)));
        }
        report << "| #" << traj << " | " << target << " | " << ToString(m) << " | ";
        if (s.summary.ok()) {
          report << s.mean_um << " | " << s.median_um << " | " << s.max_um << " | " << std::setprecision(3)
                 << s.rotation_error_deg << " (" << s.summary.rotation_bound90_deg << ")" << std::setprecision(2)
                 << " | " << s.truth_error_um << " | " << (ball ? "7.0" : "9.2") << " |\n";
        } else {
          report << s.summary.message << " | | | | | |\n";
        }
      }
      timing << "| #" << traj << " | " << target << " | " << run.detect_s / static_cast<double>(trajectory.size())
             << " | " << run.failed << " of " << trajectory.size() << " | " << (ball ? "1.5" : "0.6") << " |\n";
    }
  }
  report << "\n![e_i box plots](fig10_boxplots.png)\n\n![trajectories](fig8_9_trajectories.png)\n\n"
         << "## Detection time per volume (one core per volume, " << a.threads << " volumes in parallel)\n\n"
         << "| trajectory | target | s per volume | refused | paper s |\n|---|---|---|---|---|\n"
         << timing.str();

  // Held-out: the trajectory-#1 calibration on random positions spread over a cube, far beyond
  // the 0.2 mm the calibration saw (its rotation error grows with the distance).
  {
    const SimulatedWorld world(base);
    const DetectedRun held =
        Detect(base, world.RandomTrajectory(a.held_out_frames, a.held_out_cube_mm), false, a.threads);
    progress.Update(++step);
    std::vector<double> errors_mm;
    if (needle_1.ok()) {
      for (const PointPair& p : held.pairs) errors_mm.push_back((p.p_R - needle_1.Apply(p.p_O)).norm());
    }
    const Stats e = Summarise(errors_mm);
    j["held_out"] = {{"frames", a.held_out_frames}, {"cube_mm", a.held_out_cube_mm}, {"failed", held.failed},
                     {"refusals", held.refusals},   {"errors_mm", errors_mm},        {"median_um", 1000 * e.median}};
    std::string refusals;
    for (const auto& [status, count] : held.refusals)
      refusals += (refusals.empty() ? "" : ", ") + std::to_string(count) + " " + status;
    report << "\n## Held out: trajectory #1's calibration (needle, " << ToString(RegistrationOptions{}.method)
           << ") on " << a.held_out_frames << " random positions in a " << a.held_out_cube_mm << " mm cube\n\n";
    if (errors_mm.empty()) {
      report << "No error: " << (needle_1.ok() ? "no tip was found" : "trajectory #1 did not calibrate") << ".\n";
    } else {
      report << "Error |p_robot − X p_oct| over " << errors_mm.size() << " positions ("
             << (refusals.empty() ? std::string("none refused") : "refused: " + refusals) << "): median "
             << 1000 * e.median << " µm, mean " << 1000 * e.mean << ", max " << 1000 * e.max
             << " (target median ≤ 8 µm).\n";
    }
  }

  // Noise test (paper Fig. 11): zero-mean Gaussian noise on every B-scan, QKT on trajectory #1.
  report << "\n## Noise test: QKT on trajectory #1 (paper Fig. 11)\n\n"
         << "| σ (grey levels) | needle mean e_i µm | ball mean e_i µm | needle refused | ball refused "
            "|\n|---|---|---|---|---|\n";
  j["noise"] = nlohmann::json::array();
  double needle_at_0 = 0.0, needle_at_max = 0.0;
  for (double sigma = 0.0; sigma <= a.noise_max + 1e-9; sigma += a.noise_step) {
    nlohmann::json row{{"sigma", sigma}};
    report << "| " << std::setprecision(0) << sigma << std::setprecision(2);
    for (const bool ball : {false, true}) {
      SimulatedWorldOptions w = base;
      w.ball = ball;
      w.realism.added_noise_sigma = sigma;
      const DetectedRun run = Detect(w, PaperTrajectory1(), ball, a.threads);
      progress.Update(++step);
      const Score s = Evaluate(run, RegistrationMethod::kQkt);
      const std::string target = ball ? "ball" : "needle";
      row[target + "_mean_um"] = s.summary.ok() ? nlohmann::json(s.mean_um) : nlohmann::json(nullptr);
      row[target + "_failed"] = run.failed;
      report << " | " << (s.summary.ok() ? std::to_string(s.mean_um).substr(0, 5) : s.summary.message);
      if (!ball && sigma == 0.0) needle_at_0 = s.mean_um;
      if (!ball) needle_at_max = s.mean_um;
    }
    report << " | " << row["needle_failed"] << " | " << row["ball_failed"] << " |\n";
    j["noise"].push_back(row);
  }
  j["noise_ratio_needle"] = needle_at_0 > 0 ? needle_at_max / needle_at_0 : 0.0;
  report << "\nNeedle error at σ = " << a.noise_max << " ÷ at σ = 0: " << j["noise_ratio_needle"].get<double>()
         << " (target ≤ 1.5; the paper's needle error was stable only up to σ = 24, its ball's up to 36).\n\n"
         << "![noise test](fig11_noise.png)\n";

  // Uncertainty: does the predicted 90 % rotation bound hold 90 % of the time?
  if (a.uncertainty_seeds > 0) {
    report << "\n## Is the predicted uncertainty honest? Trajectory #1, needle, robust, " << a.uncertainty_seeds
           << " seeds\n\n| seed | rotation error ° | predicted 90 % bound ° | inside | error vs truth µm | predicted "
              "TRE µm |\n"
           << "|---|---|---|---|---|---|\n";
    int inside = 0, solved = 0;
    j["uncertainty"] = nlohmann::json::array();
    for (int k = 0; k < a.uncertainty_seeds; ++k) {
      SimulatedWorldOptions w = base;
      w.seed = a.seed * 1000 + static_cast<std::uint64_t>(k) + 1;
      const Score s = Evaluate(Detect(w, PaperTrajectory1(), false, a.threads), RegistrationMethod::kRobust);
      progress.Update(++step);
      if (!s.summary.ok()) continue;
      ++solved;
      const bool in = s.rotation_error_deg <= s.summary.rotation_bound90_deg;
      inside += in ? 1 : 0;
      j["uncertainty"].push_back({{"seed", w.seed},
                                  {"rotation_error_deg", s.rotation_error_deg},
                                  {"rotation_bound90_deg", s.summary.rotation_bound90_deg},
                                  {"inside", in},
                                  {"truth_error_um", s.truth_error_um},
                                  {"predicted_tre_um", 1000 * s.summary.predicted_tre_mm}});
      report << "| " << w.seed << " | " << std::setprecision(3) << s.rotation_error_deg << " | "
             << s.summary.rotation_bound90_deg << std::setprecision(2) << " | " << (in ? "yes" : "no") << " | "
             << s.truth_error_um << " | " << 1000 * s.summary.predicted_tre_mm << " |\n";
    }
    j["uncertainty_coverage"] = solved > 0 ? static_cast<double>(inside) / solved : 0.0;
    report << "\nInside the predicted 90 % bound: " << inside << " of " << solved
           << ". The bound scales with 1 / the trajectory's extent (trajectory #1 spans 0.2 mm).\n";
  }
  WriteJsonFile(j, std::filesystem::path(a.out) / "experiment.json");
  {
    std::ofstream r(std::filesystem::path(a.out) / "report.md");
    r << report.str();
    if (!r) throw std::runtime_error(a.out + "/report.md: cannot write");
  }
  std::ostringstream h;
  h << "experiment written to " << a.out << "/experiment.json and " << a.out
    << "/report.md (figures: /usr/bin/python3 tools/plot_experiment.py " << a.out << ")\n";
  Emit({{"status", "ok"},
        {"out", a.out},
        {"noise_ratio_needle", j["noise_ratio_needle"]},
        {"held_out_median_um", j["held_out"]["median_um"]},
        {"uncertainty_coverage", j.value("uncertainty_coverage", 0.0)}},
       h.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddExperimentCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ExperimentArgs>();
  CLI::App* cmd =
      app.add_subcommand("experiment",
                         "Reproduce the paper's experiments (§IV–V) on the simulated world: e_i per method and "
                         "trajectory, needle and ball, the noise test, detection time, uncertainty over seeds.");
  cmd->add_option("--out", args->out, "Output folder (experiment.json, report.md)")->capture_default_str();
  cmd->add_option("--size", args->size, "Volumes: full, small or tiny")
      ->check(CLI::IsMember(Names(kVolumeSizeNames)))
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of the simulated world")->capture_default_str();
  cmd->add_option("--threads", args->threads, "Volumes simulated and detected in parallel")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--noise-step", args->noise_step, "Noise test: σ step (grey levels)")
      ->check(CLI::Range(0.5, 255.0))
      ->capture_default_str();
  cmd->add_option("--noise-max", args->noise_max, "Noise test: largest σ")
      ->check(CLI::Range(0.0, 255.0))
      ->capture_default_str();
  cmd->add_option("--held-out-frames", args->held_out_frames,
                  "Random positions the trajectory-#1 calibration is tested on")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  cmd->add_option("--held-out-cube", args->held_out_cube_mm, "Side of their cube (mm)")
      ->check(CLI::Range(0.01, 3.0))
      ->capture_default_str();
  cmd->add_option("--uncertainty-seeds", args->uncertainty_seeds, "Seeds for the uncertainty table (0: skip)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  cmd->add_option("--part", args->part,
                  "paper: the paper's experiments (above); sweep: the variety sweep (bevel roll × bevel "
                  "angle × seed × σ × detector, resumable, OUT/sweep/sweep.md; --sweep-* options)")
      ->check(CLI::IsMember({"paper", "sweep"}))
      ->capture_default_str();
  AddSweepOptions(cmd, &args->sweep);
  OnRun(cmd, &args->json, exit_code, [args] {
    return args->part == "sweep" ? RunSweep(args->sweep, args->out, args->threads, args->json) : RunExperiment(*args);
  });
}

}  // namespace octcal::cli
