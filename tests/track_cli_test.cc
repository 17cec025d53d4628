// End-to-end tests of `octcal track` (design.md §3, docs/tracking.md): real processes, real files,
// the real hexapod recording and simulated drift.

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include "common/estimation/drift_tracker.h"
#include "common/io/dataset.h"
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

Eigen::Vector3d Vec(const nlohmann::json& j) {
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

// Issue 21 item 3 on recorded drift (the real frames, which have no ground truth). The tracker of
// `octcal track` (the same class, replayed here on the pairs `track` built: its tips, the
// datasets' poses) is fed frames 0–399, then nothing for frames 400–999 (2.5 h: the needle
// away, no moves), then frames 1000 on. The truth at each frame is the error at the working point
// of the tracker's calibration against a batch calibration of the detected frames within ±20
// of it (robust, per-axis, tool offset; its own error is ~2 µm): in the gap those frames are
// unseen by the tracker, so the truth is independent of it. The recorded drift takes the
// coasting calibration past 10 µm and on to ~80 µm; the alarm must come on within N frames of
// the truth crossing 10 µm, and not before, and go off within N frames of the truth falling
// back under once pairs arrive again. N = 10: the truth rises ~0.45 µm a frame as it crosses
// and the reference is uncertain by ~2 µm, so its crossing is only known to ±2·2/0.45 ≈ 9 frames.
TEST_F(TrackCliTest, TheAlarmFollowsTheRecordedDriftWhenPairsStopAndResume) {
  const fs::path a = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct";
  const fs::path b = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct-hours";
  REQUIRE_REAL_DATA(a);
  REQUIRE_REAL_DATA(b);
  const CommandResult r = Octcal("track " + a.string() + " " + b.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  const nlohmann::json& frames = j.at("frames");
  ASSERT_EQ(frames.size(), 2000u);
  std::map<std::string, PointPair> robot;  // by volume (the names are unique across the folders)
  for (const fs::path& folder : {a, b}) {
    for (const DatasetFrame& f : ReadDataset(folder).frames) {
      PointPair p;
      p.p_R = f.robot_pose->position_mm;
      p.R_flange = f.robot_pose->rotation.toRotationMatrix();
      robot[f.volume] = p;
    }
  }
  std::vector<std::optional<PointPair>> pairs(frames.size());
  for (std::size_t k = 0; k < frames.size(); ++k) {
    if (!frames[k].contains("tip_mm")) continue;
    PointPair p = robot.at(frames[k].at("volume").get<std::string>());
    p.p_O = Vec(frames[k].at("tip_mm"));
    pairs[k] = p;
  }
  constexpr int kGapFrom = 400, kGapTo = 1000, kEnd = 1060, kHalf = 20, N = 10;
  const double threshold = j.at("alarm_threshold_mm").get<double>();
  DriftTracker tracker{DriftTrackerOptions{}};
  std::vector<double> truth(kEnd, std::nan("")), predicted(kEnd, std::nan(""));
  std::vector<bool> alarm(kEnd, false);
  RegistrationOptions reference;
  reference.method = RegistrationMethod::kRobust;
  reference.scale = ScaleModel::kPerAxis;
  for (int k = 0; k < kEnd; ++k) {
    const double time_s = frames[k].at("time_s").get<double>();
    if ((k < kGapFrom || k >= kGapTo) && pairs[k]) {
      const DriftTrackerUpdate u = tracker.Add(time_s, *pairs[k]);
      if (k < kGapFrom && u.error_mm) {  // until the gap this is `track`'s own run
        EXPECT_NEAR(*u.error_mm, frames[k].at("error_mm").get<double>(), 1e-9) << k;
      }
    }
    if (k < kGapFrom - kHalf || !tracker.started()) continue;
    const DriftTrackerSummary s = tracker.Summary(time_s);
    predicted[k] = s.predicted_error_mm;
    alarm[k] = s.alarm;
    std::vector<PointPair> block;
    for (int m = k - kHalf; m <= k + kHalf; ++m) {
      if (pairs[m]) block.push_back(*pairs[m]);
    }
    const RegistrationSummary ref = Register(block, reference);
    ASSERT_TRUE(ref.ok()) << "frame " << k << ": " << ref.message;
    const Eigen::Vector3d tool_ref = ref.Apply(s.working_point_O_mm) - *s.working_rotation_F * *ref.tool_offset_mm;
    truth[k] = (s.tool_at_working_point_mm - tool_ref).norm();
  }
  int truth_on = -1, alarm_on = -1, truth_off = -1, alarm_off = -1;
  for (int k = kGapFrom; k < kGapTo; ++k) {
    if (truth[k] > threshold && truth_on < 0) truth_on = k;
    if (alarm[k] && alarm_on < 0) alarm_on = k;
  }
  for (int k = kGapTo; k < kEnd; ++k) {
    if (truth[k] <= threshold && truth_off < 0) truth_off = k;
    if (!alarm[k] && alarm_off < 0) alarm_off = k;
  }
  std::printf(
      "real recording, no pairs for frames %d-%d: the truth over %.0f um from frame %d, the alarm from %d "
      "(predicted %.1f um, true %.1f um there; at frame %d predicted %.1f um, true %.1f um); pairs again: the "
      "truth under at frame %d, the alarm off at %d\n",
      kGapFrom, kGapTo - 1, 1000 * threshold, truth_on, alarm_on, alarm_on >= 0 ? 1000 * predicted[alarm_on] : 0.0,
      alarm_on >= 0 ? 1000 * truth[alarm_on] : 0.0, kGapTo - 1, 1000 * predicted[kGapTo - 1], 1000 * truth[kGapTo - 1],
      truth_off, alarm_off);
  ASSERT_GE(truth_on, kGapFrom);
  ASSERT_GE(alarm_on, kGapFrom);
  EXPECT_GE(alarm_on, truth_on - N);                                                // not before
  EXPECT_LE(alarm_on, truth_on + N);                                                // within N
  for (int k = alarm_on; k < kGapTo; ++k) EXPECT_TRUE(alarm[k]) << k;               // and on while nothing is seen
  for (int k = truth_on + N; k < kGapTo; ++k) EXPECT_GT(truth[k], threshold) << k;  // the truth stays over too
  ASSERT_GE(truth_off, kGapTo);
  ASSERT_GE(alarm_off, kGapTo);
  EXPECT_GE(alarm_off, truth_off - N);
  EXPECT_LE(alarm_off, truth_off + N);
}

}  // namespace
}  // namespace octcal
