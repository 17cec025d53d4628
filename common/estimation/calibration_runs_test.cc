// A calibration run's logic on synthetic pairs with a known transform: pairing in any order,
// nothing counted twice, completeness, online estimates, the watch's health, and the state.

#include "common/estimation/calibration_runs.h"

#include <algorithm>
#include <random>
#include <vector>

#include <gtest/gtest.h>

namespace octcal {
namespace {

// A known robot ← OCT transform and a 31-move track in the OCT frame (3D, not degenerate).
struct Truth {
  Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  Eigen::Vector3d T{12.0, -3.5, 40.0};
  Eigen::Vector3d p_O(int move) const {
    return Eigen::Vector3d(1.5 + 0.02 * (move % 11), 1.5 + 0.02 * ((move / 3) % 7), 1.0 + 0.015 * ((move / 7) % 5));
  }
};

RobotReport Robot(const Truth& t, std::uint32_t run, std::uint32_t move, std::uint32_t moves, bool watch = false,
                  const Eigen::Vector3d& offset_mm = Eigen::Vector3d::Zero()) {
  RobotReport r;
  r.run_id = run;
  r.move_id = move;
  r.position_mm = t.R * t.p_O(static_cast<int>(move)) + t.T + offset_mm;
  r.move_count = moves;
  r.watch_run = watch;
  return r;
}

TipReport Tip(const Truth& t, std::uint32_t run, std::uint32_t move, DetectionStatus status = DetectionStatus::kOk) {
  TipReport tip;
  tip.run_id = run;
  tip.move_id = move;
  tip.status = status;
  tip.p_Tip_O_mm = t.p_O(static_cast<int>(move));
  return tip;
}

CalibrationRunsOptions Options() {
  CalibrationRunsOptions o;
  o.registration.method = RegistrationMethod::kSvdt;
  o.min_pairs = 6;
  o.health_threshold_mm = 0.005;
  o.health_window = 5;
  return o;
}

// Feeds every move's halves in a shuffled order, with every robot report and every tip sent
// twice (as a restarted peer or a late-joining durable reader would): the run completes once,
// its pairs counted once, and equals the registration of the pairs themselves.
TEST(CalibrationRunsTest, PairsInAnyOrderAreCountedOnceAndComplete) {
  const Truth t;
  CalibrationRuns runs(Options());
  std::vector<std::pair<bool, std::uint32_t>> events;  // (robot?, move)
  for (std::uint32_t m = 0; m < 31; ++m) {
    for (int copy = 0; copy < 2; ++copy) {
      events.emplace_back(true, m);
      events.emplace_back(false, m);
    }
  }
  std::shuffle(events.begin(), events.end(), std::mt19937(3));
  int completions = 0, online = 0;
  std::optional<RunProgress> last;
  for (const auto& [robot, move] : events) {
    // Move 17's detection is a refusal: it completes its move without a pair.
    const DetectionStatus status = move == 17 ? DetectionStatus::kTipOutOfView : DetectionStatus::kOk;
    const RunUpdate u = robot ? runs.OnRobot(Robot(t, 7, move, 31)) : runs.OnTip(Tip(t, 7, move, status));
    if (u.progress) last = u.progress;
    if (u.calibration) (u.calibration->complete ? completions : online) += 1;
  }
  ASSERT_TRUE(last);
  EXPECT_EQ(last->pairs, 30u);
  EXPECT_EQ(last->observations, 31u);
  EXPECT_EQ(last->message, "complete");
  EXPECT_GE(completions, 1);
  EXPECT_GT(online, 0);
  ASSERT_TRUE(runs.complete());
  std::vector<PointPair> pairs;
  for (std::uint32_t m = 0; m < 31; ++m) {
    if (m != 17) pairs.push_back(PairOf(Robot(t, 7, m, 31), Tip(t, 7, m)));
  }
  RegistrationOptions ro = Options().registration;
  const RegistrationSummary direct = Register(pairs, ro);
  ASSERT_TRUE(direct.ok());
  EXPECT_LT((runs.complete()->summary.Matrix() - direct.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((runs.complete()->summary.R - t.R).norm(), 1e-9);  // noise-free: the truth
}

TEST(CalibrationRunsTest, OnlineEstimatesStartWithMinPairs) {
  const Truth t;
  CalibrationRuns runs(Options());
  for (std::uint32_t m = 0; m < 8; ++m) {
    runs.OnRobot(Robot(t, 1, m, 31));
    const RunUpdate u = runs.OnTip(Tip(t, 1, m));
    ASSERT_TRUE(u.progress);
    EXPECT_EQ(u.calibration.has_value(), m + 1 >= 6) << "move " << m;
    if (u.calibration) EXPECT_FALSE(u.calibration->complete);
    if (!u.calibration) EXPECT_EQ(u.progress->message, "waiting for 6 pairs");
  }
  EXPECT_FALSE(runs.complete());
}

// Nothing pairs until the robot has said which kind of run it is.
TEST(CalibrationRunsTest, TipsWaitForTheRobot) {
  const Truth t;
  CalibrationRuns runs(Options());
  for (std::uint32_t m = 0; m < 6; ++m) EXPECT_FALSE(runs.OnTip(Tip(t, 2, m)).progress);
  const RunUpdate u = runs.OnRobot(Robot(t, 2, 0, 6));
  ASSERT_TRUE(u.progress);
  EXPECT_EQ(u.progress->pairs, 1u);
}

TEST(CalibrationRunsTest, ANewRunSupersedesAnUnfinishedOne) {
  const Truth t;
  CalibrationRuns runs(Options());
  for (std::uint32_t m = 0; m < 10; ++m) {
    runs.OnRobot(Robot(t, 1, m, 31));
    runs.OnTip(Tip(t, 1, m));
  }
  runs.OnRobot(Robot(t, 2, 0, 31));
  const RunUpdate u = runs.OnTip(Tip(t, 2, 0));
  EXPECT_EQ(runs.active_run(), 2u);
  ASSERT_TRUE(u.progress);
  EXPECT_EQ(u.progress->pairs, 1u);  // run 1's pairs are not mixed in
}

// Stale and interleaved samples: a robot report or tip of the superseded run 1 arriving late
// (durable history) while run 2 is under way changes nothing, neither restarting run 1 nor
// throwing away run 2's pairs; run 2 completes with its own pairs only.
TEST(CalibrationRunsTest, ALateSampleOfASupersededRunChangesNothing) {
  const Truth t;
  CalibrationRuns runs(Options());
  for (std::uint32_t m = 0; m < 10; ++m) {
    runs.OnRobot(Robot(t, 1, m, 31));
    runs.OnTip(Tip(t, 1, m));
  }
  for (std::uint32_t m = 0; m < 31; ++m) {
    runs.OnRobot(Robot(t, 2, m, 31));
    if (m == 15) {
      const Eigen::Vector3d shifted(0.5, 0.0, 0.0);  // a run 1 pair that would spoil run 2
      for (const RunUpdate& u : {runs.OnRobot(Robot(t, 1, 12, 31, false, shifted)), runs.OnTip(Tip(t, 1, 12))}) {
        EXPECT_FALSE(u.progress);
        EXPECT_FALSE(u.calibration);
        EXPECT_NE(u.ignored.find("run 1 was superseded by run 2"), std::string::npos) << u.ignored;
      }
      EXPECT_EQ(runs.active_run(), 2u);
    }
    const RunUpdate u = runs.OnTip(Tip(t, 2, m));
    ASSERT_TRUE(u.progress) << m;
    EXPECT_EQ(u.progress->pairs, m + 1) << "run 2's pairs were lost at move " << m;
  }
  ASSERT_TRUE(runs.complete());
  EXPECT_EQ(runs.complete()->run_id, 2u);
  EXPECT_LT((runs.complete()->summary.R - t.R).norm(), 1e-9);
}

// A watch run after a complete calibration: pairs that agree give errors ~0 and no alarm; a
// robot that has moved by 20 µm (the setup drifted) raises the alarm once the running mean over
// the window passes the 5 µm threshold.
// The watch's plain check: each pair's error against the complete calibration and the running
// mean over the window (noise-free pairs: the error is exactly the robot's offset).
TEST(CalibrationRunsTest, AWatchRunReportsTheErrorOfTheCompleteCalibration) {
  const Truth t;
  CalibrationRuns runs(Options());
  for (std::uint32_t m = 0; m < 31; ++m) {
    runs.OnRobot(Robot(t, 1, m, 31));
    runs.OnTip(Tip(t, 1, m));
  }
  ASSERT_TRUE(runs.complete());
  for (std::uint32_t m = 0; m < 5; ++m) {
    runs.OnRobot(Robot(t, 9, m, 20, true));
    const RunUpdate u = runs.OnTip(Tip(t, 9, m));
    ASSERT_TRUE(u.health);
    EXPECT_LT(u.health->last_error_mm, 1e-9);
    EXPECT_EQ(u.progress->message, "watching");
    EXPECT_EQ(u.progress->observations, m + 1);
  }
  for (std::uint32_t m = 5; m < 10; ++m) {
    runs.OnRobot(Robot(t, 9, m, 20, true, Eigen::Vector3d(0.02, 0.0, 0.0)));
    const RunUpdate u = runs.OnTip(Tip(t, 9, m));
    ASSERT_TRUE(u.health);
    EXPECT_NEAR(u.health->last_error_mm, 0.02, 1e-9);
    EXPECT_NEAR(u.health->running_error_mm, 0.02 * (m - 4) / 5.0, 1e-9) << "move " << m;
  }
  // The watch did not touch the complete calibration.
  EXPECT_EQ(runs.complete()->run_id, 1u);
}

// Drift tracking in a watch run: tips with 1 µm of noise, one pair every 15 s; after 60 watch
// pairs the mount jumps by 50 µm (the robot must go 50 µm elsewhere for the same OCT tip). The
// health reports each pair's prequential error; the alarm (10 µm) is off while the calibration
// holds, on within two pairs of the tracked calibration's true error crossing the threshold (the
// step) and off within two pairs of it falling back (the tracker has taken the step in), and the
// tracked calibration then sends the tool to the new truth.
TEST(CalibrationRunsTest, AWatchRunFollowsAStepOfTheMountAndItsAlarmFollowsTheTruth) {
  const Truth t;
  CalibrationRunsOptions o = Options();
  o.registration.method = RegistrationMethod::kRobust;
  o.health_threshold_mm = 0.010;
  CalibrationRuns runs(o);
  std::mt19937 random(11);
  std::normal_distribution<double> noise_mm(0.0, 0.001);
  auto noisy_tip = [&](std::uint32_t run, std::uint32_t move) {
    TipReport tip = Tip(t, run, move);
    tip.p_Tip_O_mm += Eigen::Vector3d(noise_mm(random), noise_mm(random), noise_mm(random));
    return tip;
  };
  double time_s = 0.0;
  for (std::uint32_t m = 0; m < 31; ++m, time_s += 15.0) {
    RobotReport r = Robot(t, 1, m, 31);
    r.time_s = time_s;
    runs.OnRobot(r);
    runs.OnTip(noisy_tip(1, m));
  }
  ASSERT_TRUE(runs.complete());
  const Eigen::Vector3d step_mm(0.03, 0.0, -0.04);
  constexpr std::uint32_t kStepMove = 60, kMoves = 160;
  std::optional<std::uint32_t> first_alarm, last_alarm, stepped_until;
  bool taken_in_after = false;
  std::optional<CalibrationEstimate> tracked;
  for (std::uint32_t m = 0; m < kMoves; ++m, time_s += 15.0) {
    const bool stepped = m >= kStepMove;
    RobotReport r = Robot(t, 9, m % 31, kMoves, true, stepped ? step_mm : Eigen::Vector3d::Zero());
    r.move_id = m;
    r.time_s = time_s;
    runs.OnRobot(r);
    TipReport tip = noisy_tip(9, m % 31);
    tip.move_id = m;
    const RunUpdate u = runs.OnTip(tip);
    ASSERT_TRUE(u.health) << "move " << m;
    const HealthReport& h = *u.health;
    EXPECT_NE(h.tracking, DriftTrackerStatus::kCollecting) << "move " << m;
    ASSERT_TRUE(h.prequential_error_mm) << "move " << m;
    if (m + 10 < kStepMove) {
      EXPECT_FALSE(h.alarm) << "move " << m << ": predicted " << h.predicted_error_mm << " mm";
      EXPECT_LT(*h.prequential_error_mm, 0.006) << "move " << m;  // 1 µm per axis: 6 µm is 3.5 σ of |e|
    }
    if (m == kStepMove) {
      EXPECT_NEAR(*h.prequential_error_mm, step_mm.norm(), 0.006);
    }
    if (h.alarm) {
      if (!first_alarm) first_alarm = m;
      last_alarm = m;
    }
    // The truth of the calibration this pair was scored with: stepped and not yet taken in.
    const bool truth_above = stepped && *h.prequential_error_mm > 0.025;
    if (truth_above && !taken_in_after) stepped_until = m;
    if (stepped && !truth_above) taken_in_after = true;
    if (u.calibration) {
      EXPECT_TRUE(u.calibration->tracked);
      tracked = u.calibration;
    }
  }
  ASSERT_TRUE(first_alarm) << "the step never raised the alarm";
  EXPECT_GE(*first_alarm, kStepMove);
  EXPECT_LE(*first_alarm, kStepMove + 2);
  ASSERT_TRUE(last_alarm && stepped_until);
  EXPECT_GE(*last_alarm, *stepped_until) << "the alarm fell before the step was taken in";
  EXPECT_LE(*last_alarm, *stepped_until + 2) << "the alarm did not fall once the step was taken in";
  // The tracked calibration at the end: the tool sent to where the stepped truth puts the tip,
  // within 3 µm (60 + pairs since the step at 1 µm noise average far below that).
  ASSERT_TRUE(tracked);
  double worst_mm = 0.0;
  for (int m = 0; m < 31; ++m) {
    const Eigen::Vector3d truth = t.R * t.p_O(m) + t.T + step_mm;
    worst_mm = std::max(worst_mm, (tracked->summary.Apply(t.p_O(m)) - truth).norm());
  }
  EXPECT_LT(worst_mm, 0.003);
  EXPECT_EQ(runs.complete()->run_id, 1u);
}

TEST(CalibrationRunsTest, TheStateRestoresTheSameCalibration) {
  const Truth t;
  CalibrationRuns runs(Options());
  for (std::uint32_t m = 0; m < 31; ++m) {
    runs.OnRobot(Robot(t, 1, m, 31));
    runs.OnTip(Tip(t, 1, m, m == 4 ? DetectionStatus::kNoNeedle : DetectionStatus::kOk));
  }
  RunCommand second;
  second.run_id = 2;
  second.method = RegistrationMethod::kQt;
  runs.OnCommand(second);
  for (std::uint32_t m = 0; m < 9; ++m) {
    runs.OnRobot(Robot(t, 2, m, 31));
    runs.OnTip(Tip(t, 2, m));
  }
  const nlohmann::json state = runs.State();
  CalibrationRuns restored(Options());
  const std::vector<RunUpdate> updates = restored.Restore(nlohmann::json::parse(state.dump()));
  ASSERT_EQ(updates.size(), 2u);
  ASSERT_TRUE(restored.complete());
  EXPECT_EQ(restored.complete()->run_id, 1u);
  EXPECT_LT((restored.complete()->summary.Matrix() - runs.complete()->summary.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ(restored.active_run(), 2u);
  ASSERT_TRUE(updates[1].calibration);
  EXPECT_EQ(updates[1].calibration->summary.method, RegistrationMethod::kQt);
  EXPECT_EQ(updates[1].progress->pairs, 9u);
}

TEST(CalibrationRunsTest, RefusesAStateItCannotHonour) {
  CalibrationRuns runs(Options());
  for (const char* bad : {R"({"format": "something else"})", R"({"format": "octcal calibration runs 1", "active": {}})",
                          R"({"format": "octcal calibration runs 1", "active": {"run_id": 1, "move_count": 3,
                              "method": "magic", "scale_model": null, "robot": [], "tips": []}})",
                          // A float id converted with undefined behaviour (found by fuzz/state_fuzzer).
                          R"({"format": "octcal calibration runs 1", "active": {"run_id": 5.5e72, "move_count": 3,
                              "method": null, "scale_model": null, "robot": [], "tips": []}})"}) {
    EXPECT_THROW(runs.Restore(nlohmann::json::parse(bad)), std::invalid_argument) << bad;
  }
  CalibrationRunsOptions o = Options();
  o.min_pairs = 1;
  EXPECT_THROW(CalibrationRuns{o}, std::invalid_argument);
}

}  // namespace
}  // namespace octcal
