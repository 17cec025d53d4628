#pragma once

/// @file
/// The state-space model of a robot ← OCT calibration that drifts, and its filter: an
/// error-state extended Kalman filter with outlier gating and Willsky–Jones step detection.
/// DriftTracker (drift_tracker.h) wraps it with the start-up, the learning of the noise and
/// the alarm; this file is the one-pass machinery that the learning replays.
///
/// Frames: O = OCT (mm, as the detector reports it), R = robot base (mm), F = robot flange.
///
/// Measurement model. A pair k gives the tip in O, p_O,k, and the robot's report: the tip
/// p_R,k (translations only) or the flange pose (R_F,k, t_k), the tip then at R_F,k·o + t_k
/// with the tool offset o unknown. The calibration maps O to R:
///
///     X(p_O) = R · S · (p_O − p̄_O) + c,    S = diag(σ_a · exp(ℓ_a)),  σ_a = ±1 fixed,
///
/// with R ∈ SO(3), ℓ the log per-axis scales (signs from the start: a mirrored scanner),
/// p̄_O the centroid of the first pairs (the working volume's centre) and c its image in R.
/// Centring at p̄_O decouples rotation from translation where the needle works, so that c
/// alone carries a drift of the mount there. The pair's residual
///
///     r_k = (R_F,k·o + t_k) − X(p_O,k)        (|r_k| with the estimate before pair k is the
///                                              prequential error of design.md §3)
///
/// is r_k = H_k·δ + v_k for the error δ of the estimate, v_k ~ N(0, R_m,k) with
/// R_m,k = R·diag(σ_O²)·Rᵀ + σ_robot² I (tip noise σ_O per OCT axis, physical mm, and the
/// robot's), and H_k = [−[a]×, R·diag(s∘q), I, −R_F,k, 0], a = R·S·q, q = p_O,k − p̄_O, over
/// the error state δ = (δθ, δℓ, δc, δo, δv) ∈ R¹⁵ (δθ: R ← exp([δθ]×)·R).
///
/// Process model (between pairs Δt apart): every parameter is a random walk, and c also moves
/// at a drift rate v that is itself a random walk (a local linear trend):
///
///     c ← c + v·Δt,   Q_θ = q_θΔt·I, Q_ℓ = q_ℓΔt·I, Q_o = q_oΔt·I,
///     Q_cc = (q_c Δt + q_a Δt³/3)·I, Q_cv = q_a Δt²/2·I, Q_vv = q_a Δt·I.
///
/// Outliers: a pair whose normalised innovation d² = rᵀ S⁻¹ r (S = H P Hᵀ + R_m) exceeds
/// χ²₃(1 − α_gate) is not used (a wrong tip must not drag the estimate).
///
/// Steps (Willsky & Jones 1976, the generalised likelihood ratio for a jump): a jump ν of c
/// just before pair j makes the innovations of pairs k ≥ j mean G_k,j·ν, G_k,j = H_k·Ψ_k,j,
/// where Ψ (15 × 3) is the filter's error response: Ψ_j,j = E_c, Ψ ← (I − K_k H_k)·Ψ after
/// pair k (K = 0 for a gated pair), Ψ ← F·Ψ across a prediction. With
/// C_j = Σ_k G_kᵀ S_k⁻¹ G_k and d_j = Σ_k G_kᵀ S_k⁻¹ r_k the jump's estimate is ν̂ = C_j⁻¹ d_j
/// and ℓ_j = d_jᵀ C_j⁻¹ d_j ~ χ²₃ without a jump. A step is declared at the onset j (of the
/// last `window` pairs, at least `min_pairs` since) maximising ℓ_j when ℓ_j exceeds
/// χ²₃(1 − α_step / window) (Bonferroni over the onsets tried) and the jump explains those
/// pairs: Σ r_kᵀ S_k⁻¹ r_k − ℓ_j ≤ χ²_{3m−3}(1 − α_gate) (so one wrong tip is not a step).
/// The filter then takes the jump in: x̂ ← x̂ ⊕ Ψ ν̂, P ← P + Ψ C_j⁻¹ Ψᵀ (the pairs it gated out
/// are in ν̂), and every onset starts afresh. Until a step is confirmed (fewer than `min_pairs`
/// pairs since its onset, all explained by one jump, ℓ_j over the threshold) it is pending: the
/// predicted error counts it, Cov + Ψ(ν̂ν̂ᵀ + C_j⁻¹)Ψᵀ, since the estimate may be off by ν̂ now.

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "common/registration/registration.h"

namespace octcal {

/// The noise of the model above (units in the names; rates per second).
struct DriftNoise {
  Eigen::Vector3d tip_sigma_O_mm = Eigen::Vector3d(0.010, 0.010, 0.003);  ///< σ_O per OCT axis.
  double robot_sigma_mm = 0.001;                                          ///< σ_robot: the robot's repeatability.
  double translation_mm2_per_s = 2.8e-8;  ///< q_c: random walk of c (2.8e-8: 10 µm over an hour).
  double rate_mm2_per_s3 = 1e-14;         ///< q_a: random walk of the drift rate v.
  double rotation_rad2_per_s = 1e-14;     ///< q_θ.
  double log_scale_per_s = 1e-14;         ///< q_ℓ.
  double offset_mm2_per_s = 1e-12;        ///< q_o.

  bool IsValid(std::string* error) const;
};

/// One pair with its acquisition time.
struct TimedPair {
  double time_s = 0.0;
  PointPair pair;
};

struct DriftFilterOptions {
  double gate_probability = 1e-3;            ///< α_gate: the chance that a good pair is gated out.
  double step_probability = 1e-3;            ///< α_step: per pair, the chance of a false step.
  int step_window = 20;                      ///< Onsets tried: the last this many pairs.
  int step_min_pairs = 3;                    ///< A step needs at least this many pairs after its onset.
  double initial_rate_sigma_mm_per_h = 0.1;  ///< Prior σ of v at the start (100 µm/h).
  /// Test for steps (the test needs a noise model worth its probabilities: the tracker turns it
  /// on once the noise is learned or given).
  bool test_steps = true;

  bool IsValid(std::string* error) const;
};

/// What the filter did with one pair.
struct DriftFilterStep {
  Eigen::Vector3d residual_mm = Eigen::Vector3d::Zero();  ///< r_k before the update.
  double nis = 0.0;                                       ///< d² = rᵀ S⁻¹ r.
  double log_likelihood = 0.0;                            ///< log N(r; 0, S), at the gate for a gated pair.
  bool used = false;                                      ///< Passed the gate and updated the estimate.
  std::optional<int> step_onset;                          ///< A step was declared: its onset (index of the pair).
  Eigen::Vector3d step_mm = Eigen::Vector3d::Zero();      ///< ν̂ of that step.
};

/// The filter's estimate: the nominal parameters and the covariance of the error state.
struct DriftState {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d log_scale = Eigen::Vector3d::Zero();
  Eigen::Vector3d c_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d offset_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d rate_mm_per_s = Eigen::Vector3d::Zero();
  Eigen::Matrix<double, 15, 15> P = Eigen::Matrix<double, 15, 15>::Zero();
  double time_s = 0.0;
};

class DriftFilter {
 public:
  /// Starts from a batch calibration `start` (per-axis scale, signs, tool offset if it has one;
  /// a rigid one keeps S = I) of `pairs`: P is the Gauss–Newton covariance of that fit under
  /// `noise`, at the last pair's time.
  /// Throws std::invalid_argument on invalid options or noise.
  DriftFilter(const RegistrationSummary& start, const std::vector<TimedPair>& pairs, const DriftNoise& noise,
              const DriftFilterOptions& options);

  /// Predicts to the pair's time, scores the pair (prequential), updates, tests for a step.
  DriftFilterStep Add(const TimedPair& pair);

  /// The estimate predicted to `time_s` (no earlier than the last pair's time).
  DriftState StateAt(double time_s) const;
  /// The calibration at `time_s`: R, per-axis scale, T (= c − R S p̄_O), tool offset.
  RegistrationSummary CalibrationAt(double time_s) const;
  /// Where the robot must put its tool for the tip to be at OCT point p_O: X(p_O) with tip
  /// positions, X(p_O) − R_F·o with flange poses of rotation `R_F` (the flange position).
  Eigen::Vector3d ToolFor(const Eigen::Vector3d& p_O, const std::optional<Eigen::Matrix3d>& R_F, double time_s) const;
  /// Covariance (mm²) of ToolFor at `time_s`, a pending step included: what the error of the
  /// estimate is expected to be there. With poses, X(p_O) alone is uncertain along what the tool offset compensates
  /// (only the tool's rotations tell c from o); the robot's use of the calibration is this difference.
  Eigen::Matrix3d ToolCovariance(const Eigen::Vector3d& p_O, const std::optional<Eigen::Matrix3d>& R_F,
                                 double time_s) const;

  const Eigen::Vector3d& centre_O_mm() const { return centre_O_; }
  const DriftNoise& noise() const { return noise_; }
  bool has_offset() const { return has_offset_; }
  int pairs_added() const { return added_; }

 private:
  struct Onset {
    int index = 0;
    int pairs = 0;
    Eigen::Matrix<double, 15, 3> Psi;
    Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    double nis_sum = 0.0;
  };

  /// The onset whose jump best explains the pairs since it, if its ℓ exceeds the threshold
  /// (with at least `min_pairs` pairs: a step to take in; with fewer: a pending one).
  const Onset* BestOnset(bool confirmed, double* llr) const;
  void Predict(DriftState* s, double time_s) const;
  Eigen::Matrix<double, 15, 15> Transition(double dt) const;
  void Residual(const DriftState& s, const PointPair& p, Eigen::Vector3d* r, Eigen::Matrix<double, 3, 15>* H,
                Eigen::Matrix3d* R_m) const;
  static void Inject(const Eigen::Matrix<double, 15, 1>& dx, DriftState* s);

  DriftNoise noise_;
  DriftFilterOptions options_;
  Eigen::Vector3d centre_O_;
  Eigen::Vector3d sign_;
  bool has_offset_ = false;
  bool fixed_scale_ = false;  ///< A rigid start: S stays as it is.
  DriftState state_;
  std::vector<Onset> onsets_;
  int added_ = 0;
  double gate_nis_ = 0.0;
  double step_threshold_ = 0.0;
};

/// χ² quantile: the x with P(χ²_dof ≤ x) = p (Boost.Math).
double ChiSquaredQuantile(double p, int dof);

}  // namespace octcal
