// Fault tests (docs/faults.md): each service of the pipeline killed with SIGKILL in the middle of
// a run (trajectory #1 of a recorded tiny dataset, replayed) and started again. The run completes
// with the calibration of the offline `octcal calibrate` on the same data — the same pairs, none
// lost and none counted twice, so equal to rounding (1e-9) — and the killed process leaves no
// shared-memory segment or data-sharing pool behind.

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <regex>
#include <set>
#include <string>
#include <thread>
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
const std::vector<std::string> kPipeline = {"octcal-estimation", "octcal-distortion", "octcal-tip-detection",
                                            "octcal-acquisition", "octcal-robot"};

// The /dev/shm files a process maps: the data-sharing pools of its writers and of the writers
// it reads.
std::set<std::string> SharedMemoryFilesOf(pid_t pid) {
  std::set<std::string> files;
  std::ifstream maps("/proc/" + std::to_string(pid) + "/maps");
  const std::regex shm("(/dev/shm/\\S+)");
  std::smatch m;
  for (std::string line; std::getline(maps, line);) {
    if (std::regex_search(line, m, shm)) files.insert(m[1]);
  }
  return files;
}

class KillRestartTest : public ::testing::TestWithParam<std::string> {
 protected:
  static void SetUpTestSuite() {
    suite_dir_ = testing::FreshTempDir("octcal_kill_restart_test");
    std::string out;
    ASSERT_EQ(testing::RunToEnd(
                  {kOctcal, "simulate", (suite_dir_ / "run").string(), "--size", "tiny", "--seed", "5", "--json"},
                  (suite_dir_ / "simulate").string(), &out),
              0)
        << out;
    ASSERT_EQ(testing::RunToEnd({kOctcal, "calibrate", (suite_dir_ / "run").string(), "--json"},
                                (suite_dir_ / "offline").string(), &out),
              0)
        << out;
    offline_ = testing::FirstLineJson(out, "offline calibrate");
  }
  static void TearDownTestSuite() { fs::remove_all(suite_dir_); }

  void SetUp() override {
    dir_ = suite_dir_ / GetParam();
    fs::create_directories(dir_);
    const std::string run = (suite_dir_ / "run").string();
    // The robot settles 0.2 s a move, so that the kill falls inside the run, and waits 5 s for
    // the last tips before it visits the moves without one again.
    args_ = {{"octcal-estimation", {"--state", (dir_ / "state.json").string()}},
             {"octcal-distortion", {"--model", run + "/dataset.json"}},
             {"octcal-tip-detection", {}},
             {"octcal-acquisition", {"--dataset", run}},
             {"octcal-robot", {"--dataset", run, "--settle", "0.2", "--tip-wait", "5"}}};
  }
  void TearDown() override {
    if (HasFailure()) testing::PrintStderrTails(processes_, names_);
    processes_.clear();  // kills what still runs
  }

  Process& Start(const std::string& service, std::vector<std::string> args) {
    args.insert(args.begin(), service.rfind("octcal-", 0) == 0 ? kServices + "/" + service : kOctcal);
    args.push_back("--domain");
    args.push_back(std::to_string(domain_));
    const std::string name = service + std::to_string(processes_.size());
    processes_.push_back(std::make_unique<Process>(args, (dir_ / name).string()));
    names_.push_back(name);
    return *processes_.back();
  }

  static fs::path suite_dir_;
  static nlohmann::json offline_;
  fs::path dir_;
  int domain_ = 0;
  std::map<std::string, std::vector<std::string>> args_;
  std::vector<std::unique_ptr<Process>> processes_;
  std::vector<std::string> names_;
};
fs::path KillRestartTest::suite_dir_;
nlohmann::json KillRestartTest::offline_;

TEST_P(KillRestartTest, TheRunCompletesWithTheUninterruptedCalibration) {
  const std::string victim = GetParam();
  domain_ = testing::domains::kKillRestart +
            static_cast<int>(std::find(kPipeline.begin(), kPipeline.end(), victim) - kPipeline.begin());
  std::map<std::string, Process*> services;
  for (const std::string& s : kPipeline) services[s] = &Start(s, args_.at(s));
  Process& live = Start("octcal", {"calibrate", "--live", "--trajectory", "dataset", "--timeout", "240", "--json"});

  // The kill: once the estimator has paired move 10 (of 31).
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  while (services.at("octcal-estimation")->Stderr().find(" move 10: ") == std::string::npos) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << "the estimator never paired move 10";
    ASSERT_TRUE(live.Running()) << live.Stdout() << live.Stderr();
    std::this_thread::sleep_for(20ms);
  }
  Process& killed = *services.at(victim);
  // Shared memory is the volumes' data-sharing pools alone (every other sample goes by UDP):
  // the acquisition's, mapped by the tip detection too.
  const std::set<std::string> shm = SharedMemoryFilesOf(killed.pid());
  if (victim == "octcal-acquisition" || victim == "octcal-tip-detection") {
    ASSERT_FALSE(shm.empty()) << "the victim maps no volume pool: nothing to check";
  }
  killed.Signal(SIGKILL);
  ASSERT_EQ(killed.WaitFor(5000ms).value_or(-1), 128 + SIGKILL);
  Start(victim, args_.at(victim));

  ASSERT_EQ(live.WaitFor(240s).value_or(-1), 0) << live.Stdout() << live.Stderr();
  const std::string out = live.Stdout();
  const nlohmann::json result = testing::FirstLineJson(out, "calibrate --live");
  EXPECT_TRUE(result.at("complete").get<bool>());
  EXPECT_EQ(result.at("frames_used"), offline_.at("frames_used"));
  EXPECT_LT((MatrixOf(result) - MatrixOf(offline_)).cwiseAbs().maxCoeff(), 1e-9);

  for (auto& p : processes_) {
    if (!p->Running()) continue;
    p->Signal(SIGINT);
    EXPECT_EQ(p->WaitFor(15000ms).value_or(-1), 0) << p->Stderr();
  }
  // What the killed process mapped is gone once the others stopped: its writers' pools (small
  // samples use no data sharing; volume pools are the acquisition's).
  for (const std::string& f : shm) EXPECT_FALSE(fs::exists(f)) << f << " of the killed " << victim << " is left";
}

INSTANTIATE_TEST_SUITE_P(EveryService, KillRestartTest, ::testing::ValuesIn(kPipeline),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           std::string name = info.param.substr(7);  // after "octcal-"
                           name.erase(std::remove(name.begin(), name.end(), '-'), name.end());
                           return name;
                         });

}  // namespace
}  // namespace octcal
