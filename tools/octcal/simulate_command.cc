// octcal simulate: writes a simulated calibration run (or slide volumes) with its hidden truth.

#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>

#include "common/io/dataset.h"
#include "common/io/input_error.h"
#include "common/io/nrrd.h"
#include "common/io/preview.h"
#include "common/simulation/random.h"
#include "common/simulation/scanner_profile.h"
#include "common/simulation/scene_variety.h"
#include "common/simulation/simulate_dataset.h"
#include "common/simulation/simulated_world.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

struct SimulateArgs {
  std::string out_dir;
  std::string scene = "needle";
  std::string trajectory = "1";
  std::string size = "full";
  double noise_sigma = 0.0;
  bool ball = false;
  std::uint64_t seed = 1;
  bool preview = false;
  bool poses = false;
  int frames = 31;
  double cube_mm = 1.0;
  double step_mm = 0.02;
  std::string scanner_distortion;  // FILE; empty = the paper's
  std::string dataset_distortion = "scanner";
  bool no_retina = false;
  double tilt_deg = 1.0;
  int threads = 1;
  // The mount's drift and step (robot frame; rotations about the tip's start position).
  std::vector<double> drift_mm_per_h, drift_deg_per_h, jump_mm, jump_deg;
  double jump_time_s = -1.0;  // < 0: no jump
  double frame_period_s = 15.0;
  bool json = false;
  // Variety (docs/simulation.md).
  std::string scanner = "zeiss";
  std::string needle = "default";
  NeedleVariety fixed;
  std::string distractors = "none";
  bool blooming = false;
};

Eigen::Vector3d VectorOr0(const std::vector<double>& v) {
  return v.empty() ? Eigen::Vector3d::Zero() : Eigen::Vector3d(v[0], v[1], v[2]);
}

// The scene's options from the flags: the scanner profile, then the needle (the profile's, with
// the fields the flags fix, or drawn from the seed), distractors, blooming and the mount's drift.
SimulatedWorldOptions WorldOptions(const SimulateArgs& a) {
  SimulatedWorldOptions o;
  o.realism.added_noise_sigma = a.noise_sigma;
  o.realism.threads = a.threads;
  ApplyScannerProfile(*Parse(kScannerProfileNames, a.scanner), *Parse(kVolumeSizeNames, a.size), &o);
  if (!a.scanner_distortion.empty()) o.distortion = ReadFanModel(a.scanner_distortion);
  o.ball = a.ball;
  if (a.no_retina) o.retina = false;
  o.full_poses = a.poses;
  o.seed = a.seed;
  o.needle = a.needle == "random" ? RandomNeedle(o.needle, a.fixed, a.seed) : FixNeedle(o.needle, a.fixed);
  if (a.distractors == "random") {
    const Distractors d = RandomDistractors(o.geometry, o.retina_model, a.seed, &o.needle);
    o.vessels = d.vessels;
    o.floaters = d.floaters;
    o.vitreous_haze_db = d.vitreous_haze_db;
  }
  if (a.blooming) EnableBlooming(&o.realism);
  o.frame_period_s = a.frame_period_s;
  o.mount_drift.translation_mm_per_h = VectorOr0(a.drift_mm_per_h);
  o.mount_drift.rotation_deg_per_h = VectorOr0(a.drift_deg_per_h);
  o.mount_drift.step_translation_mm = VectorOr0(a.jump_mm);
  o.mount_drift.step_rotation_deg = VectorOr0(a.jump_deg);
  if (a.jump_time_s >= 0.0) o.mount_drift.step_time_s = a.jump_time_s;
  if ((!a.jump_mm.empty() || !a.jump_deg.empty()) && a.jump_time_s < 0.0) {
    throw InputError("--jump-mm / --jump-deg need --jump-time-s (when the mount jumps)");
  }
  if (std::string why; !o.IsValid(&why)) throw InputError("simulated world: " + why);
  return o;
}

nlohmann::json SceneJson(const SimulatedWorldOptions& o, const SimulateArgs& a) {
  const Eigen::Vector3d axis = o.needle.axis_O.normalized();
  return {{"scanner", a.scanner},
          {"needle", a.needle},
          {"diameter_mm", o.needle.diameter_mm},
          {"inner_diameter_mm", o.needle.inner_diameter_mm},
          {"bevel_angle_deg", o.needle.bevel_angle_deg},
          {"bevel_roll_deg", o.needle.bevel_roll_deg},
          {"pitch_deg", std::asin(axis.z()) * 180.0 / M_PI},
          {"yaw_deg", std::atan2(axis.x(), axis.y()) * 180.0 / M_PI},
          {"vessels", o.retina ? o.vessels.size() : 0},
          {"floaters", o.floaters.size()},
          {"vitreous_haze_db", o.vitreous_haze_db ? nlohmann::json(*o.vitreous_haze_db) : nlohmann::json(nullptr)},
          {"blooming", o.realism.saturation_db.has_value()}};
}

int RunSlides(const SimulateArgs& a, const SimulatedWorldOptions& o) {
  // Slide volumes at random tilts up to ±tilt_deg about both lateral axes, for
  // `octcal distortion-calibrate`.
  std::filesystem::create_directories(a.out_dir);
  nlohmann::json truth{{"comment", "Ground truth of simulated slide volumes."},
                       {"distortion", ToJson(o.distortion)},
                       {"slides", nlohmann::json::array()}};
  nlohmann::json files = nlohmann::json::array();
  Progress progress("rendering slides", a.frames);
  for (int f = 0; f < a.frames; ++f) {
    const SlidePlacement placement = RandomSlide(o.geometry, a.seed, f, a.tilt_deg);
    Scene scene;
    scene.slide = placement.slide;
    const Volume v = RenderOctVolume(scene, o.geometry, o.distortion, o.realism, MixSeed(a.seed, 5000 + f));
    char name[32];
    std::snprintf(name, sizeof(name), "slide_%03d.nrrd", f);
    WriteNrrd(v, std::filesystem::path(a.out_dir) / name);
    if (f == 0 && a.preview) WritePreview(v, (std::filesystem::path(a.out_dir) / "preview").string());
    files.push_back((std::filesystem::path(a.out_dir) / name).string());
    truth["slides"].push_back({{"volume", name},
                               {"tilt_about_y_deg", placement.tilt_about_y_deg},
                               {"tilt_about_x_deg", placement.tilt_about_x_deg},
                               {"depth_mm", placement.depth_mm}});
    progress.Update(f + 1);
  }
  const std::filesystem::path truth_file = TruthFileFor(a.out_dir);
  WriteJsonFile(truth, truth_file);
  nlohmann::json result{{"status", "ok"}, {"scene", "slide"}, {"volumes", files}, {"truth_file", truth_file.string()}};
  std::ostringstream human;
  human << "wrote " << a.frames << " slide volumes to " << a.out_dir << " (truth: " << truth_file.string() << ")\n";
  Emit(result, human.str(), a.json);
  return kExitOk;
}

int Run(const SimulateArgs& a) {
  const SimulatedWorldOptions o = WorldOptions(a);
  if (a.scene == "slide") return RunSlides(a, o);

  const SimulatedWorld world(o);
  std::vector<Eigen::Vector3d> trajectory;
  if (a.trajectory == "1")
    trajectory = PaperTrajectory1(a.step_mm);
  else if (a.trajectory == "2")
    trajectory = PaperTrajectory2(a.step_mm);
  else
    trajectory = world.RandomTrajectory(a.frames, a.cube_mm);

  // What the dataset says about the scanner's distortion: the scanner's own model (a
  // perfectly calibrated OCT), none, or a model from a file (e.g. distortion-calibrate). No
  // model is known for the Thorlabs scanner, so its datasets carry none unless given a FILE.
  const bool write_scanner_model = a.dataset_distortion == "scanner" && a.scanner == "zeiss";
  const std::string preview = a.preview ? (std::filesystem::path(a.out_dir) / "preview").string() : "";
  Progress progress("simulating", static_cast<int>(trajectory.size()));
  const SimulateDatasetSummary s = SimulateDataset(world, trajectory, a.out_dir, write_scanner_model, preview,
                                                   [&](int done, int) { progress.Update(done); });
  if (a.dataset_distortion != "scanner" && a.dataset_distortion != "none") {
    Dataset d = ReadDataset(a.out_dir);
    d.oct.distortion = ReadFanModel(a.dataset_distortion);
    WriteDataset(d, a.out_dir);
  }
  nlohmann::json result{{"status", "ok"},
                        {"dataset", s.dataset_folder.string()},
                        {"truth_file", s.truth_file.string()},
                        {"frames", s.frames},
                        {"trajectory", a.trajectory},
                        {"size", a.size},
                        {"noise_sigma", a.noise_sigma},
                        {"ball", a.ball},
                        {"full_poses", a.poses},
                        {"scene", SceneJson(o, a)},
                        {"render_seconds_per_frame", s.render_seconds / std::max(1, s.frames)}};
  std::ostringstream human;
  const nlohmann::json scene = SceneJson(o, a);
  human << "wrote " << s.frames << " frames to " << s.dataset_folder.string() << " ("
        << s.render_seconds / std::max(1, s.frames) << " s per volume); ground truth in " << s.truth_file.string()
        << "\nscene: " << scene.dump() << "\n";
  Emit(result, human.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddSimulateCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<SimulateArgs>();
  CLI::App* cmd =
      app.add_subcommand("simulate",
                         "Write a simulated calibration run (dataset folder, docs/design.md §3) and, beside it in "
                         "OUT_DIR.truth.json, the hidden ground truth; or, with --scene slide, flat-slide volumes "
                         "for distortion-calibrate.");
  cmd->add_option("OUT_DIR", args->out_dir, "Dataset folder to write")->required();
  cmd->add_option("--scene", args->scene, "needle: a calibration run; slide: glass-slide volumes")
      ->check(CLI::IsMember({"needle", "slide"}))
      ->capture_default_str();
  cmd->add_option("--trajectory", args->trajectory, "1, 2 (the paper's trajectories #1 and #2) or random")
      ->check(CLI::IsMember({"1", "2", "random"}))
      ->capture_default_str();
  cmd->add_option("--size", args->size, "full (512×128×1024), small (256×64×512) or tiny (128×32×256)")
      ->check(CLI::IsMember(Names(kVolumeSizeNames)))
      ->capture_default_str();
  cmd->add_option("--noise-sigma", args->noise_sigma, "Gaussian noise added to every B-scan, grey levels (paper: 0…40)")
      ->check(CLI::Range(0.0, 255.0))
      ->capture_default_str();
  cmd->add_flag("--ball", args->ball, "Glue the 0.5 mm steel reference ball on the needle");
  cmd->add_option("--seed", args->seed, "Seed of the hidden mount and all noise")->capture_default_str();
  cmd->add_flag("--preview", args->preview, "Write PNGs of B-scans and an en-face view of the first volume");
  cmd->add_flag("--poses", args->poses, "Report full flange poses with random tool rotations (tool offset unknown)");
  cmd->add_option("--frames", args->frames, "Positions for --trajectory random, or slide volumes")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  cmd->add_option("--cube-mm", args->cube_mm, "Side of the cube of random positions (mm)")
      ->check(CLI::Range(0.0, 3.0))
      ->capture_default_str();
  cmd->add_option("--step-mm", args->step_mm, "Step of the paper trajectories (mm)")
      ->check(CLI::Range(0.0, 0.2))
      ->capture_default_str();
  cmd->add_option("--scanner-distortion", args->scanner_distortion,
                  "Fan model FILE of the simulated scanner (default: the paper's Table I)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--dataset-distortion", args->dataset_distortion,
                  "What oct.distortion says: scanner (its true model), none, or a FILE")
      ->capture_default_str();
  cmd->add_flag("--no-retina", args->no_retina, "Needle in air, no eye phantom");
  cmd->add_option("--tilt-deg", args->tilt_deg, "Largest slide tilt about each lateral axis (degrees)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Rendering threads")->check(CLI::Range(1, 64))->capture_default_str();
  cmd->add_option("--frame-period-s", args->frame_period_s, "Seconds between frames (each frame's time_s)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--drift-mm-per-h", args->drift_mm_per_h, "The mount drifts: DX DY DZ mm per hour (robot frame)")
      ->expected(3);
  cmd->add_option("--drift-deg-per-h", args->drift_deg_per_h,
                  "The mount turns: rotation vector WX WY WZ in degrees per hour, about the tip's start")
      ->expected(3);
  cmd->add_option("--jump-time-s", args->jump_time_s, "The mount jumps (a step) at this time (s)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--jump-mm", args->jump_mm, "The jump's translation DX DY DZ (mm, robot frame)")->expected(3);
  cmd->add_option("--jump-deg", args->jump_deg, "The jump's rotation vector WX WY WZ (degrees, about the tip's start)")
      ->expected(3);
  // Variety: every scene is reproducible from --seed; docs/simulation.md describes each.
  cmd->add_option("--scanner", args->scanner,
                  "Scanner profile: zeiss (the paper's RESCAN 700, 512×128×1024 at full size) or thorlabs (the real "
                  "recording's OCS1300SS: 64×64×512 whatever --size, approximate header spacings, mirrored frame, "
                  "background zeroed, needle in air with its second band; its datasets carry no fan model)")
      ->check(CLI::IsMember(Names(kScannerProfileNames)))
      ->capture_default_str();
  cmd->add_option("--needle", args->needle,
                  "default: the scanner's needle (zeiss: 30G solid, bevel up, pitch 15°, yaw 0); random: drawn from "
                  "--seed — bevel roll 0–360°, bevel angle 12–30°, gauge 25G–33G with its lumen, pitch 3–25°, "
                  "yaw ±15°. The flags below fix single fields of either")
      ->check(CLI::IsMember({"default", "random"}))
      ->capture_default_str();
  cmd->add_option("--bevel-roll-deg", args->fixed.bevel_roll_deg, "Bevel roll about the axis (0 = facing up)");
  cmd->add_option("--bevel-angle-deg", args->fixed.bevel_angle_deg, "Angle between bevel and axis")
      ->check(CLI::Range(5.0, 90.0));
  cmd->add_option("--gauge", args->fixed.gauge, "Needle gauge, with its lumen")->check(CLI::Range(25, 33));
  cmd->add_option("--pitch-deg", args->fixed.pitch_deg, "Needle pitch below the horizontal")
      ->check(CLI::Range(0.0, 60.0));
  cmd->add_option("--yaw-deg", args->fixed.yaw_deg, "Needle yaw from +y towards +x")->check(CLI::Range(-60.0, 60.0));
  cmd->add_option("--distractors", args->distractors,
                  "none, or random: 1–3 retinal vessels with their shadows, 1–4 vitreous floaters clear of the "
                  "needle, vitreous haze (drawn from --seed)")
      ->check(CLI::IsMember({"none", "random"}))
      ->capture_default_str();
  cmd->add_flag("--blooming", args->blooming,
                "Detector saturation: A-scans whose specular echo exceeds the display's range get a streak "
                "(on by default for thorlabs)");
  OnRun(cmd, &args->json, exit_code, [args, cmd] {
    if (args->scanner == "thorlabs" && cmd->count("--size") > 0) {
      throw std::invalid_argument("--size does not apply to --scanner thorlabs (64×64×512)");
    }
    return Run(*args);
  });
}

}  // namespace octcal::cli
