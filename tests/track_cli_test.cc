// End-to-end tests of `octcal track` (design.md §3, docs/tracking.md): real processes, real files,
// the real hexapod recording and simulated drift.

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "tests/command_line.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;
using testing::CommandResult;
using testing::RunCommand;
using testing::Slurp;

class TrackCliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           (std::string("octcal_track_test_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CommandResult Octcal(const std::string& args) { return RunCommand(OCTCAL_BINARY, args, dir_); }
  fs::path dir_;
};

// Real data: missing is a failure on CI (the data is part of its checkout), a skip elsewhere.
#define REQUIRE_REAL_DATA(folder)                                                      \
  if (!fs::exists(folder)) {                                                           \
    if (std::getenv("CI")) FAIL() << "real data not found at " << (folder) << " (CI)"; \
    GTEST_SKIP() << "real data not found at " << (folder);                             \
  }

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(std::ceil(p * static_cast<double>(v.size()))) - 1)];
}

// Issue 21's real target: over the whole recording (frames 0–1999, 8.4 h, both folders merged by
// time_s) with no flags, the prequential error over frames 200–1999 has median ≤ 15 µm and p95
// ≤ 40 µm; a static calibration from frames 0–199 gives 36–82 µm there. Every number of the
// tracker is learned from past frames or is a stated probability, so this is not fitted to
// these frames (docs/tracking.md has the cross-checks on halves of the recording).
TEST_F(TrackCliTest, FollowsTheRealHexapodRecordingWithinTheIssuesTargets) {
  const fs::path a = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct";
  const fs::path b = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct-hours";
  REQUIRE_REAL_DATA(a);
  REQUIRE_REAL_DATA(b);
  const fs::path plot = dir_ / "track.png";
  const CommandResult r = Octcal("track " + b.string() + " " + a.string() + " --json --plot " + plot.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("status"), "ok");
  EXPECT_EQ(j.at("detector"), "end");
  EXPECT_EQ(j.at("scale_model"), "per-axis");
  const nlohmann::json& frames = j.at("frames");
  ASSERT_EQ(frames.size(), 2000u);
  // Given in the other order, the folders are still merged by time: frame_000 first.
  EXPECT_EQ(frames.front().at("volume"), "frame_000.nrrd");
  EXPECT_EQ(frames.at(400).at("volume"), "frame_0400.nrrd");
  // No calibration before the start's pairs: the first frames have no error.
  EXPECT_TRUE(frames.front().at("error_mm").is_null());
  std::vector<double> errors;
  int refused = 0;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const nlohmann::json& f = frames[k];
    EXPECT_TRUE(f.at("alarm").is_boolean());
    if (!f.at("refused").is_null()) {
      ++refused;
      EXPECT_TRUE(f.at("error_mm").is_null());
    }
    if (k >= 200 && f.at("error_mm").is_number()) errors.push_back(f.at("error_mm").get<double>());
  }
  ASSERT_GE(errors.size(), 1600u);  // of 1800: the rest lose the tip at the field's edge
  std::vector<double> sorted = errors;
  std::sort(sorted.begin(), sorted.end());
  const double median_um = 1000 * sorted[sorted.size() / 2], p95_um = 1000 * Percentile(errors, 0.95);
  std::printf(
      "real recording, frames 200-1999: prequential median %.2f um, p95 %.2f um over %zu frames; "
      "%d refused, %zu steps, %d frames in alarm\n",
      median_um, p95_um, errors.size(), refused, j.at("steps").size(), j.at("frames_in_alarm").get<int>());
  EXPECT_LE(median_um, 15.0);
  EXPECT_LE(p95_um, 40.0);
  EXPECT_GT(fs::file_size(plot), 10000u);
}

TEST_F(TrackCliTest, RefusesFoldersWithoutTimesAndMixedRobotReports) {
  const fs::path plain = dir_ / "plain";
  CommandResult r = Octcal("simulate " + plain.string() + " --size tiny --trajectory 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  // Strip the times: track cannot order or time such a folder.
  nlohmann::json d = nlohmann::json::parse(Slurp(plain / "dataset.json"));
  for (auto& f : d["frames"]) f.erase("time_s");
  std::ofstream(plain / "dataset.json") << d.dump();
  r = Octcal("track " + plain.string() + " --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("has no time_s"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("plain"), std::string::npos) << r.err;

  const fs::path poses = dir_ / "poses";
  r = Octcal("simulate " + poses.string() + " --size tiny --trajectory random --frames 3 --poses --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Octcal("simulate " + plain.string() + " --size tiny --trajectory 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Octcal("track " + plain.string() + " " + poses.string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("full robot poses"), std::string::npos) << r.err;
  r = Octcal("track " + plain.string() + " --scale similarity");
  EXPECT_NE(r.exit_code, 0);
}

// Simulated drift end to end (rendered volumes, the detector, the tracker): the mount jumps by
// 50 µm at frame 115 (1725 s; steps are tested once the noise is learned, at 100 pairs); track
// takes the step in within a few frames of it, and the calibration it ends with agrees with the
// hidden mount of the last frame.
TEST_F(TrackCliTest, TakesASimulatedStepInAndEndsOnTheTruth) {
  const fs::path ds = dir_ / "stepped";
  CommandResult r = Octcal("simulate " + ds.string() +
                           " --size small --trajectory random --frames 150 --no-retina --cube-mm 0.8"
                           " --jump-time-s 1725 --jump-mm 0.03 0 -0.04 --threads 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = Octcal("track " + ds.string() + " --detector axis --json --threads 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  ASSERT_GE(j.at("steps").size(), 1u) << r.out.substr(0, 2000);
  const double step_time = j.at("steps")[0].at("time_s").get<double>();
  EXPECT_GE(step_time, 1725.0);
  EXPECT_LE(step_time, 1725.0 + 6 * 15.0);  // within 6 frames of the jump
  const Eigen::Vector3d step(j["steps"][0]["step_mm"][0], j["steps"][0]["step_mm"][1], j["steps"][0]["step_mm"][2]);
  EXPECT_LT((step - Eigen::Vector3d(0.03, 0.0, -0.04)).norm(), 0.015) << step.transpose();

  // The truth: where the tool must be for the tip to be at the working point, per frame.
  const nlohmann::json truth = nlohmann::json::parse(Slurp(dir_ / "stepped.truth.json"));
  const Eigen::Vector3d p_w(j["working_point_O_mm"][0], j["working_point_O_mm"][1], j["working_point_O_mm"][2]);
  // The robot reports its tool reference point, the tip's offset from it (absorbed by T) aside.
  EXPECT_FALSE(j.contains("working_rotation_F"));
  const Eigen::Vector3d o(truth["tool_offset_mm"][0], truth["tool_offset_mm"][1], truth["tool_offset_mm"][2]);
  auto error_at = [&](std::size_t frame) -> Eigen::Vector3d {
    Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
    for (int a = 0; a < 4; ++a)
      for (int c = 0; c < 4; ++c) X(a, c) = truth["frames"][frame]["X_RO_matrix"][a][c].get<double>();
    const Eigen::Vector3d tool_true = X.topLeftCorner<3, 3>() * p_w + X.topRightCorner<3, 1>() - o;
    const nlohmann::json& f = j["frames"][frame];
    return Eigen::Vector3d(f["tool_at_working_point_mm"][0], f["tool_at_working_point_mm"][1],
                           f["tool_at_working_point_mm"][2]) -
           tool_true;
  };
  // A constant bias b of the detected tip (the axis locator's, a few µm at small size) is
  // invisible to any calibration: T absorbs it and the tool is off by R·b at every frame. What
  // the tracker must get right is the step: the error it ends with equals the one it had just
  // before the jump (frame 114, 1710 s), up to the averaging of 35 pairs of a few µm of scatter.
  const Eigen::Vector3d before = error_at(114), after = error_at(j["frames"].size() - 1);
  std::printf(
      "simulated step: taken in at %.0f s, %.1f um; error at the working point %.2f um before it, "
      "%.2f um at the end (change %.2f um)\n",
      step_time, 1000 * step.norm(), 1000 * before.norm(), 1000 * after.norm(), 1000 * (after - before).norm());
  EXPECT_LT((after - before).norm(), 0.003);
  // The bias itself stays within a third of a B-scan spacing (48 µm at small size).
  EXPECT_LT(after.norm(), 0.016);
}

}  // namespace
}  // namespace octcal
