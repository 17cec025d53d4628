#include "common/estimation/drift_tracker.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "common/simulation/simulated_world.h"

namespace octcal {
namespace {

// The simulated world's robot (full poses, as the hexapod: random tool rotations σ 3°, an
// unknown tool offset) and mount (drifting and jumping as set), without rendering: the tip a
// detector would report is the true tip plus Gaussian noise of σ (3, 3, 1.5) µm per OCT axis,
// about what the `end` detector gives on simulated volumes (README: medians 1.0 / 4.2 / 2.7 µm).
struct SimRun {
  std::vector<double> prequential_mm;  ///< Per frame (NaN before the start).
  std::vector<double> truth_mm;        ///< |X_true(t) p_w − X̂(t) p_w| after each frame.
  std::vector<bool> alarm;
  std::vector<int> steps;  ///< Frames whose pair confirmed a step.
  DriftTrackerSummary last;
};

// The tiny simulated world with full poses whose mount drifts (and steps) as `drift` says.
SimulatedWorld DriftingWorld(const MountDrift& drift, std::uint64_t seed) {
  SimulatedWorldOptions o;
  o.geometry = PaperGeometry(VolumeSize::kTiny);
  o.full_poses = true;
  o.mount_drift = drift;
  o.seed = seed;
  return SimulatedWorld(o);
}

// `wrong`: frames whose detected tip is off by the given OCT vector (a detection on the wrong structure).
SimRun Simulate(const MountDrift& drift, int frames, std::uint64_t seed,
                const std::vector<std::pair<int, Eigen::Vector3d>>& wrong = {}) {
  const SimulatedWorld world = DriftingWorld(drift, seed);
  const std::vector<Eigen::Vector3d> moves = world.RandomTrajectory(frames, 1.0);
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  std::normal_distribution<double> n(0.0, 1.0);
  DriftTracker tracker{DriftTrackerOptions{}};
  SimRun run;
  for (int f = 0; f < frames; ++f) {
    const SimulatedFrame s = world.Move(moves[static_cast<std::size_t>(f)], f);
    PointPair pair;
    pair.p_O = s.truth.p_Tip_O + Eigen::Vector3d(0.003 * n(rng), 0.003 * n(rng), 0.0015 * n(rng));
    for (const auto& [frame, off] : wrong) {
      if (frame == f) pair.p_O += off;
    }
    pair.p_R = s.reported_position_mm;
    pair.R_flange = s.reported_rotation->toRotationMatrix();
    const DriftTrackerUpdate u = tracker.Add(s.truth.time_s, pair);
    run.prequential_mm.push_back(u.error_mm.value_or(std::nan("")));
    if (u.outcome == PairOutcome::kStep) run.steps.push_back(f);
    const DriftTrackerSummary sum = tracker.Summary(s.truth.time_s);
    run.alarm.push_back(sum.alarm);
    // The truth of the working point: where the tool must be for the tip to be at p_w there.
    if (tracker.started()) {
      const Eigen::Vector3d p_w = sum.working_point_O_mm;
      const Eigen::Matrix3d& R_w = *sum.working_rotation_F;
      const Eigen::Vector3d truth = s.truth.X_RO * p_w - R_w * world.tool_offset_mm();
      run.truth_mm.push_back((truth - sum.tool_at_working_point_mm).norm());
    } else {
      run.truth_mm.push_back(std::nan(""));
    }
    run.last = sum;
  }
  return run;
}

double Median(std::vector<double> v, std::size_t from, std::size_t to) {
  std::vector<double> w(v.begin() + static_cast<long>(from), v.begin() + static_cast<long>(to));
  w.erase(std::remove_if(w.begin(), w.end(), [](double x) { return !std::isfinite(x); }), w.end());
  std::nth_element(w.begin(), w.begin() + static_cast<long>(w.size() / 2), w.end());
  return w[w.size() / 2];
}

TEST(DriftTrackerTest, OptionsAreChecked) {
  std::string why;
  DriftTrackerOptions o;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.start_pairs = 3;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("start_pairs"), std::string::npos);
  o = DriftTrackerOptions{};
  o.alarm_threshold_mm = 0.0;
  EXPECT_FALSE(o.IsValid(&why));
  o = DriftTrackerOptions{};
  o.start.scale = ScaleModel::kSimilarity;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THROW(DriftTracker{o}, std::invalid_argument);
}

TEST(DriftTrackerTest, CollectsUntilTheStartAndRefusesMixedOrNonFinitePairs) {
  DriftTracker tracker{DriftTrackerOptions{}};
  const DriftTrackerSummary s = tracker.Summary(0.0);
  EXPECT_EQ(s.status, DriftTrackerStatus::kCollecting);
  EXPECT_FALSE(s.calibration.ok());
  EXPECT_NE(s.message.find("0 of 10"), std::string::npos) << s.message;
  PointPair p;
  p.p_O = Eigen::Vector3d(1, 1, 1);
  p.p_R = Eigen::Vector3d(0, 0, 0);
  p.R_flange = Eigen::Matrix3d::Identity();
  EXPECT_FALSE(tracker.Add(0.0, p).error_mm);
  PointPair translation_only = p;
  translation_only.R_flange.reset();
  EXPECT_THROW(tracker.Add(1.0, translation_only), std::invalid_argument);
  p.p_O.x() = std::nan("");
  EXPECT_THROW(tracker.Add(2.0, p), std::invalid_argument);
}

// Issue 21's simulated targets. A mount drifting 10 µm/h (and 0.05°/h) for 2.5 h: the prequential
// error stays within 1.5× that of a still mount (same seed, same noise), and so does the true
// error of the current calibration at the working point.
TEST(DriftTrackerTest, FollowsASlowDriftWithinOneAndAHalfTimesTheStillFigure) {
  MountDrift drift;
  drift.translation_mm_per_h = Eigen::Vector3d(0.006, -0.008, 0.0);  // 10 µm/h
  drift.rotation_deg_per_h = Eigen::Vector3d(0.0, 0.0, 0.05);
  const SimRun still = Simulate(MountDrift{}, 600, 3), drifting = Simulate(drift, 600, 3);
  const double still_prequential = Median(still.prequential_mm, 100, 600);
  const double drifting_prequential = Median(drifting.prequential_mm, 100, 600);
  const double still_truth = Median(still.truth_mm, 100, 600), drifting_truth = Median(drifting.truth_mm, 100, 600);
  std::printf(
      "prequential median: still %.2f µm, drifting %.2f µm; true error: still %.2f µm, drifting %.2f µm; "
      "drift rate estimated %.1f µm/h (true 10)\n",
      1000 * still_prequential, 1000 * drifting_prequential, 1000 * still_truth, 1000 * drifting_truth,
      1000 * drifting.last.drift_rate_mm_per_h.norm());
  EXPECT_LE(drifting_prequential, 1.5 * still_prequential);
  EXPECT_LE(drifting_truth, 1.5 * still_truth);
  for (int f : still.steps) ADD_FAILURE() << "a step declared at frame " << f << " of the still mount";
  for (int f : drifting.steps) ADD_FAILURE() << "a step declared at frame " << f << " of the drifting mount";
  // The drift is seen: 25 µm over the 2.5 h, to a few µm.
  EXPECT_NEAR(1000 * drifting.last.drift_since_start_mm.norm(), 25.0, 5.0);
}

// A 50 µm step of the mount at frame 500: the step is taken in and the true error is back within
// 1.5× the still mount's in at most 15 frames; the alarm rises within a few frames of the truth
// crossing the threshold (and not before), and falls within a few frames of the truth falling
// back under it (and not before). N = 5 frames: the step test needs 3 pairs to confirm a step,
// the re-anchoring a few more.
TEST(DriftTrackerTest, RecoversFromA50MicrometreStepAndItsAlarmFollowsTheTruth) {
  MountDrift drift;
  drift.step_time_s = 500 * 15.0;
  drift.step_translation_mm = Eigen::Vector3d(0.03, 0.0, -0.04);
  const SimRun still = Simulate(MountDrift{}, 700, 5), stepped = Simulate(drift, 700, 5);
  const double still_truth = Median(still.truth_mm, 100, 700);
  int back = -1;
  for (int f = 500; f < 700; ++f) {
    if (stepped.truth_mm[f] <= 1.5 * still_truth && back < 0) back = f;
  }
  std::printf("still true error %.2f µm; after the step back within 1.5x at frame %d; steps at", 1000 * still_truth,
              back);
  for (int f : still.steps) std::printf(" (still %d)", f);
  for (int f : stepped.steps) std::printf(" %d", f);
  std::printf("\n");
  ASSERT_GE(back, 500);
  EXPECT_LE(back - 500, 15);
  ASSERT_FALSE(stepped.steps.empty());
  EXPECT_GE(stepped.steps.front(), 500);
  // After recovery it stays there (median of the next 100 frames).
  EXPECT_LE(Median(stepped.truth_mm, 520, 620), 1.5 * still_truth);

  const double threshold = DriftTrackerOptions{}.alarm_threshold_mm;
  const int N = 5;
  for (int f = 100; f < 700; ++f) {
    const bool truth_above = stepped.truth_mm[f] > threshold;
    // Not before: the alarm is never on with the truth below for longer than N frames, nor off
    // with the truth above for longer than N frames.
    int lag = 0;
    while (lag <= N && f - lag >= 0 && (stepped.truth_mm[f - lag] > threshold) != stepped.alarm[f]) ++lag;
    EXPECT_LE(lag, N) << "frame " << f << ": alarm " << stepped.alarm[f] << ", truth " << 1000 * stepped.truth_mm[f]
                      << " µm" << (truth_above ? " (above)" : "");
  }
  EXPECT_FALSE(stepped.alarm[499]);
  bool fired = false;
  for (int f = 500; f <= 500 + N; ++f) fired = fired || stepped.alarm[f];
  EXPECT_TRUE(fired);
}

// Wrong tips (0.1–0.3 mm off, as detections on the wrong structure; two and three in a row, each
// off its own way) are gated out: the true error of the calibration stays what it is without them.
TEST(DriftTrackerTest, WrongTipsDoNotDragTheEstimate) {
  const std::vector<std::pair<int, Eigen::Vector3d>> wrong{{150, {0.3, 0.0, 0.0}}, {151, {0.0, -0.2, 0.05}},
                                                           {230, {0.0, 0.0, 0.1}}, {300, {-0.25, 0.1, 0.0}},
                                                           {301, {0.1, 0.2, 0.0}}, {302, {0.0, 0.0, -0.15}}};
  const SimRun clean = Simulate(MountDrift{}, 350, 9), dirty = Simulate(MountDrift{}, 350, 9, wrong);
  EXPECT_EQ(dirty.last.outliers - clean.last.outliers, 6);
  EXPECT_TRUE(dirty.steps.empty());
  for (int f = 140; f < 350; ++f) EXPECT_LT(dirty.truth_mm[f], clean.truth_mm[f] + 0.002) << f;
}

// The simulated world of Simulate with a drift of the mount given as a function of time (on top
// of `drift`, the world's own) and frames without a pair (the tip out of view, or no moves):
// the tracker is asked for its state at every frame, with or without a pair.
struct Trace {
  std::vector<double> truth_mm, predicted_mm;
  std::vector<bool> alarm, fed;
  std::vector<std::string> message;
};
Trace Follow(const MountDrift& drift, int frames, std::uint64_t seed,
             const std::function<Eigen::Vector3d(double)>& shift, const std::function<bool(int)>& fed,
             const Eigen::Vector3d& tip_sigma_O_mm = Eigen::Vector3d(0.003, 0.003, 0.0015),
             double alarm_threshold_mm = DriftTrackerOptions{}.alarm_threshold_mm) {
  const SimulatedWorld world = DriftingWorld(drift, seed);
  const std::vector<Eigen::Vector3d> moves = world.RandomTrajectory(frames, 1.0);
  std::mt19937 rng(static_cast<std::uint32_t>(seed));
  std::normal_distribution<double> n(0.0, 1.0);
  DriftTrackerOptions options;
  options.alarm_threshold_mm = alarm_threshold_mm;
  DriftTracker tracker{options};
  Trace t;
  for (int f = 0; f < frames; ++f) {
    const SimulatedFrame s = world.Move(moves[static_cast<std::size_t>(f)], f);
    const Eigen::Vector3d noise = tip_sigma_O_mm.cwiseProduct(Eigen::Vector3d(n(rng), n(rng), n(rng)));
    // The mount moved by d in R: the robot's report for the tip the OCT sees is off by d.
    const Eigen::Vector3d d = shift(s.truth.time_s);
    if (fed(f)) {
      PointPair pair;
      pair.p_O = s.truth.p_Tip_O + noise;
      pair.p_R = s.reported_position_mm + d;
      pair.R_flange = s.reported_rotation->toRotationMatrix();
      tracker.Add(s.truth.time_s, pair);
    }
    const DriftTrackerSummary sum = tracker.Summary(s.truth.time_s);
    t.fed.push_back(fed(f));
    t.alarm.push_back(sum.alarm && tracker.started());
    t.predicted_mm.push_back(sum.predicted_error_mm);
    t.message.push_back(sum.message);
    t.truth_mm.push_back(tracker.started()
                             ? (s.truth.X_RO * sum.working_point_O_mm + d -
                                *sum.working_rotation_F * world.tool_offset_mm() - sum.tool_at_working_point_mm)
                                   .norm()
                             : std::nan(""));
  }
  return t;
}

double MaxOf(const std::vector<double>& v, int from, int to) {
  double m = 0.0;
  for (int f = from; f < to; ++f) m = std::max(m, v[static_cast<std::size_t>(f)]);
  return m;
}

// Issue 21 item 3, simulated slow drift with pairs: a mount still for 75 min, then drifting at a
// known rate (10 and 100 µm/h) for 2.5 h. Fed every 15 s the tracker follows it (a change of rate
// is taken in as small steps), so the true error at the working point never reaches the 10 µm
// threshold, and the alarm, consistently, never fires. (At 300 µm/h the truth peaks at 10.3 µm
// and the alarm is on for 2 frames; docs/tracking.md.)
TEST(DriftTrackerTest, ASlowDriftItIsFedNeverTakesTheTruthOverTheThresholdNorRaisesTheAlarm) {
  const double threshold = DriftTrackerOptions{}.alarm_threshold_mm;
  const Eigen::Vector3d direction(0.6, -0.8, 0.0);
  for (const double um_per_h : {10.0, 100.0}) {
    const auto shift = [&](double t) -> Eigen::Vector3d {
      return direction * um_per_h / 1000.0 / 3600.0 * std::max(0.0, t - 300 * 15.0);
    };
    const Trace t = Follow(MountDrift{}, 900, 3, shift, [](int) { return true; });
    const int alarms = static_cast<int>(std::count(t.alarm.begin() + 100, t.alarm.end(), true));
    std::printf("drift from frame 300 at %.0f um/h: true error at most %.2f um (frames 300-899), %d frames in alarm\n",
                um_per_h, 1000 * MaxOf(t.truth_mm, 300, 900), alarms);
    EXPECT_LT(MaxOf(t.truth_mm, 100, 900), threshold) << um_per_h << " µm/h";
    EXPECT_EQ(alarms, 0) << um_per_h << " µm/h";
  }
}

// The alarm's message says what to do (issue 21 item 3): above the threshold, the predicted error,
// the threshold, the time since the last good pair and "a few moves of the robot re-anchor the
// calibration"; below it, the state. (A threshold of 0.1 µm: the predicted error, ~0.8 µm here,
// is above it from the start.)
TEST(DriftTrackerTest, TheAlarmsMessageSaysWhatToDo) {
  const auto none = [](double) { return Eigen::Vector3d::Zero(); };
  const auto every = [](int) { return true; };
  const Trace over = Follow(MountDrift{}, 40, 3, none, every, Eigen::Vector3d(0.003, 0.003, 0.0015), 0.0001);
  ASSERT_TRUE(over.alarm.back());
  const std::string& m = over.message.back();
  EXPECT_NE(m.find("at the working point exceeds 0.1 µm (0 s since the last good pair): a few moves of the robot "
                   "re-anchor the calibration"),
            std::string::npos)
      << m;
  EXPECT_EQ(m.rfind("predicted error ", 0), 0u) << m;
  const Trace under = Follow(MountDrift{}, 40, 3, none, every);
  ASSERT_FALSE(under.alarm.back());
  EXPECT_NE(under.message.back().find("tracking: predicted error"), std::string::npos) << under.message.back();
  EXPECT_NE(under.message.back().find("(threshold 10.0 µm)"), std::string::npos) << under.message.back();
}

// Not yet true (docs/tracking.md, "What the alarm misses"), hence disabled. Without pairs (the tip
// out of view for 4.2 h) the mount goes on drifting at its 10 µm/h and the calibration coasts on
// its estimated drift rate; the true error at the working point creeps up by the rate's error, to
// 3.6 µm, so the operator's threshold is set at 3 µm here. The predicted error should grow faster
// than the truth (with no evidence in a gap the alarm may lead the truth but must never lag it);
// it does not: the truth passes 3 µm at frame 1198 and the alarm never comes on. Both ways: once
// the moves resume, the alarm is to follow the truth down within N = 5 frames, as after a step.
TEST(DriftTrackerTest, DISABLED_WithoutPairsTheAlarmLeadsTheTruthAndAFewMovesReAnchorIt) {
  MountDrift drift;
  drift.translation_mm_per_h = Eigen::Vector3d(0.006, -0.008, 0.0);  // 10 µm/h
  const int gap_from = 400, gap_to = 1400, frames = 1500, N = 5;
  const double threshold = 0.003;
  const Trace t = Follow(
      drift, frames, 3, [](double) { return Eigen::Vector3d::Zero(); },
      [&](int f) { return f < gap_from || f >= gap_to; }, Eigen::Vector3d(0.003, 0.003, 0.0015), threshold);
  int on = -1, truth_on = -1, off = -1, truth_off = -1;
  for (int f = 100; f < frames; ++f) {
    const bool above = t.truth_mm[f] > threshold;
    if (f < gap_from) {
      EXPECT_FALSE(t.alarm[f]) << f;
      EXPECT_FALSE(above) << f;
    } else if (f < gap_to) {
      if (above) {
        EXPECT_TRUE(t.alarm[f]) << "frame " << f << ": truth " << 1000 * t.truth_mm[f] << " µm";
      }
      if (t.alarm[f] && on < 0) on = f;
      if (above && truth_on < 0) truth_on = f;
    } else {
      int lag = 0;
      while (lag <= N && (t.truth_mm[f - lag] > threshold) != t.alarm[f]) ++lag;
      EXPECT_LE(lag, N) << "frame " << f << ": alarm " << t.alarm[f] << ", truth " << 1000 * t.truth_mm[f] << " µm";
      if (!t.alarm[f] && off < 0) off = f;
      if (!above && truth_off < 0) truth_off = f;
    }
  }
  std::printf(
      "no pairs from frame %d: alarm on at frame %d (predicted %.2f um, true %.2f um), the truth over %.0f um "
      "from frame %d (at the gap's end predicted %.2f um, true %.2f um); pairs again from %d: truth under at %d, "
      "alarm off at %d\n",
      gap_from, on, on >= 0 ? 1000 * t.predicted_mm[on] : 0.0, on >= 0 ? 1000 * t.truth_mm[on] : 0.0, 1000 * threshold,
      truth_on, 1000 * t.predicted_mm[gap_to - 1], 1000 * t.truth_mm[gap_to - 1], gap_to, truth_off, off);
  ASSERT_GE(on, gap_from);
  for (int f = on; f < gap_to; ++f) EXPECT_TRUE(t.alarm[f]) << f;  // it stays on while nothing is seen
  EXPECT_NE(t.message[on].find("a few moves of the robot re-anchor the calibration"), std::string::npos)
      << t.message[on];
  EXPECT_NE(t.message[on].find("s since the last good pair"), std::string::npos) << t.message[on];
  EXPECT_NE(t.message[on].find("exceeds 3.0 µm"), std::string::npos) << t.message[on];
  ASSERT_GE(off, gap_to);
  EXPECT_LE(off - gap_to, N);
  for (int f = off + N; f < frames; ++f) EXPECT_FALSE(t.alarm[f]) << f;
  EXPECT_NE(t.message[frames - 1].find("tracking: predicted error"), std::string::npos) << t.message[frames - 1];
}

// Not yet true (docs/tracking.md, "What the alarm misses"), hence disabled: with the real
// hexapod's tip noise (σ 12.7, 9.8, 5.5 µm, learned on the recording), a mount still for 75 min
// that starts drifting at 300 µm/h takes the true error over 10 µm for tens of frames while the
// predicted error stays near 3 µm: the model has no change of drift rate, only steps of c, and the
// step test needs ~15 pairs at this noise to see one. What the alarm should do: come on within
// N = 15 frames of the truth crossing (what the step test needs here) and never lead it.
TEST(DriftTrackerTest, DISABLED_AChangeOfDriftRateAtTheRealNoiseRaisesTheAlarm) {
  const Eigen::Vector3d direction(0.6, -0.8, 0.0);
  const auto shift = [&](double t) -> Eigen::Vector3d {
    return direction * 0.300 / 3600.0 * std::clamp(t - 300 * 15.0, 0.0, 480.0);  // 40 µm in 8 min
  };
  const Trace t = Follow(
      MountDrift{}, 500, 3, shift, [](int) { return true; }, Eigen::Vector3d(0.0127, 0.0098, 0.0055));
  const double threshold = DriftTrackerOptions{}.alarm_threshold_mm;
  const int N = 15;
  for (int f = 100; f < 500; ++f) {
    int lag = 0;
    while (lag <= N && (t.truth_mm[f - lag] > threshold) != t.alarm[f]) ++lag;
    EXPECT_LE(lag, N) << "frame " << f << ": alarm " << t.alarm[f] << ", truth " << 1000 * t.truth_mm[f] << " µm";
  }
}

}  // namespace
}  // namespace octcal
