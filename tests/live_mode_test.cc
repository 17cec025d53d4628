// The tip detection's live mode for 4D-OCT (issue #22 item 4), with real processes and tiny
// volumes: a writer (burst_writer_helper) writes volumes as fast as it is let, faster than the
// detection takes them. With `--latest` the writer is never held, the detection skips to newer
// volumes and reports the newest, and every tip it reports is of a whole volume: each volume is
// one of a simulated run's frames, and its tip must be, to the last digit, the one the lossless
// detection found on that frame (a volume torn by a reused pool slot would give another tip, or
// must be reported as "volume overwritten"). The lossless default, under the same writer,
// loses none.

#include <signal.h>
#include <unistd.h>

#include <filesystem>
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
using namespace std::chrono_literals;
using testing::Process;

const std::string kServices = OCTCAL_SERVICES_DIR;
const std::string kOctcal = OCTCAL_BINARY;
const std::string kWriter = OCTCAL_BURST_WRITER_HELPER;
constexpr int kFrames = 6;  // distinct frames (needle poses), so that a tip names its frame
constexpr int kCount = 60;  // volumes written, frame m mod kFrames

struct Outcome {
  std::vector<nlohmann::json> tips;  // in the order published
  std::string writer_out, writer_err, detection_err;
};

class LiveModeTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / ("octcal_live_mode_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::string out;
    ASSERT_EQ(testing::RunToEnd({kOctcal, "simulate", (dir_ / "run").string(), "--size", "tiny", "--trajectory",
                                 "random", "--frames", std::to_string(kFrames), "--seed", "3", "--json"},
                                (dir_ / "simulate").string(), &out),
              0)
        << out;
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }

  // Waits (up to 30 s) until `topic` has at least `readers` readers on the domain.
  static bool WaitForReaders(int domain, const std::string& topic, int readers) {
    for (int attempt = 0; attempt < 30; ++attempt) {
      std::string out;
      testing::RunToEnd({kOctcal, "topics", "--wait", "1", "--domain", std::to_string(domain), "--json"},
                        (dir_ / "topics").string(), &out);
      const nlohmann::json topics = testing::FirstLineJson(out, "octcal topics");
      if (!topics.is_object()) return false;
      for (const auto& t : topics.at("topics")) {
        if (t.at("name") == topic && t.at("readers").get<int>() >= readers) return true;
      }
    }
    return false;
  }

  // The tip detection (with `extra` flags) and an echo of its tips; the writer writes kCount
  // volumes; returns once the tip of the last volume came (or after 120 s).
  static Outcome Detect(int domain, const std::vector<std::string>& extra, const std::string& name) {
    const std::string d = std::to_string(domain), log = (dir_ / name).string();
    std::vector<std::string> detection_args{kServices + "/octcal-tip-detection", "--model-wait", "0", "--domain", d};
    detection_args.insert(detection_args.end(), extra.begin(), extra.end());
    Process detection(detection_args, log + "_detection");
    Process echo({kOctcal, "echo", "octcal/tip/raw", "--domain", d}, log + "_echo");
    Outcome run;
    if (!WaitForReaders(domain, "octcal/oct/volume", 1) || !WaitForReaders(domain, "octcal/tip/raw", 1)) {
      ADD_FAILURE() << "the detection or the echo never matched on domain " << domain;
      return run;
    }
    Process writer({kWriter, d, (dir_ / "run").string(), std::to_string(kCount)}, log + "_writer");
    const std::string last = "\"move_id\":" + std::to_string(kCount - 1) + ",";
    const auto deadline = std::chrono::steady_clock::now() + 120s;
    while (echo.Stdout().find(last) == std::string::npos && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(20ms);
    }
    std::this_thread::sleep_for(200ms);  // anything published after the last volume's tip shows up too
    echo.Signal(SIGINT);
    echo.WaitFor(5s);
    std::istringstream lines(echo.Stdout());
    for (std::string line; std::getline(lines, line);) {
      if (!line.empty()) run.tips.push_back(testing::LineJson(line, "octcal echo"));
    }
    run.writer_out = writer.Stdout();
    run.writer_err = writer.Stderr();
    writer.Signal(SIGTERM);
    EXPECT_EQ(writer.WaitFor(10s), std::optional<int>(0)) << run.writer_err;
    detection.Signal(SIGINT);
    EXPECT_EQ(detection.WaitFor(10s), std::optional<int>(0)) << "the detection did not stop cleanly";
    run.detection_err = detection.Stderr();
    return run;
  }

  static int Move(const nlohmann::json& tip) { return tip.at("header").at("move_id").get<int>(); }

  static fs::path dir_;
};
fs::path LiveModeTest::dir_;

// What the detection found on each frame, from a lossless run (every volume, none overwritten).
std::map<int, nlohmann::json> TipsByFrame(const Outcome& run) {
  std::map<int, nlohmann::json> by_frame;
  for (const auto& tip : run.tips) {
    const int frame = tip.at("header").at("move_id").get<int>() % kFrames;
    nlohmann::json what{{"status", tip.at("status")}, {"tip_raw_mm", tip.at("tip_raw_mm")}};
    const auto it = by_frame.emplace(frame, what).first;
    // The detector is deterministic: the same voxels give the same doubles.
    EXPECT_EQ(it->second, what) << "frame " << frame << " gave two different tips";
  }
  return by_frame;
}

TEST_F(LiveModeTest, LosslessDefaultLosesNoVolume) {
  const Outcome run = Detect(testing::domains::kLiveMode, {}, "lossless");
  ASSERT_NE(run.writer_out.find("done"), std::string::npos) << run.writer_err;
  ASSERT_EQ(run.tips.size(), static_cast<std::size_t>(kCount)) << run.detection_err.substr(0, 3000);
  for (int m = 0; m < kCount; ++m) {
    EXPECT_EQ(Move(run.tips[m]), m);
    EXPECT_NE(run.tips[m].at("status"), "volume overwritten") << m;
  }
  int found = 0;
  for (const auto& [frame, what] : TipsByFrame(run)) found += what.at("status") == "ok";
  EXPECT_GE(found, kFrames / 2) << "frames that give no tip prove little";
}

TEST_F(LiveModeTest, LatestSkipsToTheNewestAndReportsOnlyWholeVolumes) {
  const std::map<int, nlohmann::json> expected = TipsByFrame(Detect(testing::domains::kLiveMode + 1, {}, "reference"));
  ASSERT_EQ(expected.size(), static_cast<std::size_t>(kFrames));

  const Outcome run = Detect(testing::domains::kLiveMode + 2, {"--latest"}, "latest");
  // The writer was never held: it wrote every volume, though the detection took only some.
  ASSERT_NE(run.writer_out.find("done"), std::string::npos) << run.writer_err;
  ASSERT_FALSE(run.tips.empty()) << run.detection_err.substr(0, 3000);
  EXPECT_EQ(Move(run.tips.back()), kCount - 1) << "the newest volume must be detected";
  // A tiny volume is written (one copy into the pool) several times faster than it is detected
  // (the figures are in docs/streaming.md): the detection must have skipped volumes. (If this
  // fails, the writer was held by the detection.)
  EXPECT_LT(run.tips.size(), static_cast<std::size_t>(kCount)) << "no volume was skipped";
  int whole = 0;
  for (std::size_t k = 0; k < run.tips.size(); ++k) {
    const int m = Move(run.tips[k]);
    if (k > 0) {
      EXPECT_GT(m, Move(run.tips[k - 1])) << "tips out of order or repeated";
    }
    if (run.tips[k].at("status") == "volume overwritten") continue;  // dropped, reported
    ++whole;
    const nlohmann::json what{{"status", run.tips[k].at("status")}, {"tip_raw_mm", run.tips[k].at("tip_raw_mm")}};
    EXPECT_EQ(what, expected.at(m % kFrames)) << "move " << m << ": not the tip of its own voxels";
  }
  EXPECT_GE(whole, 2) << "nearly every volume overwritten: the live mode detected almost nothing";
  EXPECT_NE(run.detection_err.find("skipped"), std::string::npos) << "the skips are not logged";
}

}  // namespace
}  // namespace octcal
