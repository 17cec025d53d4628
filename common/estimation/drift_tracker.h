#pragma once

/// @file
/// Online robot ← OCT calibration that follows drift (docs/tracking.md). Fed pair by pair, in time
/// order, it returns for each pair first the error of the calibration known before it (the
/// prequential error |p_tip,R − X p_O|, design.md §3), then takes the pair in. It keeps:
///
/// - the current calibration X(t) (R, per-axis scale with signs, T, tool offset), from the
///   state-space model and filter of drift_filter.h (slow drift: random walks and a drift
///   rate; sudden steps: a likelihood-ratio test that re-opens the estimate; outliers gated);
/// - its predicted error at a working point: the RMS error of where it would send the tool for
///   the tip to be at OCT point p_w, X(t)·p_w (minus R_w·o, the tool offset turned by the
///   working flange rotation R_w, with full poses): √tr Cov. It grows with the time since the
///   last good pair (the random walks and the drift rate's uncertainty);
/// - the drift rate there (mm/h, with its σ);
/// - the alarm: predicted error above the operator's threshold (default 10 µm). A step not yet
///   confirmed counts in the predicted error (drift_filter.h), so the alarm rises with the first
///   pairs that disagree and falls once the step is taken in — or dismissed as a wrong tip.
///
/// Start: the first `start_pairs` pairs are calibrated in one batch (Register: robust,
/// per-axis scale, tool offset with full poses); before that there is no calibration.
///
/// Learning: the noise of the model (tip σ per OCT axis, the random walks' densities) is
/// chosen by maximum likelihood on the pairs seen so far — the prequential likelihood
/// Σ log N(r_k; 0, S_k) of a replay of the filter — first at `learn_first_pairs` (100) pairs and
/// again whenever the pairs have doubled; the filter is then replayed with it. Nothing is
/// tuned to a recording: every value is either learned from the past or a probability.
///
/// The live estimator and `octcal track` call exactly this class.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/estimation/drift_filter.h"
#include "common/registration/registration.h"

namespace octcal {

struct DriftTrackerOptions {
  /// The start's batch calibration (robust, per-axis scale by default: real scanners'
  /// spacings are only nominal and may mirror an axis).
  RegistrationOptions start;
  int start_pairs = 10;  ///< Pairs of the batch start (≥ 6: the tool offset needs them).
  DriftFilterOptions filter;
  DriftNoise noise;         ///< Before anything is learned (tip σ: from the start's residuals).
  bool learn_noise = true;  ///< Maximum likelihood on the past (else `noise` stays).
  /// First learning, and the step test's start (its probabilities need the noise known to a few
  /// %: σ from n pairs is uncertain by ~1/√(2n) per axis, 7 % at 100); then each doubling.
  int learn_first_pairs = 100;
  int history_pairs = 5000;           ///< Pairs kept for learning and replays (the oldest are dropped).
  double alarm_threshold_mm = 0.010;  ///< Clinical need: the tip placed to ~10 µm.
  /// Where the predicted error is judged (OCT mm); default the start pairs' centroid.
  std::optional<Eigen::Vector3d> working_point_O_mm;
  /// The flange rotation there (full poses); default the start pairs' mean rotation.
  std::optional<Eigen::Matrix3d> working_rotation_F;

  DriftTrackerOptions();
  bool IsValid(std::string* error) const;
};

/// What became of one pair.
enum class PairOutcome {
  kCollected,  ///< Kept for the start (no calibration yet).
  kStarted,    ///< Completed the start: the batch calibration now exists.
  kUsed,       ///< Scored and taken into the estimate.
  kOutlier,    ///< Scored but gated out: inconsistent with the estimate.
  kStep,       ///< Scored, and it confirmed a step of the mount: the estimate was re-opened.
};
inline constexpr EnumNames<PairOutcome, 5> kPairOutcomeNames{{{PairOutcome::kCollected, "collected"},
                                                              {PairOutcome::kStarted, "started"},
                                                              {PairOutcome::kUsed, "used"},
                                                              {PairOutcome::kOutlier, "outlier"},
                                                              {PairOutcome::kStep, "step"}}};
inline std::string ToString(PairOutcome outcome) { return NameOf(kPairOutcomeNames, outcome); }

struct DriftTrackerUpdate {
  PairOutcome outcome = PairOutcome::kCollected;
  std::optional<double> error_mm;          ///< Prequential error; none before the start.
  double nis = 0.0;                        ///< Normalised innovation d² (χ²₃ when all is well).
  std::optional<Eigen::Vector3d> step_mm;  ///< The step taken in (robot frame), with kStep.
  std::optional<int> step_onset_pair;      ///< Index (among the pairs fed) where it began.
};

enum class DriftTrackerStatus {
  kCollecting,  ///< Fewer pairs than the start needs, or the start's batch failed.
  kTracking,    ///< A calibration whose predicted error is within the threshold.
  kAlarm,       ///< Predicted error above the threshold: re-anchor with a few moves.
};
inline constexpr EnumNames<DriftTrackerStatus, 3> kDriftTrackerStatusNames{
    {{DriftTrackerStatus::kCollecting, "collecting"},
     {DriftTrackerStatus::kTracking, "tracking"},
     {DriftTrackerStatus::kAlarm, "alarm"}}};
inline std::string ToString(DriftTrackerStatus status) { return NameOf(kDriftTrackerStatusNames, status); }

struct DriftTrackerSummary {
  DriftTrackerStatus status = DriftTrackerStatus::kCollecting;
  std::string message;              ///< One line: why collecting, or the state and what to do.
  RegistrationSummary calibration;  ///< ok = false while collecting.
  double time_s = 0.0;              ///< When the summary holds.
  Eigen::Vector3d working_point_O_mm = Eigen::Vector3d::Zero();
  std::optional<Eigen::Matrix3d> working_rotation_F;  ///< With full poses.
  double predicted_error_mm = 0.0;                    ///< RMS error expected at the working point now.
  double alarm_threshold_mm = 0.0;
  bool alarm = false;
  Eigen::Vector3d drift_rate_mm_per_h = Eigen::Vector3d::Zero();  ///< Of X(t) p_w.
  double drift_rate_sigma_mm_per_h = 0.0;                         ///< √tr of its covariance.
  /// Tool position for the working point now minus at the start (robot frame).
  Eigen::Vector3d drift_since_start_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d tool_at_working_point_mm = Eigen::Vector3d::Zero();  ///< X(t) p_w (− R_w o).
  double seconds_since_last_used_pair = 0.0;
  int pairs = 0, pairs_used = 0, outliers = 0, steps = 0;
  DriftNoise noise;          ///< The noise in use.
  int noise_learned_at = 0;  ///< Pairs when it was last learned (0: never).
};

class DriftTracker {
 public:
  /// Throws std::invalid_argument on invalid options.
  explicit DriftTracker(const DriftTrackerOptions& options);

  /// Scores the pair with the calibration known before it, then takes it in. Pairs must come
  /// in time order (an earlier time is taken as no time elapsed). Throws std::invalid_argument
  /// for a non-finite pair or one whose kind (tip position / full pose) differs from the first's.
  DriftTrackerUpdate Add(double time_s, const PointPair& pair);

  /// The state at `time_s` (no earlier than the last pair's: the model predicts forward).
  DriftTrackerSummary Summary(double time_s) const;
  /// RMS error (mm) of the calibration at `time_s` for the tip at OCT point `p_O` with flange
  /// rotation `R_F` (full poses); infinity while collecting.
  double PredictedErrorMm(const Eigen::Vector3d& p_O, const std::optional<Eigen::Matrix3d>& R_F, double time_s) const;
  bool started() const { return filter_.has_value(); }
  const DriftTrackerOptions& options() const { return options_; }

 private:
  struct Replay {
    std::optional<DriftFilter> filter;
    double log_likelihood = 0.0;
    int used = 0, outliers = 0, steps = 0;
    double last_used_time_s = 0.0;
  };
  Replay ReplayHistory(const DriftNoise& noise) const;
  void Learn();
  bool TryStart();

  DriftTrackerOptions options_;
  std::vector<TimedPair> start_pairs_;
  RegistrationSummary start_;
  std::vector<TimedPair> history_;  ///< Pairs after the start, oldest first.
  int history_dropped_ = 0;
  std::optional<DriftFilter> filter_;
  std::optional<bool> poses_;
  DriftNoise noise_;
  int pairs_ = 0, used_ = 0, outliers_ = 0, steps_ = 0;
  int learned_at_ = 0, next_learning_ = 0;
  double last_used_time_s_ = 0.0;
  Eigen::Vector3d working_point_O_ = Eigen::Vector3d::Zero();
  std::optional<Eigen::Matrix3d> working_rotation_F_;
  Eigen::Vector3d start_tool_R_ = Eigen::Vector3d::Zero();
};

}  // namespace octcal
