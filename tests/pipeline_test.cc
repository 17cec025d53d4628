// The distributed pipeline: real service processes on loopback DDS, each test on its own domain.

#include <signal.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "tests/calibration_json.h"
#include "tests/domains.h"
#include "tests/process.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;
using testing::MatrixOf;
using testing::Process;
using namespace std::chrono_literals;

const std::string kServices = OCTCAL_SERVICES_DIR;
const std::string kOctcal = OCTCAL_BINARY;

class PipelineTest : public ::testing::Test {
 protected:
  // One tiny simulated run (trajectory #1, 31 frames) shared by the tests.
  static void SetUpTestSuite() {
    // One folder per process: CTest runs each test in its own process, in parallel.
    suite_dir_ = testing::FreshTempDir("octcal_pipeline_test");
    std::string out;
    ASSERT_EQ(testing::RunToEnd(
                  {kOctcal, "simulate", (suite_dir_ / "run").string(), "--size", "tiny", "--seed", "5", "--json"},
                  (suite_dir_ / "simulate").string(), &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(suite_dir_); }

  void SetUp() override {
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    dir_ = suite_dir_ / name;
    fs::create_directories(dir_);
  }

  // On failure, what each service said last (their logs go with the temporary folder).
  void TearDown() override {
    if (HasFailure()) testing::PrintStderrTails(processes_, names_);
  }

  // A service on this test's domain.
  Process& Start(const std::string& binary, std::vector<std::string> args) {
    args.insert(args.begin(), kServices + "/" + binary);
    args.push_back("--domain");
    args.push_back(std::to_string(domain_));
    processes_.push_back(
        std::make_unique<Process>(args, (dir_ / (binary + std::to_string(processes_.size()))).string()));
    names_.push_back(binary + " on domain " + std::to_string(domain_));
    return *processes_.back();
  }
  // `octcal ARGS --domain D --json`: exit code, stdout parsed into *result.
  int Octcal(std::vector<std::string> args, nlohmann::json* result, const std::string& log) {
    args.insert(args.begin(), kOctcal);
    for (const char* a : {"--domain", "--json"}) args.push_back(a);
    args.insert(args.end() - 1, std::to_string(domain_));
    std::string out;
    const int code = testing::RunToEnd(args, (dir_ / log).string(), &out);
    if (!out.empty()) *result = testing::FirstLineJson(out, log);
    return code;
  }
  // Each service must end, cleanly, within a second of SIGINT or SIGTERM (alternating).
  void StopAll() {
    int n = 0;
    for (auto& p : processes_) {
      if (!p->Running()) continue;
      p->Signal(n++ % 2 ? SIGTERM : SIGINT);
      const auto code = p->WaitFor(1000ms);
      ASSERT_TRUE(code.has_value()) << "a service did not stop within 1 s: " << p->Stderr();
      EXPECT_EQ(*code, 0) << p->Stderr();
    }
  }

  static fs::path suite_dir_;
  fs::path dir_;
  int domain_ = 0;
  std::vector<std::unique_ptr<Process>> processes_;
  std::vector<std::string> names_;
};
fs::path PipelineTest::suite_dir_;

// A run whose volumes never come (no acquisition running): the robot controller tries each
// request the times it is told, then ends the run as failed on octcal/robot/run, and the
// operator's `calibrate --live` says so at once, with the robot's reason, instead of waiting
// for its own timeout.
TEST_F(PipelineTest, ARunWithoutVolumesEndsWithTheRobotsReason) {
  domain_ = testing::domains::kPipelineNoVolumes;
  const std::string run = (suite_dir_ / "run").string();
  Start("octcal-estimation", {});
  Process& robot = Start("octcal-robot", {"--dataset", run, "--acquisition-timeout", "1", "--retries", "1"});
  nlohmann::json live;
  EXPECT_EQ(Octcal({"calibrate", "--live", "--trajectory", "dataset", "--timeout", "120"}, &live, "live"), 1)
      << live.dump();
  // The robot's reason, not calibrate's own "no complete calibration within 120 s": it stopped on
  // the run's end, not on its timeout.
  const std::string status = live.value("status", "");
  EXPECT_NE(status.find("the robot controller ended run"), std::string::npos) << status;
  EXPECT_NE(status.find("(failed): move 0 was not acquired after 2 tries (no volume acquisition running)"),
            std::string::npos)
      << status;
  EXPECT_NE(robot.Stderr().find("run aborted"), std::string::npos) << robot.Stderr();
  ASSERT_NO_FATAL_FAILURE(StopAll());
}

// The distributed pipeline replaying a recorded run gives the offline `octcal calibrate` result:
// the same detections, corrections and solver on the same data, so to rounding (1e-9).
// A navigation subscriber started afterwards receives it at once, and a restarted estimator
// restores it from its state file.
TEST_F(PipelineTest, ReplayedRunGivesTheOfflineCalibrationAndLateJoinersGetIt) {
  domain_ = testing::domains::kPipelineReplayed;
  const std::string run = (suite_dir_ / "run").string();
  nlohmann::json offline;
  ASSERT_EQ(Octcal({"calibrate", run}, &offline, "offline"), 0);
  const std::string state = (dir_ / "state.json").string();
  const std::string session = (dir_ / "session.pb").string();
  // Without volumes: a volume subscriber of its own would let the acquisition write before the
  // tip detection has matched, and a volatile volume written then never reaches it.
  Process& recorder = Start("octcal-recorder", {"--out", session, "--no-volumes"});
  // Started in reverse pipeline order: they converge whatever the order.
  Process& estimation = Start("octcal-estimation", {"--state", state});
  Start("octcal-distortion", {"--model", run + "/dataset.json"});
  // Giving back each volume's pages of the acquisition's pool after reading it (what the
  // default does on a huge-page /dev/shm) changes no detection: the calibration equals the
  // offline one.
  Start("octcal-tip-detection", {"--release-volume-pages", "always"});
  Start("octcal-acquisition", {"--dataset", run});
  Start("octcal-robot", {"--dataset", run});
  nlohmann::json live;
  ASSERT_EQ(Octcal({"calibrate", "--live", "--trajectory", "dataset", "--timeout", "300"}, &live, "live"), 0)
      << live.dump();
  EXPECT_EQ(live.at("frames_used"), offline.at("frames_used"));
  EXPECT_LT((MatrixOf(live) - MatrixOf(offline)).cwiseAbs().maxCoeff(), 1e-9);

  nlohmann::json late;
  ASSERT_EQ(Octcal({"echo", "octcal/calibration/result", "--count", "1", "--timeout", "10"}, &late, "late"), 0);
  EXPECT_TRUE(late.at("complete").get<bool>());
  EXPECT_LT((MatrixOf(late) - MatrixOf(offline)).cwiseAbs().maxCoeff(), 1e-9);

  estimation.Signal(SIGTERM);
  ASSERT_EQ(estimation.WaitFor(1000ms).value_or(-1), 0);
  Start("octcal-estimation", {"--state", state});
  nlohmann::json restored;
  ASSERT_EQ(Octcal({"echo", "octcal/calibration/result", "--count", "1", "--timeout", "10"}, &restored, "restored"), 0);
  EXPECT_TRUE(restored.at("complete").get<bool>());
  EXPECT_LT((MatrixOf(restored) - MatrixOf(offline)).cwiseAbs().maxCoeff(), 1e-9);

  // Record, then replay the robot states and corrected tips into a fresh estimator on another
  // domain: the same calibration. Replay writes what only the robot and the distortion service
  // may write on a secured domain, so it runs on a bench domain in the open (docs/security.md).
  recorder.Signal(SIGINT);
  ASSERT_EQ(recorder.WaitFor(1000ms).value_or(-1), 0) << recorder.Stderr();
  StopAll();
  domain_ = testing::domains::kPipelineReplayedInTheOpen;
  Start("octcal-estimation", {"--no-security"});
  nlohmann::json replay;
  ASSERT_EQ(Octcal({"replay", session, "--no-security", "--rate", "0", "--topics",
                    "octcal/calibration/control,octcal/robot/state,octcal/tip/corrected"},
                   &replay, "replay"),
            0)
      << replay.dump();
  EXPECT_EQ(replay.at("topics").at("octcal/robot/state"), 31);
  EXPECT_EQ(replay.at("topics").at("octcal/tip/corrected"), 31);
  nlohmann::json replayed;
  ASSERT_EQ(Octcal({"echo", "octcal/calibration/result", "--no-security", "--count", "1", "--timeout", "10"}, &replayed,
                   "replayed"),
            0);
  EXPECT_TRUE(replayed.at("complete").get<bool>());
  EXPECT_LT((MatrixOf(replayed) - MatrixOf(live)).cwiseAbs().maxCoeff(), 1e-12);
  StopAll();
}

// The simulated world end to end: the calibration agrees with the hidden truth within its own
// predicted uncertainty, and a watch run raises the health alarm past a threshold it must
// exceed.
TEST_F(PipelineTest, SimulatedRunMatchesTheTruthAndWatchReportsHealth) {
  domain_ = testing::domains::kPipelineSimulated;
  const std::string truth_file = (dir_ / "truth.json").string();
  Start("octcal-robot", {"--size", "tiny", "--seed", "7", "--truth-out", truth_file});
  // 0.1 µm: far below any real error, so the watch must raise the alarm.
  Start("octcal-estimation", {"--health-threshold", "0.0001"});
  Start("octcal-distortion", {"--model", (suite_dir_ / "run" / "dataset.json").string()});  // the scanner's model
  Start("octcal-tip-detection", {});
  Start("octcal-acquisition", {"--size", "tiny", "--seed", "7"});
  nlohmann::json live;
  ASSERT_EQ(Octcal({"calibrate", "--live", "--timeout", "300"}, &live, "live"), 0) << live.dump();
  std::ifstream in(truth_file);
  const nlohmann::json truth = nlohmann::json::parse(in);
  // The robot reports a reference point tool_offset_mm from the tip (pure translations), so
  // the calibration maps OCT tips onto tip − offset.
  Eigen::Matrix4d M_true = MatrixOf(truth.at("X_RO"));
  for (int a = 0; a < 3; ++a) M_true(a, 3) -= truth.at("tool_offset_mm").at(a).get<double>();
  const Eigen::Matrix4d M = MatrixOf(live);
  // Error of the estimate at the true tip positions, against the predicted TRE (at 1 mm from the
  // centroid, farther than any tip of this 0.2 mm trajectory): an honest uncertainty covers it.
  double worst_mm = 0.0;
  for (const auto& f : truth.at("frames")) {
    const Eigen::Vector4d p(f.at("p_Tip_O_mm").at(0), f.at("p_Tip_O_mm").at(1), f.at("p_Tip_O_mm").at(2), 1.0);
    worst_mm = std::max(worst_mm, ((M - M_true) * p).head<3>().norm());
  }
  EXPECT_LT(worst_mm, live.at("predicted_tre_mm").get<double>()) << "worst error " << worst_mm << " mm";
  EXPECT_GE(live.at("frames_used").get<int>(), 20);

  nlohmann::json health;
  ASSERT_EQ(Octcal({"calibrate", "--live", "--watch", "--trajectory", "2", "--timeout", "300"}, &health, "watch"), 0)
      << health.dump();
  EXPECT_TRUE(health.at("alarm").get<bool>());
  EXPECT_GE(health.at("pairs_checked").get<int>(), 20);
  // The watch error is a held-out error: above the threshold, within a few tiny-volume voxels.
  EXPECT_GT(health.at("running_error_mm").get<double>(), 0.0001);
  EXPECT_LT(health.at("running_error_mm").get<double>(), 0.1);
  // The drift tracker of the watch: started on the calibration's pairs, each watch pair scored
  // by the tracked calibration before it (held out as well: above 0.1 µm, within 0.1 mm).
  EXPECT_EQ(health.at("tracking").get<std::string>(), "alarm");
  ASSERT_FALSE(health.at("prequential_error_mm").is_null()) << health.dump();
  EXPECT_GT(health.at("prequential_error_mm").get<double>(), 0.0001);
  EXPECT_LT(health.at("prequential_error_mm").get<double>(), 0.1);
  EXPECT_GT(health.at("predicted_error_mm").get<double>(), 0.0);
  StopAll();
}

}  // namespace
}  // namespace octcal
