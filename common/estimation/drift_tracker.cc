#include "common/estimation/drift_tracker.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <Eigen/SVD>

namespace octcal {
namespace {

bool PairFinite(const PointPair& p) {
  return p.p_O.allFinite() && p.p_R.allFinite() && (!p.R_flange || p.R_flange->allFinite());
}

// The learned quantities in log space, with the bounds of what is physical (σ from 0.5 µm to
// 0.5 mm; random walks from none to far beyond any mount) and the first step of the search.
struct NoiseCoordinate {
  double lower, upper, first_step;
};
const std::array<NoiseCoordinate, 8> kCoordinates{{
    // const: std::log is constexpr to gcc only
    {std::log(5e-4), std::log(0.5), std::log(2.0)},      // σ_O x
    {std::log(5e-4), std::log(0.5), std::log(2.0)},      // σ_O y
    {std::log(5e-4), std::log(0.5), std::log(2.0)},      // σ_O z
    {std::log(1e-16), std::log(1e-4), std::log(10.0)},   // q_c, mm²/s
    {std::log(1e-26), std::log(1e-10), std::log(10.0)},  // q_a, mm²/s³
    {std::log(1e-22), std::log(1e-8), std::log(10.0)},   // q_θ, rad²/s
    {std::log(1e-22), std::log(1e-8), std::log(10.0)},   // q_ℓ, 1/s
    {std::log(1e-20), std::log(1e-6), std::log(10.0)},   // q_o, mm²/s
}};

std::array<double, 8> ToLog(const DriftNoise& n) {
  std::array<double, 8> x{std::log(n.tip_sigma_O_mm.x()), std::log(n.tip_sigma_O_mm.y()),
                          std::log(n.tip_sigma_O_mm.z()), std::log(n.translation_mm2_per_s),
                          std::log(n.rate_mm2_per_s3),    std::log(n.rotation_rad2_per_s),
                          std::log(n.log_scale_per_s),    std::log(n.offset_mm2_per_s)};
  for (std::size_t i = 0; i < x.size(); ++i) x[i] = std::clamp(x[i], kCoordinates[i].lower, kCoordinates[i].upper);
  return x;
}

DriftNoise FromLog(const std::array<double, 8>& x, const DriftNoise& base) {
  DriftNoise n = base;
  n.tip_sigma_O_mm = Eigen::Vector3d(std::exp(x[0]), std::exp(x[1]), std::exp(x[2]));
  n.translation_mm2_per_s = std::exp(x[3]);
  n.rate_mm2_per_s3 = std::exp(x[4]);
  n.rotation_rad2_per_s = std::exp(x[5]);
  n.log_scale_per_s = std::exp(x[6]);
  n.offset_mm2_per_s = std::exp(x[7]);
  return n;
}

}  // namespace

DriftTrackerOptions::DriftTrackerOptions() {
  start.method = RegistrationMethod::kRobust;
  start.scale = ScaleModel::kPerAxis;
}

bool DriftTrackerOptions::IsValid(std::string* error) const {
  std::string sub;
  std::ostringstream why;
  if (!start.IsValid(&sub)) {
    why << "start: " << sub;
  } else if (start.scale == ScaleModel::kSimilarity) {
    why << "start: the drift model has a per-axis or a rigid scale, not a similarity";
  } else if (start_pairs < 6 || start_pairs > 1000) {
    why << "start_pairs must be in [6, 1000]";
  } else if (!filter.IsValid(&sub)) {
    why << "filter: " << sub;
  } else if (!noise.IsValid(&sub)) {
    why << "noise: " << sub;
  } else if (learn_first_pairs < start_pairs + 10) {
    why << "learn_first_pairs must be at least start_pairs + 10 (something to learn from)";
  } else if (history_pairs < learn_first_pairs) {
    why << "history_pairs must be ≥ learn_first_pairs";
  } else if (!(alarm_threshold_mm > 0.0 && alarm_threshold_mm < 1.0)) {
    why << "alarm_threshold_mm must be in (0, 1) mm";
  } else if (working_point_O_mm && !working_point_O_mm->allFinite()) {
    why << "working_point_O_mm must be finite";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

DriftTracker::DriftTracker(const DriftTrackerOptions& options) : options_(options), noise_(options.noise) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("drift tracker: " + error);
}

bool DriftTracker::TryStart() {
  std::vector<PointPair> pairs;
  for (const TimedPair& p : start_pairs_) pairs.push_back(p.pair);
  start_ = Register(pairs, options_.start);
  if (!start_.ok()) {
    // Keep the newest pairs only: a start that cannot be made from them waits for better ones.
    if (static_cast<int>(start_pairs_.size()) >= 4 * options_.start_pairs) start_pairs_.erase(start_pairs_.begin());
    return false;
  }
  std::vector<TimedPair> inliers;
  for (std::size_t k = 0; k < start_pairs_.size(); ++k) {
    if (start_.inlier[k]) inliers.push_back(start_pairs_[k]);
  }
  start_pairs_ = inliers;
  noise_ = options_.noise;
  if (options_.learn_noise) {
    // The tip's σ per OCT axis from the start's residuals, rotated into the OCT axes
    // (12 unknowns over 3 axes: 4 degrees of freedom spent on each).
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (const TimedPair& p : start_pairs_) {
      const PointPair& q = p.pair;
      const Eigen::Vector3d tip =
          q.R_flange && start_.tool_offset_mm ? Eigen::Vector3d(*q.R_flange * *start_.tool_offset_mm + q.p_R) : q.p_R;
      sum += (start_.R.transpose() * (tip - start_.Apply(q.p_O))).cwiseAbs2();
    }
    const double dof = std::max(1.0, static_cast<double>(start_pairs_.size()) - 4.0);
    noise_.tip_sigma_O_mm = (sum / dof).cwiseSqrt().cwiseMax(5e-4).cwiseMin(0.5);
  }
  // Steps are tested once the noise is learned (or given): the start's guess of it, from 10
  // pairs, is too rough for the test's probabilities to hold.
  DriftFilterOptions filter_options = options_.filter;
  filter_options.test_steps = options_.filter.test_steps && !options_.learn_noise;
  filter_.emplace(start_, start_pairs_, noise_, filter_options);
  working_point_O_ = options_.working_point_O_mm ? *options_.working_point_O_mm : filter_->centre_O_mm();
  working_rotation_F_.reset();
  if (start_.tool_offset_mm) {
    if (options_.working_rotation_F) {
      working_rotation_F_ = options_.working_rotation_F;
    } else {  // the chordal mean: the rotation nearest the sum of the start's rotations
      Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
      for (const TimedPair& p : start_pairs_) sum += *p.pair.R_flange;
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
      Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
      D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
      working_rotation_F_ = svd.matrixU() * D * svd.matrixV().transpose();
    }
  }
  start_tool_R_ = filter_->ToolFor(working_point_O_, working_rotation_F_, start_pairs_.back().time_s);
  last_used_time_s_ = start_pairs_.back().time_s;
  used_ = static_cast<int>(start_pairs_.size());
  next_learning_ = options_.learn_first_pairs;
  return true;
}

DriftTrackerUpdate DriftTracker::Add(double time_s, const PointPair& pair) {
  if (!std::isfinite(time_s) || !PairFinite(pair)) throw std::invalid_argument("drift tracker: a pair is not finite");
  if (poses_ && *poses_ != pair.R_flange.has_value()) {
    throw std::invalid_argument(std::string("drift tracker: the pairs so far ") +
                                (*poses_ ? "gave full robot poses" : "gave tip positions") + ", this one does not");
  }
  poses_ = pair.R_flange.has_value();
  ++pairs_;
  DriftTrackerUpdate update;
  const TimedPair timed{time_s, pair};
  if (!filter_) {
    start_pairs_.push_back(timed);
    if (static_cast<int>(start_pairs_.size()) >= options_.start_pairs && TryStart())
      update.outcome = PairOutcome::kStarted;
    return update;
  }
  const DriftFilterStep step = filter_->Add(timed);
  history_.push_back(timed);
  if (static_cast<int>(history_.size()) > options_.history_pairs) {
    history_.erase(history_.begin());
    ++history_dropped_;
  }
  update.error_mm = step.residual_mm.norm();
  update.nis = step.nis;
  update.outcome = step.used ? PairOutcome::kUsed : PairOutcome::kOutlier;
  if (step.used) {
    ++used_;
    last_used_time_s_ = time_s;
  } else {
    ++outliers_;
  }
  if (step.step_onset) {
    update.outcome = PairOutcome::kStep;
    update.step_mm = step.step_mm;
    update.step_onset_pair = pairs_ - (filter_->pairs_added() - *step.step_onset);
    ++steps_;
    last_used_time_s_ = time_s;
  }
  if (options_.learn_noise && pairs_ >= next_learning_) {
    Learn();
    next_learning_ = 2 * pairs_;
  }
  return update;
}

DriftTracker::Replay DriftTracker::ReplayHistory(const DriftNoise& noise) const {
  Replay r;
  r.filter.emplace(start_, start_pairs_, noise, options_.filter);  // steps tested: the noise is the candidate
  r.last_used_time_s = start_pairs_.back().time_s;
  for (const TimedPair& p : history_) {
    const DriftFilterStep s = r.filter->Add(p);
    r.log_likelihood += s.log_likelihood;
    if (s.used) {
      ++r.used;
      r.last_used_time_s = p.time_s;
    } else {
      ++r.outliers;
    }
    if (s.step_onset) {
      ++r.steps;
      r.last_used_time_s = p.time_s;
    }
  }
  return r;
}

// Maximum likelihood by coordinate search in log space. The likelihood is piecewise smooth
// only (the gate and the step test make discrete choices), so a derivative-free search; Ceres
// needs derivatives, and a few hundred replays of the filter cost well under a second here.
void DriftTracker::Learn() {
  std::array<double, 8> x = ToLog(noise_);
  const int coordinates = poses_.value_or(false) ? 8 : 7;  // no tool offset without poses
  double best = ReplayHistory(FromLog(x, noise_)).log_likelihood;
  std::array<double, 8> step{};
  for (int i = 0; i < 8; ++i) step[static_cast<std::size_t>(i)] = kCoordinates[static_cast<std::size_t>(i)].first_step;
  constexpr double kSmallestStep = 0.05;  // 5 % in σ or q: below what the likelihood resolves
  // A move must gain this much log-likelihood: less is no evidence (a likelihood ratio of 1 %),
  // and taking it would let flat directions (a random walk the data does not need) creep on.
  constexpr double kGain = 0.01;
  constexpr int kMaxReplays = 300;
  int replays = 1;
  while (replays < kMaxReplays) {
    bool improved = false;
    for (int i = 0; i < coordinates && replays < kMaxReplays; ++i) {
      const auto u = static_cast<std::size_t>(i);
      if (step[u] < kSmallestStep) continue;
      for (const double direction : {1.0, -1.0}) {
        std::array<double, 8> y = x;
        y[u] = std::clamp(x[u] + direction * step[u], kCoordinates[u].lower, kCoordinates[u].upper);
        if (y[u] == x[u]) continue;
        const double value = ReplayHistory(FromLog(y, noise_)).log_likelihood;
        ++replays;
        if (value > best + kGain) {
          best = value;
          x = y;
          improved = true;
          break;
        }
      }
    }
    if (!improved) {
      bool any = false;
      for (int i = 0; i < coordinates; ++i) {
        step[static_cast<std::size_t>(i)] *= 0.5;
        any = any || step[static_cast<std::size_t>(i)] >= kSmallestStep;
      }
      if (!any) break;
    }
  }
  noise_ = FromLog(x, noise_);
  Replay r = ReplayHistory(noise_);
  filter_ = std::move(r.filter);
  used_ = static_cast<int>(start_pairs_.size()) + r.used;
  outliers_ = r.outliers;
  steps_ = r.steps;
  last_used_time_s_ = r.last_used_time_s;
  learned_at_ = pairs_;
}

double DriftTracker::PredictedErrorMm(const Eigen::Vector3d& p_O, const std::optional<Eigen::Matrix3d>& R_F,
                                      double time_s) const {
  if (!filter_) return std::numeric_limits<double>::infinity();
  return std::sqrt(std::max(0.0, filter_->ToolCovariance(p_O, R_F, time_s).trace()));
}

DriftTrackerSummary DriftTracker::Summary(double time_s) const {
  DriftTrackerSummary s;
  s.time_s = time_s;
  s.alarm_threshold_mm = options_.alarm_threshold_mm;
  s.pairs = pairs_;
  s.noise = noise_;
  s.noise_learned_at = learned_at_;
  std::ostringstream m;
  m << std::fixed << std::setprecision(1);
  if (!filter_) {
    s.status = DriftTrackerStatus::kCollecting;
    s.working_point_O_mm = options_.working_point_O_mm.value_or(Eigen::Vector3d::Zero());
    s.predicted_error_mm = std::numeric_limits<double>::infinity();
    s.alarm = true;
    m << "collecting pairs for the start: " << start_pairs_.size() << " of " << options_.start_pairs;
    if (static_cast<int>(start_pairs_.size()) >= options_.start_pairs) m << " (" << start_.message << ")";
    s.message = m.str();
    return s;
  }
  s.calibration = filter_->CalibrationAt(time_s);
  s.calibration.method = options_.start.method;
  s.working_point_O_mm = working_point_O_;
  s.working_rotation_F = working_rotation_F_;
  s.predicted_error_mm = PredictedErrorMm(working_point_O_, working_rotation_F_, time_s);
  s.calibration.predicted_tre_mm = s.predicted_error_mm;
  const DriftState state = filter_->StateAt(time_s);
  s.drift_rate_mm_per_h = 3600.0 * state.rate_mm_per_s;
  s.drift_rate_sigma_mm_per_h = 3600.0 * std::sqrt(std::max(0.0, state.P.block<3, 3>(12, 12).trace()));
  s.tool_at_working_point_mm = filter_->ToolFor(working_point_O_, working_rotation_F_, time_s);
  s.drift_since_start_mm = s.tool_at_working_point_mm - start_tool_R_;
  s.seconds_since_last_used_pair = std::max(0.0, time_s - last_used_time_s_);
  s.pairs_used = used_;
  s.outliers = outliers_;
  s.steps = steps_;
  s.alarm = s.predicted_error_mm > options_.alarm_threshold_mm;
  s.status = s.alarm ? DriftTrackerStatus::kAlarm : DriftTrackerStatus::kTracking;
  if (s.alarm) {
    m << "predicted error " << 1000 * s.predicted_error_mm << " µm at the working point exceeds "
      << 1000 * options_.alarm_threshold_mm << " µm (" << std::setprecision(0) << s.seconds_since_last_used_pair
      << " s since the last good pair): a few moves of the robot re-anchor the calibration";
  } else {
    m << "tracking: predicted error " << 1000 * s.predicted_error_mm << " µm at the working point (threshold "
      << 1000 * options_.alarm_threshold_mm << " µm), drift " << 1000 * s.drift_rate_mm_per_h.norm() << " µm/h";
  }
  s.calibration.message = s.message = m.str();
  return s;
}

}  // namespace octcal
