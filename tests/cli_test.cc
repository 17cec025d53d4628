// End-to-end tests of the `octcal` command line: real processes, real files.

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

#include "common/io/dataset.h"
#include "common/io/nrrd.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;
using testing::CommandResult;
using testing::RunCommand;
using testing::Slurp;

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           (std::string("octcal_cli_test_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CommandResult Octcal(const std::string& args) { return RunCommand(OCTCAL_BINARY, args, dir_); }
  fs::path dir_;
};

TEST_F(CliTest, SimulateWritesADatasetAndItsTruthOutsideIt) {
  const fs::path ds = dir_ / "run";
  const CommandResult r = Octcal("simulate " + ds.string() + " --size tiny --trajectory 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("status"), "ok");
  EXPECT_EQ(j.at("frames"), 31);
  const Dataset d = ReadDataset(ds);
  ASSERT_EQ(d.frames.size(), 31u);
  ASSERT_TRUE(d.oct.distortion);
  EXPECT_DOUBLE_EQ(d.oct.distortion->z_xc, 151.563);
  EXPECT_EQ(ReadNrrd(d.VolumePath(30)).geometry().nx, 128);
  EXPECT_FALSE(fs::exists(ds / "run.truth.json"));
  const nlohmann::json truth = nlohmann::json::parse(Slurp((dir_ / "run.truth.json").string()));
  EXPECT_EQ(truth.at("frames").size(), 31u);
  EXPECT_EQ(truth.at("X_RO").at("matrix").size(), 4u);
}

TEST_F(CliTest, SimulateWithPosesAndBallAndPreview) {
  const fs::path ds = dir_ / "poses";
  const CommandResult r = Octcal("simulate " + ds.string() +
                                 " --size tiny --trajectory random --frames 4 --poses --ball --preview "
                                 "--dataset-distortion none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Dataset d = ReadDataset(ds);
  EXPECT_TRUE(d.HasPoses());
  EXPECT_FALSE(d.oct.distortion);
  EXPECT_TRUE(fs::exists(ds / "preview_enface.png"));
  const nlohmann::json truth = nlohmann::json::parse(Slurp((dir_ / "poses.truth.json").string()));
  EXPECT_TRUE(truth.at("frames").at(0).contains("p_Ball_O_mm"));
}

TEST_F(CliTest, DistortionCalibrateRecoversTheSimulatedScanner) {
  std::ofstream(dir_ / "scanner.json") << R"({"x_c": 1.4, "z_xc": 120.0, "y_c": 1.2, "z_yc": 380.0})";
  const fs::path slides = dir_ / "slides";
  ASSERT_EQ(Octcal("simulate " + slides.string() +
                   " --scene slide --frames 2 --size small "
                   "--scanner-distortion " +
                   (dir_ / "scanner.json").string())
                .exit_code,
            0);
  const CommandResult r =
      Octcal("distortion-calibrate " + (slides / "slide_000.nrrd").string() + " " +
             (slides / "slide_001.nrrd").string() + " --json --out " + (dir_ / "model.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("status"), "ok");
  // Small volumes (5 µm depth samples): pivot distances within 5 % as for full size.
  EXPECT_NEAR(j.at("z_xc").get<double>(), 120.0, 6.0);
  EXPECT_NEAR(j.at("z_yc").get<double>(), 380.0, 19.0);
  EXPECT_LT(j.at("flatness_rms_mm").get<double>(), 0.001);
  EXPECT_DOUBLE_EQ(ReadFanModel(dir_ / "model.json").z_xc, j.at("z_xc").get<double>());
}

TEST_F(CliTest, FailuresExitNonZeroWithOneLineOnStderr) {
  CommandResult r = Octcal("distortion-calibrate " + (dir_ / "missing.nrrd").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("missing.nrrd"), std::string::npos) << r.err;

  std::ofstream(dir_ / "bad.nrrd") << "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
                                      "spacings: 0.1 0.1 0.1\nencoding: raw\n\nabc";
  r = Octcal("distortion-calibrate " + (dir_ / "bad.nrrd").string() + " --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("raw data has 3 bytes"), std::string::npos) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NE(j.at("status").get<std::string>().find("bad.nrrd"), std::string::npos);

  r = Octcal("simulate");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("OUT_DIR is required"), std::string::npos) << r.err;
}

TEST_F(CliTest, DetectReportsATipOrAReason) {
  const fs::path ds = dir_ / "run";
  ASSERT_EQ(Octcal("simulate " + ds.string() + " --size small --trajectory random --frames 1").exit_code, 0);
  CommandResult r =
      Octcal("detect " + (ds / "frame_000.nrrd").string() + " --json --overlay " + (dir_ / "o.png").string() +
             " --ply " + (dir_ / "c.ply").string() + " --distortion " + (ds / "dataset.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("status"), "ok");
  EXPECT_EQ(j.at("tip_mm").size(), 3u);
  EXPECT_EQ(j.at("tip_raw_mm").size(), 3u);
  EXPECT_TRUE(j.at("distortion_applied").get<bool>());
  const nlohmann::json truth = nlohmann::json::parse(Slurp((dir_ / "run.truth.json").string()));
  // The visible tip lies within a few tens of µm of the sharp point (a constant offset).
  double d2 = 0.0;
  for (int a = 0; a < 3; ++a)
    d2 += std::pow(j["tip_mm"][a].get<double>() - truth["frames"][0]["p_Tip_O_mm"][a].get<double>(), 2);
  EXPECT_LT(std::sqrt(d2), 0.03);
  EXPECT_GT(fs::file_size(dir_ / "o.png"), 0u);
  EXPECT_GT(fs::file_size(dir_ / "c.ply"), 0u);

  // A volume without a needle: non-zero exit, the reason on stderr and in "status".
  ASSERT_EQ(Octcal("simulate " + (dir_ / "slides").string() + " --scene slide --frames 1 --size tiny").exit_code, 0);
  r = Octcal("detect " + (dir_ / "slides" / "slide_000.nrrd").string() + " --json");
  EXPECT_EQ(r.exit_code, 1);
  j = nlohmann::json::parse(r.out);
  EXPECT_NE(j.at("status").get<std::string>().find("no needle"), std::string::npos) << r.out;
  EXPECT_FALSE(j.contains("tip_mm"));
}

// Issue #5 on the simulator (small volumes to keep CI short): calibrate on trajectory #1,
// then evaluate on held-out random positions; the rotation error is within the tool's own
// predicted 90 % bound (the Cramér–Rao-limited ±0.2–0.8° of a 200 µm trajectory).
TEST_F(CliTest, CalibrateThenEvaluateOnHeldOutPositions) {
  const fs::path t1 = dir_ / "t1", held = dir_ / "held";
  ASSERT_EQ(Octcal("simulate " + t1.string() + " --size small --trajectory 1 --threads 2").exit_code, 0);
  ASSERT_EQ(
      Octcal("simulate " + held.string() + " --size small --trajectory random --frames 12 --cube-mm 1.0 --threads 2")
          .exit_code,
      0);
  CommandResult r = Octcal("calibrate " + t1.string() + " --json --out " + (dir_ / "cal.json").string() + " --tfm " +
                           (dir_ / "cal.tfm").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json cal = nlohmann::json::parse(r.out);
  EXPECT_EQ(cal.at("status"), "ok");
  EXPECT_EQ(cal.at("method"), "robust");
  EXPECT_EQ(cal.at("matrix").size(), 4u);
  EXPECT_EQ(cal.at("residuals_mm").size(), cal.at("frames_used").get<std::size_t>());
  EXPECT_GE(cal.at("frames_used").get<int>(), 29);
  // Small volumes: B-scans 49 µm apart, so e_i is a few µm (full size: see the experiment).
  EXPECT_LT(cal.at("residual_stats_mm").at("mean").get<double>(), 0.006);
  const nlohmann::json truth = nlohmann::json::parse(Slurp((dir_ / "t1.truth.json").string()));
  Eigen::Matrix3d R, R_true;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      R(a, b) = cal["rotation"][a][b].get<double>();
      R_true(a, b) = truth["X_RO"]["matrix"][a][b].get<double>();
    }
  const double angle_deg = Eigen::AngleAxisd(R * R_true.transpose()).angle() * 180.0 / M_PI;
  EXPECT_LT(angle_deg, 1.5 * cal.at("rotation_bound90_deg").get<double>());
  EXPECT_NE(Slurp((dir_ / "cal.tfm").string()).find("AffineTransform_double_3_3"), std::string::npos);

  r = Octcal("evaluate " + (dir_ / "cal.json").string() + " " + held.string() + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json ev = nlohmann::json::parse(r.out);
  EXPECT_EQ(ev.at("errors_mm").size(), 12u);
  // Held-out positions up to 0.5 mm from the 0.2 mm calibration track: the rotation error
  // (~0.5°) grows to ~5 µm there; allow 15 µm at small size.
  EXPECT_LT(ev.at("error_stats_mm").at("median").get<double>(), 0.015);

  // Degenerate input: two frames cannot calibrate.
  r = Octcal("calibrate " + t1.string() + " --frames 0:1");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("at least 3 pairs"), std::string::npos) << r.err;
}

// Issue #5's real-data target: on the hexapod volumes (tool offset unknown, per-axis scale,
// the OCT frame mirrored relative to the robot's), calibrate on frames 0–199 and evaluate on
// frames 200–399: median held-out error ≤ 15 µm — a third of the 47 µm lateral voxel, so it
// holds only with tips steady to a fraction of a voxel.
TEST_F(CliTest, RealHexapodDataHeldOutMedianWithin15Micrometres) {
  const fs::path data = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct";
  if (!fs::exists(data)) GTEST_SKIP() << "real data not found at " << data;
  const fs::path cal = dir_ / "real.json";
  CommandResult r = Octcal("calibrate " + data.string() +
                           " --frames 0:199 --scale per-axis --detector end --json --out " + cal.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json c = nlohmann::json::parse(r.out);
  EXPECT_EQ(c.at("detector"), "end");
  ASSERT_TRUE(c.contains("tool_offset_mm"));
  // The scanner's depth axis runs against the robot's handedness: one scale is negative.
  const auto& s = c.at("scale");
  EXPECT_LT(s[0].get<double>() * s[1].get<double>() * s[2].get<double>(), 0.0);
  EXPECT_GE(c.at("frames_used").get<int>(), 170);  // of 200: the rest lose the tip or are outliers

  r = Octcal("evaluate " + cal.string() + " " + data.string() + " --frames 200:399 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json ev = nlohmann::json::parse(r.out);
  EXPECT_GE(ev.at("errors_mm").size(), 170u);
  const double median_um = 1000.0 * ev.at("error_stats_mm").at("median").get<double>();
  std::printf("real hexapod data: held-out median %.2f um over %zu frames\n", median_um, ev.at("errors_mm").size());
  EXPECT_LE(median_um, 15.0);

  // A rigid model cannot map a mirrored frame: refused with the reason, not a wrong transform.
  r = Octcal("calibrate " + data.string() + " --frames 0:199 --detector end --scale rigid");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("mirrored"), std::string::npos) << r.err;
}

// Issue #23 on the repository's real frames (tests/data/hexapod), as a user's first calibration
// would go: no --scale. The OCT frame is mirrored relative to the hexapod's, so the choice must
// take the per-axis model and say why, in the text and the JSON; an explicit --scale is honoured
// (rigid: refused as mirrored, naming the flag that would work). Calibrated on the first 24
// positions (22 with a tip: 20 and 22 have lost it), evaluated on the next 8: a working model
// predicts them to a few tens of µm (the lateral voxel is 47 µm); a wrong one is off by 100 µm or
// more. Position 32 (frame 221, two clusters) is refused and 33, 34 (1437, 1523, whose image
// breaks before the needle's end) are refused as not at the needle's end — none reported as a tip.
TEST_F(CliTest, RealHexapodFixturesCalibrateWithoutScaleFlagAndRefuseBrokenTips) {
  const fs::path data = fs::path(OCTCAL_TEST_DATA_DIR) / "hexapod";
  const fs::path cal = dir_ / "fixtures.json";
  CommandResult r = Octcal("calibrate " + data.string() + " --frames 0:23 --detector end --json --out " + cal.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json c = nlohmann::json::parse(r.out);
  EXPECT_EQ(c.at("scale_model"), "per-axis");
  const std::string why = c.at("scale_choice");
  EXPECT_NE(why.find("mirrored"), std::string::npos) << why;
  int out_of_view = 0;
  for (const auto& f : c.at("rejected_frames")) out_of_view += f.at("reason") == "tip out of view";
  EXPECT_EQ(out_of_view, 2);  // positions 20 and 22

  r = Octcal("evaluate " + cal.string() + " " + data.string() + " --frames 24:34 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json ev = nlohmann::json::parse(r.out);
  EXPECT_EQ(ev.at("errors_mm").size(), 8u);  // positions 24–31
  const double median_um = 1000.0 * ev.at("error_stats_mm").at("median").get<double>();
  std::printf("real fixtures: held-out median %.2f um, max %.2f um over %zu frames\n", median_um,
              1000.0 * ev.at("error_stats_mm").at("max").get<double>(), ev.at("errors_mm").size());
  EXPECT_LT(median_um, 30.0);
  ASSERT_EQ(ev.at("failed_frames").size(), 3u);
  int not_at_end = 0;
  for (const auto& f : ev.at("failed_frames")) not_at_end += f.at("reason") == "tip not at the needle's end";
  EXPECT_EQ(not_at_end, 2) << ev.at("failed_frames").dump();
  // design.md §3: the refusals, and the outlying frames apart from the errors (none among these 8:
  // each is within tens of µm of the others).
  EXPECT_EQ(ev.at("refused_frames"), ev.at("failed_frames"));
  EXPECT_TRUE(ev.at("outlier_frames").is_array());
  EXPECT_GT(ev.at("outlier_fence_mm").get<double>(), 0.0);

  r = Octcal("calibrate " + data.string() + " --frames 0:23 --detector end --scale rigid");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("per-axis"), std::string::npos) << r.err;

  // No flags at all: the detector is chosen too. On the real frames `axis` (a model of the
  // simulator's needle) predicts its own frames by ~150 µm leave-one-out, `end` by ~15 µm.
  r = Octcal("calibrate " + data.string() + " --frames 0:23 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json n = nlohmann::json::parse(r.out);
  EXPECT_EQ(n.at("detector"), "end");
  EXPECT_EQ(n.at("scale_model"), "per-axis");
  const std::string chose = n.at("detector_choice");
  EXPECT_NE(chose.find("chosen from the data"), std::string::npos) << chose;
  // design.md §3: the choice and its reason in one field, too.
  const std::string reason = n.at("choice_reason");
  EXPECT_NE(reason.find("mirrored"), std::string::npos) << reason;
  EXPECT_NE(reason.find("leave-one-out"), std::string::npos) << reason;
}

// The experiment command end to end at tiny size: every table is there, and the two closed forms
// the paper compares (SVDT and QT) give the same optimum, hence the same e_i.
TEST_F(CliTest, ExperimentWritesItsTablesAndSvdtEqualsQt) {
  const fs::path out = dir_ / "experiment";
  const CommandResult r = Octcal("experiment --size tiny --out " + out.string() +
                                 " --noise-max 8 --noise-step 4 --uncertainty-seeds 2 --held-out-frames 6 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(Slurp((out / "experiment.json").string()));
  for (const char* traj : {"1", "2"}) {
    for (const char* target : {"needle", "ball"}) {
      const nlohmann::json& t = j.at("trajectories").at(traj).at(target);
      EXPECT_EQ(t.at("frames"), 31);
      const nlohmann::json& m = t.at("methods");
      ASSERT_EQ(m.at("svdt").at("status"), "ok") << traj << " " << target;
      ASSERT_EQ(m.at("qt").at("status"), "ok");
      EXPECT_NEAR(m.at("svdt").at("mean_um").get<double>(), m.at("qt").at("mean_um").get<double>(), 1e-6);
      EXPECT_GT(m.at("qkt").at("mean_um").get<double>(), 0.0);
    }
  }
  EXPECT_EQ(j.at("noise").size(), 3u);  // σ = 0, 4, 8
  EXPECT_EQ(j.at("uncertainty").size(), 2u);
  // Held out over a 1.6 mm cube at tiny size (B-scans 100 µm apart): a calibration that works
  // stays within tens of µm there; a wrong one is off by millimetres.
  const nlohmann::json& held = j.at("held_out");
  EXPECT_EQ(held.at("errors_mm").size() + held.at("failed").get<std::size_t>(), 6u);
  EXPECT_LT(held.at("median_um").get<double>(), 50.0);
  const std::string report = Slurp((out / "report.md").string());
  for (const char* section : {"Fig. 10", "Detection time", "Noise test", "honest", "Held out"}) {
    EXPECT_NE(report.find(section), std::string::npos) << section;
  }
}

}  // namespace
}  // namespace octcal
