// Recording and replay of volumes (issue #22): the live pipeline's volumes recorded by
// octcal-recorder (zstd-compressed) and replayed by `octcal replay --rate 0` into a fresh tip
// detection give the live run's tips to the last digit, at tiny and small size; a truncated
// session fails with one line naming the file and the record.

#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "tests/calibration_json.h"
#include "tests/domains.h"
#include "tests/process.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;
using testing::Process;
using namespace std::chrono_literals;

const std::string kServices = OCTCAL_SERVICES_DIR;
const std::string kOctcal = OCTCAL_BINARY;
constexpr int kFrames = 31;  // trajectory #1

class ReplayTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override { dir_ = testing::FreshTempDir("octcal_replay_test_" + GetParam()); }
  void TearDown() override {
    if (HasFailure()) testing::PrintStderrTails(processes_, names_);
    processes_.clear();  // kills what still runs
    fs::remove_all(dir_);
  }

  Process& Start(const std::string& binary, std::vector<std::string> args, int domain) {
    args.insert(args.begin(), binary.rfind("octcal-", 0) == 0 ? kServices + "/" + binary : kOctcal);
    args.push_back("--domain");
    args.push_back(std::to_string(domain));
    const std::string name = binary + std::to_string(processes_.size());
    processes_.push_back(std::make_unique<Process>(args, (dir_ / name).string()));
    names_.push_back(name + " on domain " + std::to_string(domain));
    return *processes_.back();
  }
  int Octcal(std::vector<std::string> args, int domain, nlohmann::json* result, const std::string& log) {
    args.insert(args.begin(), kOctcal);
    for (const std::string& a : std::vector<std::string>{"--domain", std::to_string(domain), "--json"})
      args.push_back(a);
    std::string out;
    const int code = testing::RunToEnd(args, (dir_ / log).string(), &out);
    if (!out.empty()) *result = testing::FirstLineJson(out, log);
    return code;
  }
  // Waits (up to 30 s) until `topic` has at least `readers` readers on the domain, so that a
  // volatile volume written afterwards reaches every one of them.
  void WaitForReaders(int domain, const std::string& topic, int readers) {
    for (int attempt = 0; attempt < 30; ++attempt) {
      nlohmann::json topics;
      ASSERT_EQ(Octcal({"topics", "--wait", "1"}, domain, &topics, "topics"), 0);
      for (const auto& t : topics.at("topics")) {
        if (t.at("name") == topic && t.at("readers").get<int>() >= readers) return;
      }
    }
    FAIL() << topic << " never had " << readers << " readers on domain " << domain;
  }
  // The tips an `octcal echo` process printed, in order.
  static std::vector<nlohmann::json> Tips(const Process& echo) {
    std::vector<nlohmann::json> tips;
    std::istringstream lines(echo.Stdout());
    for (std::string line; std::getline(lines, line);) {
      if (!line.empty()) tips.push_back(testing::LineJson(line, "echo"));
    }
    return tips;
  }
  void Stop(Process& p) {
    p.Signal(SIGINT);
    const auto code = p.WaitFor(5000ms);
    ASSERT_TRUE(code.has_value()) << "did not stop within 5 s: " << p.Stderr();
    EXPECT_EQ(*code, 0) << p.Stderr();
  }

  fs::path dir_;
  std::vector<std::unique_ptr<Process>> processes_;
  std::vector<std::string> names_;
};

TEST_P(ReplayTest, ReplayedVolumesGiveTheLiveTips) {
  const std::string size = GetParam();
  const int live_domain = testing::domains::kReplay + (size == "tiny" ? 0 : 3), replay_domain = live_domain + 1;
  const std::string run = (dir_ / "run").string();
  std::string out;
  ASSERT_EQ(testing::RunToEnd({kOctcal, "simulate", run, "--size", size, "--seed", "5", "--json"},
                              (dir_ / "simulate").string(), &out),
            0)
      << out;
  const std::string session = (dir_ / "session.pb").string();

  // Live: the recorder and the tip detection both read the volumes, the echo the tips.
  Process& recorder = Start("octcal-recorder", {"--out", session}, live_domain);
  Process& live_tips =
      Start("echo", {"echo", "octcal/tip/raw", "--count", std::to_string(kFrames), "--timeout", "240"}, live_domain);
  Start("octcal-estimation", {}, live_domain);
  Start("octcal-distortion", {"--model", run + "/dataset.json"}, live_domain);
  Start("octcal-tip-detection", {}, live_domain);
  ASSERT_NO_FATAL_FAILURE(WaitForReaders(live_domain, "octcal/oct/volume", 2));
  // The recorder's reader may match the acquisition's writer after the tip detection's: without
  // waiting for both, the first volumes went to the detection only (23 of 31 recorded, once).
  Start("octcal-acquisition", {"--dataset", run, "--volume-readers", "2"}, live_domain);
  Start("octcal-robot", {"--dataset", run}, live_domain);
  nlohmann::json live;
  ASSERT_EQ(Octcal({"calibrate", "--live", "--trajectory", "dataset", "--timeout", "240"}, live_domain, &live, "live"),
            0)
      << live.dump();
  ASSERT_EQ(live_tips.WaitFor(60s).value_or(-1), 0) << live_tips.Stderr();
  ASSERT_NO_FATAL_FAILURE(Stop(recorder));
  const std::vector<nlohmann::json> expected = Tips(live_tips);
  ASSERT_EQ(expected.size(), static_cast<std::size_t>(kFrames));
  EXPECT_NE(recorder.Stderr().find("recorded "), std::string::npos) << recorder.Stderr();

  // Replay: only the volumes, as fast as a fresh tip detection takes them, with the identity of
  // the acquisition (DDS Security: the one role that may write volumes).
  Start("octcal-distortion", {"--model", run + "/dataset.json"}, replay_domain);
  Start("octcal-tip-detection", {}, replay_domain);
  Process& replay_tips = Start("echo", {"echo", "octcal/tip/raw", "--timeout", "240"}, replay_domain);
  ASSERT_NO_FATAL_FAILURE(WaitForReaders(replay_domain, "octcal/tip/raw", 2));  // the distortion and the echo
  nlohmann::json replay;
  ASSERT_EQ(
      Octcal({"replay", session, "--rate", "0", "--topics", "octcal/oct/volume", "--security-role", "acquisition"},
             replay_domain, &replay, "replay"),
      0)
      << replay.dump();
  EXPECT_TRUE(replay.at("topics_without_subscribers").empty()) << replay.dump();
  // Every volume the recorder got: the live tips' and, when the robot visited a move again, that
  // move's first one too. A volatile reader that matched a writer a moment after the writer
  // matched it skips what was written in between (docs/known-issues.md): the live detection's
  // first volume (the robot then visits that move again) or the replayed detection's.
  const int replayed = replay.at("topics").at("octcal/oct/volume").get<int>();
  EXPECT_GE(replayed, kFrames) << replay.dump();
  std::vector<nlohmann::json> tips = Tips(replay_tips);
  for (auto last_growth = std::chrono::steady_clock::now();
       static_cast<int>(tips.size()) < replayed && std::chrono::steady_clock::now() - last_growth < 15s;) {
    std::this_thread::sleep_for(100ms);
    const std::size_t before = tips.size();
    tips = Tips(replay_tips);
    if (tips.size() > before) last_growth = std::chrono::steady_clock::now();
  }
  ASSERT_NO_FATAL_FAILURE(Stop(replay_tips));
  EXPECT_GE(static_cast<int>(tips.size()), replayed - 1) << replay_tips.Stderr() << "\nreplay: " << replay.dump();
  // The same voxels through the same detector and model: the same doubles, bit for bit (the
  // JSON prints them to round-trip precision), for every volume both detections saw.
  std::map<std::uint64_t, nlohmann::json> live_by_volume;
  for (const nlohmann::json& t : expected) live_by_volume.emplace(t.at("volume_time_ns").get<std::uint64_t>(), t);
  int found = 0, compared = 0;
  for (const nlohmann::json& t : tips) {
    const auto it = live_by_volume.find(t.at("volume_time_ns").get<std::uint64_t>());
    if (it == live_by_volume.end()) continue;  // a volume the live detection skipped
    const nlohmann::json& live_tip = it->second;
    ++compared;
    EXPECT_EQ(t.at("header").at("move_id"), live_tip.at("header").at("move_id")) << live_tip.dump();
    EXPECT_EQ(t.at("status"), live_tip.at("status")) << live_tip.dump();
    EXPECT_EQ(t.at("tip_mm"), live_tip.at("tip_mm")) << live_tip.dump();
    EXPECT_EQ(t.at("tip_raw_mm"), live_tip.at("tip_raw_mm")) << live_tip.dump();
    found += t.at("status") == "ok";
  }
  // At most one volume skipped by each detection.
  EXPECT_GE(compared, kFrames - 1) << replay_tips.Stdout();
  // Most frames must give a tip, or the comparison proves little; tiny volumes (the needle's
  // section a few voxels across) refuse a few of them, in the live run and the replay alike.
  EXPECT_GE(found, kFrames * 3 / 4) << "a replay of refusals proves little";

  // A session cut inside a volume's record: one line naming the file and the record.
  const std::string cut = (dir_ / "cut.pb").string();
  fs::copy_file(session, cut);
  fs::resize_file(cut, fs::file_size(cut) / 2);
  nlohmann::json failed;
  EXPECT_NE(Octcal({"replay", cut, "--rate", "0", "--wait", "0", "--topics", "octcal/oct/volume", "--security-role",
                    "acquisition"},
                   live_domain + 2, &failed, "cut"),
            0);
  const std::string status = failed.value("status", "");
  EXPECT_EQ(status.rfind(cut + ": record ", 0), 0) << status;
  EXPECT_NE(status.find("truncated"), std::string::npos) << status;
}

INSTANTIATE_TEST_SUITE_P(Sizes, ReplayTest, ::testing::Values("tiny", "small"),
                         [](const ::testing::TestParamInfo<std::string>& param) { return param.param; });

}  // namespace
}  // namespace octcal
