// The tip detection's live mode for 4D-OCT (issue #22 item 4), with real processes and tiny
// volumes: a writer (burst_writer_helper) writes volumes as fast as it is let.
//
// Whether the writer is held by the detection is tested against a detection that is blocked, not
// one that is merely slower than the writer (a speed ratio that a loaded machine can invert): the
// tip detection waits for the distortion model (--model-wait) before it takes a volume, and the
// model comes (octcal-distortion --model) only when the test publishes it. A writer held by the
// detection can then write no more than the histories hold (at most 3: a volume taken, one in the
// reader's history, one in the writer's); one that is not held writes its whole burst.
// - Lossless default: the blocked detection holds the writer; released, it loses no volume.
// - `--latest`: the writer writes its whole first burst while the detection is blocked; released,
//   the detection reports the newest volume; during a second burst, with the detection running,
//   every tip it reports is of a whole volume: each volume is one of a simulated run's frames,
//   and its tip must be, to the last digit, the one the lossless detection found on that frame
//   (a volume torn by a reused pool slot would give another tip, or must be reported as "volume
//   overwritten").

#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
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
constexpr int kCount = 60;  // volumes per burst, volume m being frame m mod kFrames
// The most volumes a writer held by a blocked detection gets out: the one the detection took,
// one in its reader's history, one in the writer's (deploy/fastdds_profiles.xml, octcal_volumes).
constexpr int kHeldAtMost = 3;

// Waits up to `timeout` for `done`; its last answer.
bool WaitUntil(const std::function<bool()>& done, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() > deadline) return done();
    std::this_thread::sleep_for(20ms);
  }
  return true;
}

int Written(const Process& writer) {
  std::istringstream lines(writer.Stdout());
  int written = 0;
  for (std::string line; std::getline(lines, line);) written += line.rfind("wrote ", 0) == 0;
  return written;
}

bool HasTipOf(const Process& echo, int move) {
  return echo.Stdout().find("\"move_id\":" + std::to_string(move) + ",") != std::string::npos;
}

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

  // The processes of one run on one domain: the tip detection (with `extra` flags), which waits
  // for the distortion model as long as it takes, an echo of its tips and, once both matched, the
  // writer, which writes `bursts` bursts of kCount volumes.
  struct Run {
    int domain = 0;
    std::string log;
    std::unique_ptr<Process> detection, echo, writer, model;
  };
  static void Start(Run* run, int domain, const std::vector<std::string>& extra, const std::string& name, int bursts) {
    run->domain = domain;
    run->log = (dir_ / name).string();
    const std::string d = std::to_string(domain);
    std::vector<std::string> detection_args{kServices + "/octcal-tip-detection", "--model-wait", "3600", "--domain", d};
    detection_args.insert(detection_args.end(), extra.begin(), extra.end());
    run->detection = std::make_unique<Process>(detection_args, run->log + "_detection");
    run->echo = std::make_unique<Process>(std::vector<std::string>{kOctcal, "echo", "octcal/tip/raw", "--domain", d},
                                          run->log + "_echo");
    ASSERT_TRUE(WaitForReaders(domain, "octcal/oct/volume", 1) && WaitForReaders(domain, "octcal/tip/raw", 1))
        << "the detection or the echo never matched on domain " << domain;
    run->writer = std::make_unique<Process>(
        std::vector<std::string>{kWriter, d, (dir_ / "run").string(), std::to_string(kCount), std::to_string(bursts)},
        run->log + "_writer");
  }
  // Publishes the distortion model (the simulated run's): the detection stops waiting for it.
  static void Release(Run* run) {
    run->model = std::make_unique<Process>(
        std::vector<std::string>{kServices + "/octcal-distortion", "--model", (dir_ / "run" / "dataset.json").string(),
                                 "--domain", std::to_string(run->domain)},
        run->log + "_model");
  }
  // Waits (up to 120 s) for the tip of `move`, then stops every process and collects the tips.
  static Outcome Finish(Run* run, int move) {
    Outcome outcome;
    EXPECT_TRUE(WaitUntil([&] { return HasTipOf(*run->echo, move); }, 120s)) << "no tip of move " << move;
    std::this_thread::sleep_for(200ms);  // anything published after that tip shows up too
    run->echo->Signal(SIGINT);
    run->echo->WaitFor(5s);
    std::istringstream lines(run->echo->Stdout());
    for (std::string line; std::getline(lines, line);) {
      if (!line.empty()) outcome.tips.push_back(testing::LineJson(line, "octcal echo"));
    }
    outcome.writer_out = run->writer->Stdout();
    outcome.writer_err = run->writer->Stderr();
    run->writer->Signal(SIGTERM);
    EXPECT_EQ(run->writer->WaitFor(10s), std::optional<int>(0)) << outcome.writer_err;
    run->detection->Signal(SIGINT);
    EXPECT_EQ(run->detection->WaitFor(10s), std::optional<int>(0)) << "the detection did not stop cleanly";
    outcome.detection_err = run->detection->Stderr();
    if (run->model) {
      run->model->Signal(SIGINT);
      run->model->WaitFor(10s);
    }
    return outcome;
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

TEST_F(LiveModeTest, LosslessDefaultHoldsTheWriterAndLosesNoVolume) {
  Run run;
  Start(&run, testing::domains::kLiveMode, {}, "lossless", 1);
  ASSERT_TRUE(WaitUntil([&] { return Written(*run.writer) > 0; }, 60s)) << run.writer->Stderr();
  // Time enough for a writer that is not held to write its whole burst (the live mode's needs a
  // fraction of it); a held one gets no further than kHeldAtMost however long it is given.
  std::this_thread::sleep_for(3s);
  EXPECT_LE(Written(*run.writer), kHeldAtMost) << "the blocked detection did not hold the writer";
  EXPECT_TRUE(run.echo->Stdout().empty()) << "the detection was not blocked: " << run.echo->Stdout().substr(0, 500);
  Release(&run);
  const Outcome outcome = Finish(&run, kCount - 1);
  ASSERT_NE(outcome.writer_out.find("done"), std::string::npos) << outcome.writer_err;
  ASSERT_EQ(outcome.tips.size(), static_cast<std::size_t>(kCount)) << outcome.detection_err.substr(0, 3000);
  for (int m = 0; m < kCount; ++m) {
    EXPECT_EQ(Move(outcome.tips[m]), m);
    EXPECT_NE(outcome.tips[m].at("status"), "volume overwritten") << m;
  }
  int found = 0;
  for (const auto& [frame, what] : TipsByFrame(outcome)) found += what.at("status") == "ok";
  EXPECT_GE(found, kFrames / 2) << "frames that give no tip prove little";
}

TEST_F(LiveModeTest, LatestNeverHoldsTheWriterAndReportsOnlyWholeVolumes) {
  Run reference;
  Start(&reference, testing::domains::kLiveMode + 1, {}, "reference", 1);
  Release(&reference);
  const std::map<int, nlohmann::json> expected = TipsByFrame(Finish(&reference, kCount - 1));
  ASSERT_EQ(expected.size(), static_cast<std::size_t>(kFrames));

  Run run;
  Start(&run, testing::domains::kLiveMode + 2, {"--latest"}, "latest", 2);
  // The detection is blocked: the writer must still write its whole burst.
  EXPECT_TRUE(WaitUntil([&] { return run.writer->Stdout().find("burst 1 done") != std::string::npos; }, 30s))
      << "the blocked detection held the writer: " << Written(*run.writer) << " of " << kCount << " written. "
      << run.writer->Stderr();
  ASSERT_TRUE(run.echo->Stdout().empty()) << "the detection was not blocked: " << run.echo->Stdout().substr(0, 500);
  Release(&run);
  // Released, it detects the newest (the writer is idle till the second burst).
  EXPECT_TRUE(WaitUntil([&] { return HasTipOf(*run.echo, kCount - 1); }, 60s)) << "the newest volume not detected";
  run.writer->Signal(SIGUSR1);  // the second burst, the detection running
  const Outcome outcome = Finish(&run, 2 * kCount - 1);
  ASSERT_NE(outcome.writer_out.find("done"), std::string::npos) << outcome.writer_err;
  ASSERT_FALSE(outcome.tips.empty()) << outcome.detection_err.substr(0, 3000);

  int first_burst = 0, whole = 0;
  for (std::size_t k = 0; k < outcome.tips.size(); ++k) {
    const int m = Move(outcome.tips[k]);
    first_burst += m < kCount;
    if (k > 0) {
      EXPECT_GT(m, Move(outcome.tips[k - 1])) << "tips out of order or repeated";
    }
    if (outcome.tips[k].at("status") == "volume overwritten") continue;  // dropped, reported
    ++whole;
    const nlohmann::json what{{"status", outcome.tips[k].at("status")},
                              {"tip_raw_mm", outcome.tips[k].at("tip_raw_mm")}};
    EXPECT_EQ(what, expected.at(m % kFrames)) << "move " << m << ": not the tip of its own voxels";
  }
  // Of the first burst only the newest (and a volume taken before the wait, were one taken).
  EXPECT_LE(first_burst, 2) << "the detection got volumes that a KEEP_LAST 1 history had replaced";
  // The newest volume of each burst was left alone by the idle writer: whole, and detected.
  for (const int newest : {kCount - 1, 2 * kCount - 1}) {
    bool detected = false;
    for (const auto& tip : outcome.tips) detected |= Move(tip) == newest && tip.at("status") != "volume overwritten";
    EXPECT_TRUE(detected) << "move " << newest << ", the newest of its burst, has no tip of a whole volume";
  }
  EXPECT_GE(whole, 2);
  EXPECT_NE(outcome.detection_err.find("skipped"), std::string::npos) << "the skips are not logged";
}

}  // namespace
}  // namespace octcal
