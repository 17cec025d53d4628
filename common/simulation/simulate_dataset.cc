#include "common/simulation/simulate_dataset.h"

#include <chrono>
#include <cstdio>

#include "common/io/dataset.h"
#include "common/io/nrrd.h"
#include "common/io/preview.h"

namespace octcal {
namespace {}  // namespace

std::filesystem::path TruthFileFor(const std::filesystem::path& dataset_folder) {
  std::filesystem::path folder = dataset_folder;
  if (folder.filename().empty()) folder = folder.parent_path();  // trailing slash
  return folder.parent_path() / (folder.filename().string() + ".truth.json");
}

nlohmann::json TruthJson(const SimulatedWorld& world, const std::vector<FrameTruth>& frames) {
  const Eigen::Isometry3d& X = world.X_RO();
  nlohmann::json matrix = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    matrix.push_back({X.matrix()(r, 0), X.matrix()(r, 1), X.matrix()(r, 2), X.matrix()(r, 3)});
  }
  nlohmann::json j;
  j["comment"] = "Ground truth of a simulated octcal run. Estimators must not read this.";
  j["X_RO"] = {{"matrix", matrix}, {"translation_mm", ToJson(X.translation())}};
  if (X.linear().determinant() > 0.0) {
    const Eigen::Quaterniond q(X.linear());
    j["X_RO"]["quaternion_wxyz"] = {q.w(), q.x(), q.y(), q.z()};
  } else {
    j["X_RO"]["mirrored"] = true;  // a reflection: no quaternion
  }
  const Eigen::Vector3d& scale = world.options().header_spacing_scale;
  j["header_spacing_scale"] = ToJson(scale);
  j["tool_offset_mm"] = ToJson(world.tool_offset_mm());
  j["full_poses"] = world.options().full_poses;
  j["distortion"] = ToJson(world.options().distortion);
  j["encoder_noise_mm"] = world.options().encoder_noise_mm;
  j["needle_diameter_mm"] = world.options().needle.diameter_mm;
  const NeedleModel& n = world.options().needle;
  j["needle"] = {{"diameter_mm", n.diameter_mm},
                 {"inner_diameter_mm", n.inner_diameter_mm},
                 {"bevel_angle_deg", n.bevel_angle_deg},
                 {"bevel_roll_deg", n.bevel_roll_deg},
                 {"axis_O_at_start", ToJson(n.axis_O.normalized())}};
  j["distractors"] = {{"vessels", world.options().retina ? world.options().vessels.size() : 0},
                      {"floaters", world.options().floaters.size()},
                      {"vitreous_haze", world.options().vitreous_haze_db.has_value()}};
  j["seed"] = world.options().seed;
  nlohmann::json jf = nlohmann::json::array();
  for (const FrameTruth& t : frames) {
    nlohmann::json f{{"p_Tip_O_mm", ToJson(t.p_Tip_O)},
                     {"p_Tip_raw_mm", ToJson(t.p_Tip_raw)},
                     {"p_Tip_header_mm", ToJson(t.p_Tip_raw.cwiseQuotient(scale))},
                     {"p_Tip_R_mm", ToJson(t.p_Tip_R)},
                     {"axis_O", ToJson(t.axis_O)},
                     {"time_s", t.time_s}};
    if (t.p_Ball_O) f["p_Ball_O_mm"] = ToJson(*t.p_Ball_O);
    if (world.options().mount_drift.Moves()) {  // the mount of this frame
      nlohmann::json m = nlohmann::json::array();
      for (int r = 0; r < 4; ++r)
        m.push_back({t.X_RO.matrix()(r, 0), t.X_RO.matrix()(r, 1), t.X_RO.matrix()(r, 2), t.X_RO.matrix()(r, 3)});
      f["X_RO_matrix"] = m;
    }
    jf.push_back(f);
  }
  j["frames"] = jf;
  return j;
}

SimulateDatasetSummary SimulateDataset(const SimulatedWorld& world, const std::vector<Eigen::Vector3d>& trajectory_mm,
                                       const std::filesystem::path& folder, bool write_distortion,
                                       const std::string& preview_prefix,
                                       const std::function<void(int, int)>& progress) {
  std::filesystem::create_directories(folder);
  Dataset dataset;
  dataset.folder = folder;
  if (write_distortion) dataset.oct.distortion = world.options().distortion;
  dataset.oct.needle_diameter_mm = world.options().needle.diameter_mm;
  dataset.extra["generator"] = "octcal simulate";

  SimulateDatasetSummary summary;
  summary.dataset_folder = folder;
  summary.truth_file = TruthFileFor(folder);
  std::vector<FrameTruth> truths;
  const int total = static_cast<int>(trajectory_mm.size());
  for (int f = 0; f < total; ++f) {
    const auto start = std::chrono::steady_clock::now();
    const SimulatedFrame frame = world.Acquire(trajectory_mm[static_cast<std::size_t>(f)], f);
    summary.render_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%03d.nrrd", f);
    WriteNrrd(frame.volume, folder / name);
    if (f == 0 && !preview_prefix.empty()) WritePreview(frame.volume, preview_prefix);
    DatasetFrame df;
    df.volume = name;
    df.extra["time_s"] = frame.truth.time_s;
    if (frame.reported_rotation) {
      df.robot_pose = RobotPose{frame.reported_position_mm, *frame.reported_rotation};
    } else {
      df.robot_position_mm = frame.reported_position_mm;
    }
    dataset.frames.push_back(df);
    truths.push_back(frame.truth);
    if (progress) progress(f + 1, total);
  }
  WriteDataset(dataset, folder);
  WriteJsonFile(TruthJson(world, truths), summary.truth_file);
  summary.frames = total;
  return summary;
}

}  // namespace octcal
