#include "common/estimation/drift_filter.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <boost/math/distributions/chi_squared.hpp>

namespace octcal {
namespace {

using Matrix15 = Eigen::Matrix<double, 15, 15>;
using Vector15 = Eigen::Matrix<double, 15, 1>;
using Matrix3x15 = Eigen::Matrix<double, 3, 15>;

// Blocks of the error state δ = (δθ, δℓ, δc, δo, δv).
constexpr int kTheta = 0, kScale = 3, kC = 6, kOffset = 9, kRate = 12;
constexpr double kLog2Pi = 1.8378770664093453;

Eigen::Matrix3d Skew(const Eigen::Vector3d& a) {
  Eigen::Matrix3d m;
  m << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
  return m;
}

bool Finite(const Eigen::Vector3d& v) { return v.allFinite(); }

}  // namespace

double ChiSquaredQuantile(double p, int dof) {
  return boost::math::quantile(boost::math::chi_squared_distribution<double>(dof), p);
}

bool DriftNoise::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!Finite(tip_sigma_O_mm) || tip_sigma_O_mm.minCoeff() <= 0.0 || tip_sigma_O_mm.maxCoeff() >= 1.0) {
    why << "tip_sigma_O_mm must be in (0, 1) mm on every axis";
  } else if (!(robot_sigma_mm >= 0.0 && robot_sigma_mm < 1.0)) {
    why << "robot_sigma_mm must be in [0, 1)";
  } else if (!(translation_mm2_per_s >= 0.0 && std::isfinite(translation_mm2_per_s)) ||
             !(rate_mm2_per_s3 >= 0.0 && std::isfinite(rate_mm2_per_s3)) ||
             !(rotation_rad2_per_s >= 0.0 && std::isfinite(rotation_rad2_per_s)) ||
             !(log_scale_per_s >= 0.0 && std::isfinite(log_scale_per_s)) ||
             !(offset_mm2_per_s >= 0.0 && std::isfinite(offset_mm2_per_s))) {
    why << "process noise densities must be finite and ≥ 0";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

bool DriftFilterOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!(gate_probability > 0.0 && gate_probability < 0.5)) {
    why << "gate_probability must be in (0, 0.5)";
  } else if (!(step_probability > 0.0 && step_probability < 0.5)) {
    why << "step_probability must be in (0, 0.5)";
  } else if (step_window < 1 || step_window > 1000) {
    why << "step_window must be in [1, 1000]";
  } else if (step_min_pairs < 1 || step_min_pairs > step_window) {
    why << "step_min_pairs must be in [1, step_window]";
  } else if (!(initial_rate_sigma_mm_per_h > 0.0 && std::isfinite(initial_rate_sigma_mm_per_h))) {
    why << "initial_rate_sigma_mm_per_h must be > 0";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

DriftFilter::DriftFilter(const RegistrationSummary& start, const std::vector<TimedPair>& pairs, const DriftNoise& noise,
                         const DriftFilterOptions& options)
    : noise_(noise), options_(options) {
  std::string error;
  if (!noise.IsValid(&error)) throw std::invalid_argument("drift filter noise: " + error);
  if (!options.IsValid(&error)) throw std::invalid_argument("drift filter: " + error);
  if (!start.ok() || pairs.empty()) throw std::invalid_argument("drift filter: needs a calibration and its pairs");
  gate_nis_ = ChiSquaredQuantile(1.0 - options.gate_probability, 3);
  step_threshold_ = ChiSquaredQuantile(1.0 - options.step_probability / options.step_window, 3);

  centre_O_.setZero();
  for (const TimedPair& p : pairs) centre_O_ += p.pair.p_O;
  centre_O_ /= static_cast<double>(pairs.size());
  has_offset_ = start.tool_offset_mm.has_value();
  fixed_scale_ = start.scale_model == ScaleModel::kRigid;
  if (start.scale_model == ScaleModel::kSimilarity) {
    throw std::invalid_argument("drift filter: the model has per-axis or rigid scale, not similarity");
  }
  for (int a = 0; a < 3; ++a) sign_[a] = start.scale[a] < 0.0 ? -1.0 : 1.0;
  state_.R = start.R;
  state_.log_scale = start.scale.cwiseAbs().array().log().matrix();
  state_.c_mm = start.Apply(centre_O_);
  if (has_offset_) state_.offset_mm = *start.tool_offset_mm;
  state_.time_s = pairs.front().time_s;
  for (const TimedPair& p : pairs) state_.time_s = std::max(state_.time_s, p.time_s);

  // P: the Gauss–Newton covariance of the start's fit, (Σ Hᵀ R_m⁻¹ H)⁻¹, with a prior on the
  // drift rate (which one instant cannot show) and, without poses, no offset at all.
  Matrix15 information = Matrix15::Zero();
  for (const TimedPair& p : pairs) {
    Eigen::Vector3d r;
    Matrix3x15 H;
    Eigen::Matrix3d R_m;
    Residual(state_, p.pair, &r, &H, &R_m);
    information += H.transpose() * R_m.inverse() * H;
  }
  const double rate_sigma = options.initial_rate_sigma_mm_per_h / 3600.0;
  information.block<3, 3>(kRate, kRate) += Eigen::Matrix3d::Identity() / (rate_sigma * rate_sigma);
  if (!has_offset_) information.block<3, 3>(kOffset, kOffset) = Eigen::Matrix3d::Identity();
  if (fixed_scale_) {
    information.middleRows<3>(kScale).setZero();
    information.middleCols<3>(kScale).setZero();
    information.block<3, 3>(kScale, kScale) = Eigen::Matrix3d::Identity();
  }
  Eigen::LDLT<Matrix15> ldlt(information);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) {
    throw std::invalid_argument("drift filter: the start pairs do not determine the calibration");
  }
  state_.P = ldlt.solve(Matrix15::Identity());
  state_.P = 0.5 * (state_.P + state_.P.transpose()).eval();
  // Parameters the model holds fixed have no uncertainty and no noise (see Predict).
  for (const auto& [fixed, block] : {std::pair{!has_offset_, kOffset}, std::pair{fixed_scale_, kScale}}) {
    if (!fixed) continue;
    state_.P.middleRows<3>(block).setZero();
    state_.P.middleCols<3>(block).setZero();
  }
}

Matrix15 DriftFilter::Transition(double dt) const {
  Matrix15 F = Matrix15::Identity();
  F.block<3, 3>(kC, kRate) = dt * Eigen::Matrix3d::Identity();
  return F;
}

void DriftFilter::Predict(DriftState* s, double time_s) const {
  const double dt = time_s - s->time_s;
  if (!(dt > 0.0)) return;
  s->c_mm += dt * s->rate_mm_per_s;
  const Matrix15 F = Transition(dt);
  Matrix15 Q = Matrix15::Zero();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const double qa = noise_.rate_mm2_per_s3;
  Q.block<3, 3>(kTheta, kTheta) = noise_.rotation_rad2_per_s * dt * I;
  if (!fixed_scale_) Q.block<3, 3>(kScale, kScale) = noise_.log_scale_per_s * dt * I;
  Q.block<3, 3>(kC, kC) = (noise_.translation_mm2_per_s * dt + qa * dt * dt * dt / 3.0) * I;
  Q.block<3, 3>(kC, kRate) = Q.block<3, 3>(kRate, kC) = qa * dt * dt / 2.0 * I;
  Q.block<3, 3>(kRate, kRate) = qa * dt * I;
  if (has_offset_) Q.block<3, 3>(kOffset, kOffset) = noise_.offset_mm2_per_s * dt * I;
  s->P = F * s->P * F.transpose() + Q;
  s->time_s = time_s;
}

void DriftFilter::Residual(const DriftState& s, const PointPair& p, Eigen::Vector3d* r, Matrix3x15* H,
                           Eigen::Matrix3d* R_m) const {
  const Eigen::Vector3d scale = sign_.cwiseProduct(s.log_scale.array().exp().matrix());
  const Eigen::Vector3d q = p.p_O - centre_O_;
  const Eigen::Vector3d a = s.R * scale.cwiseProduct(q);
  const Eigen::Vector3d tip = p.R_flange && has_offset_ ? Eigen::Vector3d(*p.R_flange * s.offset_mm + p.p_R) : p.p_R;
  *r = tip - (a + s.c_mm);
  H->setZero();
  H->block<3, 3>(0, kTheta) = -Skew(a);
  H->block<3, 3>(0, kScale) = s.R * scale.cwiseProduct(q).asDiagonal();
  H->block<3, 3>(0, kC).setIdentity();
  if (p.R_flange && has_offset_) H->block<3, 3>(0, kOffset) = -*p.R_flange;
  *R_m = s.R * noise_.tip_sigma_O_mm.cwiseAbs2().asDiagonal() * s.R.transpose() +
         noise_.robot_sigma_mm * noise_.robot_sigma_mm * Eigen::Matrix3d::Identity();
}

void DriftFilter::Inject(const Vector15& dx, DriftState* s) {
  const Eigen::Vector3d theta = dx.segment<3>(kTheta);
  if (theta.norm() > 0.0) s->R = Eigen::AngleAxisd(theta.norm(), theta.normalized()).toRotationMatrix() * s->R;
  s->log_scale += dx.segment<3>(kScale);
  s->c_mm += dx.segment<3>(kC);
  s->offset_mm += dx.segment<3>(kOffset);
  s->rate_mm_per_s += dx.segment<3>(kRate);
}

DriftFilterStep DriftFilter::Add(const TimedPair& timed) {
  const double dt = std::max(0.0, timed.time_s - state_.time_s);
  Predict(&state_, timed.time_s);
  const Matrix15 F = Transition(dt);
  for (Onset& o : onsets_) o.Psi = (F * o.Psi).eval();
  Onset fresh;
  fresh.index = added_;
  fresh.Psi.setZero();
  fresh.Psi.middleRows<3>(kC).setIdentity();
  onsets_.push_back(fresh);
  if (static_cast<int>(onsets_.size()) > options_.step_window) onsets_.erase(onsets_.begin());
  ++added_;

  DriftFilterStep step;
  Eigen::Vector3d r;
  Matrix3x15 H;
  Eigen::Matrix3d R_m;
  Residual(state_, timed.pair, &r, &H, &R_m);
  const Eigen::Matrix3d S = H * state_.P * H.transpose() + R_m;
  const Eigen::LLT<Eigen::Matrix3d> S_llt(S);
  const Eigen::Matrix3d S_inv = S_llt.solve(Eigen::Matrix3d::Identity());
  step.residual_mm = r;
  step.nis = r.dot(S_inv * r);
  step.used = step.nis <= gate_nis_;
  const double log_det = 2.0 * S_llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  step.log_likelihood = -0.5 * (3.0 * kLog2Pi + log_det + std::min(step.nis, gate_nis_));

  for (Onset& o : onsets_) {
    const Eigen::Matrix3d G = H * o.Psi;
    o.C += G.transpose() * S_inv * G;
    o.d += G.transpose() * S_inv * r;
    o.nis_sum += step.nis;
    ++o.pairs;
  }
  if (step.used) {
    const Eigen::Matrix<double, 15, 3> K = state_.P * H.transpose() * S_inv;
    const Matrix15 I_KH = Matrix15::Identity() - K * H;
    Inject(K * r, &state_);
    state_.P = I_KH * state_.P * I_KH.transpose() + K * R_m * K.transpose();
    state_.P = 0.5 * (state_.P + state_.P.transpose()).eval();
    for (Onset& o : onsets_) o.Psi = (I_KH * o.Psi).eval();
  }

  // The step test over the onsets tried.
  double best_llr = 0.0;
  const Onset* best = options_.test_steps ? BestOnset(true, &best_llr) : nullptr;
  if (best) {
    const Eigen::Matrix3d C_inv = best->C.ldlt().solve(Eigen::Matrix3d::Identity());
    const Eigen::Vector3d nu = C_inv * best->d;
    Inject(best->Psi * nu, &state_);
    state_.P += best->Psi * C_inv * best->Psi.transpose();
    state_.P = 0.5 * (state_.P + state_.P.transpose()).eval();
    step.step_onset = best->index;
    step.step_mm = nu;
    onsets_.clear();
  }
  return step;
}

const DriftFilter::Onset* DriftFilter::BestOnset(bool confirmed, double* llr) const {
  const Onset* best = nullptr;
  *llr = 0.0;
  for (const Onset& o : onsets_) {
    if ((o.pairs >= options_.step_min_pairs) != confirmed) continue;
    const Eigen::LDLT<Eigen::Matrix3d> C_ldlt(o.C);
    if (C_ldlt.info() != Eigen::Success || !C_ldlt.isPositive()) continue;
    const double value = o.d.dot(C_ldlt.solve(o.d));
    const bool explained =
        o.pairs == 1 || o.nis_sum - value <= ChiSquaredQuantile(1.0 - options_.gate_probability, 3 * o.pairs - 3);
    if (explained && value > step_threshold_ && value > *llr) {
      *llr = value;
      best = &o;
    }
  }
  return best;
}

DriftState DriftFilter::StateAt(double time_s) const {
  DriftState s = state_;
  Predict(&s, time_s);
  return s;
}

RegistrationSummary DriftFilter::CalibrationAt(double time_s) const {
  const DriftState s = StateAt(time_s);
  RegistrationSummary out;
  out.status = RegistrationStatus::kOk;
  out.scale_model = ScaleModel::kPerAxis;
  out.R = s.R;
  out.scale = sign_.cwiseProduct(s.log_scale.array().exp().matrix());
  out.T = s.c_mm - s.R * out.scale.cwiseProduct(centre_O_);
  if (has_offset_) out.tool_offset_mm = s.offset_mm;
  return out;
}

Eigen::Vector3d DriftFilter::ToolFor(const Eigen::Vector3d& p_O, const std::optional<Eigen::Matrix3d>& R_F,
                                     double time_s) const {
  const DriftState s = StateAt(time_s);
  const Eigen::Vector3d scale = sign_.cwiseProduct(s.log_scale.array().exp().matrix());
  const Eigen::Vector3d X = s.R * scale.cwiseProduct(p_O - centre_O_) + s.c_mm;
  return R_F && has_offset_ ? Eigen::Vector3d(X - *R_F * s.offset_mm) : X;
}

Eigen::Matrix3d DriftFilter::ToolCovariance(const Eigen::Vector3d& p_O, const std::optional<Eigen::Matrix3d>& R_F,
                                            double time_s) const {
  // The measurement Jacobian H of a pair at (p_O, R_F): the residual's part due to the estimate.
  const DriftState s = StateAt(time_s);
  PointPair probe;
  probe.p_O = p_O;
  probe.p_R.setZero();
  probe.R_flange = R_F;
  Eigen::Vector3d r;
  Matrix3x15 H;
  Eigen::Matrix3d R_m;
  Residual(s, probe, &r, &H, &R_m);
  Matrix15 P = s.P;
  double llr = 0.0;
  if (const Onset* pending = options_.test_steps ? BestOnset(false, &llr) : nullptr) {
    const Eigen::Matrix3d C_inv = pending->C.ldlt().solve(Eigen::Matrix3d::Identity());
    const Eigen::Vector3d nu = C_inv * pending->d;
    P += pending->Psi * (nu * nu.transpose() + C_inv) * pending->Psi.transpose();
  }
  return H * P * H.transpose();
}

}  // namespace octcal
