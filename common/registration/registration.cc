#include "common/registration/registration.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include "common/random/splitmix64.h"

namespace octcal {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

Eigen::Vector3d Mean(const std::vector<Eigen::Vector3d>& v, const std::vector<double>* w = nullptr) {
  Eigen::Vector3d m = Eigen::Vector3d::Zero();
  double total = 0.0;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const double wi = w ? (*w)[i] : 1.0;
    m += wi * v[i];
    total += wi;
  }
  return m / total;
}

// p_R ≈ R·diag(s)·p_O + T with R as an angle-axis vector and s as signs times log-scales:
// S = diag(σ_a exp(log_scale_a)), σ_a = ±1 fixed (a per-axis scale may reverse an axis); with
// `shared` (similarity) all axes use log_scale[0].
struct ScaleForm {
  bool shared = false;
  Eigen::Vector3d sign = Eigen::Vector3d::Ones();
  template <typename T>
  void Apply(const T* log_scale, const Eigen::Vector3d& p, T* out) const {
    for (int a = 0; a < 3; ++a) out[a] = T(sign[a]) * exp(log_scale[shared ? 0 : a]) * T(p[a]);
  }
};

struct PairResidual {
  PairResidual(const Eigen::Vector3d& o, const Eigen::Vector3d& r, const ScaleForm& scale_form)
      : p_O(o), p_R(r), form(scale_form) {}
  template <typename T>
  bool operator()(const T* angle_axis, const T* log_scale, const T* t, T* residual) const {
    T scaled[3];
    form.Apply(log_scale, p_O, scaled);
    T rotated[3];
    ceres::AngleAxisRotatePoint(angle_axis, scaled, rotated);
    for (int a = 0; a < 3; ++a) residual[a] = T(p_R[a]) - (rotated[a] + t[a]);
    return true;
  }
  Eigen::Vector3d p_O, p_R;
  ScaleForm form;
};

// Full poses: R_i·o + t_i ≈ R·diag(s)·p_O + T.
struct PoseResidual {
  PoseResidual(const Eigen::Vector3d& o, const Eigen::Vector3d& t_flange, const Eigen::Matrix3d& R_flange,
               const ScaleForm& scale_form)
      : p_O(o), t_i(t_flange), R_i(R_flange), form(scale_form) {}
  template <typename T>
  bool operator()(const T* angle_axis, const T* log_scale, const T* t, const T* offset, T* residual) const {
    T scaled[3];
    form.Apply(log_scale, p_O, scaled);
    T rotated[3];
    ceres::AngleAxisRotatePoint(angle_axis, scaled, rotated);
    for (int a = 0; a < 3; ++a) {
      const T tip = T(R_i(a, 0)) * offset[0] + T(R_i(a, 1)) * offset[1] + T(R_i(a, 2)) * offset[2] + T(t_i[a]);
      residual[a] = tip - (rotated[a] + t[a]);
    }
    return true;
  }
  Eigen::Vector3d p_O, t_i;
  Eigen::Matrix3d R_i;
  ScaleForm form;
};

struct Estimate {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();
  Eigen::Vector3d T = Eigen::Vector3d::Zero();
  std::optional<Eigen::Vector3d> offset;
  Eigen::Vector3d Tip(const PointPair& p) const {
    return p.R_flange ? Eigen::Vector3d(*p.R_flange * *offset + p.p_R) : p.p_R;
  }
  double Error(const PointPair& p) const { return (Tip(p) - (R * scale.cwiseProduct(p.p_O) + T)).norm(); }
};

// Levenberg–Marquardt refinement of scale (per axis or shared) and tool offset, from `e`.
Estimate Refine(const std::vector<PointPair>& pairs, const std::vector<int>& use, ScaleModel scale, bool robust,
                Estimate e) {
  double aa[3];
  const Eigen::Matrix3d R_start = e.R;
  ceres::RotationMatrixToAngleAxis(ceres::ColumnMajorAdapter3x3(R_start.data()), aa);
  ScaleForm form;
  form.shared = scale == ScaleModel::kSimilarity;
  double log_s[3];
  for (int a = 0; a < 3; ++a) {
    form.sign[a] = e.scale[a] < 0.0 ? -1.0 : 1.0;
    log_s[a] = std::log(std::clamp(std::abs(e.scale[a]), 0.2, 5.0));
  }
  double t[3] = {e.T.x(), e.T.y(), e.T.z()};
  double o[3] = {0.0, 0.0, 0.0};
  if (e.offset) o[0] = e.offset->x(), o[1] = e.offset->y(), o[2] = e.offset->z();
  const bool shared = form.shared;
  ceres::Problem problem;
  ceres::LossFunction* loss = robust ? new ceres::CauchyLoss(0.005) : nullptr;
  for (int i : use) {
    const PointPair& p = pairs[static_cast<std::size_t>(i)];
    if (p.R_flange) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PoseResidual, 3, 3, 3, 3, 3>(
                                   new PoseResidual(p.p_O, p.p_R, *p.R_flange, form)),
                               loss, aa, log_s, t, o);
    } else {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PairResidual, 3, 3, 3, 3>(new PairResidual(p.p_O, p.p_R, form)), loss, aa,
          log_s, t);
    }
  }
  for (int a = 0; a < 3; ++a) {  // nominal OCT spacings are right to within a factor of 5
    problem.SetParameterLowerBound(log_s, a, std::log(0.2));
    problem.SetParameterUpperBound(log_s, a, std::log(5.0));
  }
  if (scale == ScaleModel::kRigid) {
    problem.SetParameterBlockConstant(log_s);
  } else if (scale == ScaleModel::kSimilarity) {
    problem.SetManifold(log_s, new ceres::SubsetManifold(3, {1, 2}));  // only log_s[0] is used
  }
  ceres::Solver::Options options;
  options.linear_solver_type = ceres::DENSE_QR;
  options.max_num_iterations = 200;
  options.function_tolerance = 1e-15;
  options.parameter_tolerance = 1e-15;
  options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(options, &problem, &summary);
  Estimate out = e;
  ceres::AngleAxisToRotationMatrix(aa, ceres::ColumnMajorAdapter3x3(out.R.data()));
  out.scale =
      form.sign.cwiseProduct(shared ? Eigen::Vector3d::Constant(std::exp(log_s[0]))
                                    : Eigen::Vector3d(std::exp(log_s[0]), std::exp(log_s[1]), std::exp(log_s[2])));
  out.T = Eigen::Vector3d(t[0], t[1], t[2]);
  if (e.offset) out.offset = Eigen::Vector3d(o[0], o[1], o[2]);
  return out;
}

// Closed-form fit of the translation-only pairs in `use` with the given method's core.
Estimate ClosedForm(const std::vector<PointPair>& pairs, const std::vector<int>& use, RegistrationMethod method,
                    bool similarity, const std::vector<double>* weights = nullptr) {
  std::vector<Eigen::Vector3d> o, r;
  for (int i : use) {
    o.push_back(pairs[static_cast<std::size_t>(i)].p_O);
    r.push_back(pairs[static_cast<std::size_t>(i)].p_R);
  }
  Estimate e;
  double s = 1.0;
  if (method == RegistrationMethod::kQt || method == RegistrationMethod::kQkt) {
    QuaternionRegistration(o, r, &e.R, &e.T);
    if (similarity) {  // Horn's scale for the rotation found: s = Σ q'·R p' / Σ |p'|²
      const Eigen::Vector3d mo = Mean(o), mr = Mean(r);
      double num = 0.0, den = 0.0;
      for (std::size_t i = 0; i < o.size(); ++i) {
        num += (r[i] - mr).dot(e.R * (o[i] - mo));
        den += (o[i] - mo).squaredNorm();
      }
      s = num / den;
      e.T = mr - s * e.R * mo;
    }
  } else {
    SvdRegistration(o, r, weights, similarity, &e.R, &s, &e.T);
  }
  e.scale = Eigen::Vector3d::Constant(s);
  return e;
}

// Linear (affine) start: M·p_i + T − R_i·o = t_i, with M = R·S, is linear in (M, T, o) (o only
// with full poses; 12 or 15 unknowns). M is split into rotation and scale by its polar
// decomposition M = Q·P (Q = U Vᵀ from the SVD). A negative det M says the OCT frame is mirrored
// relative to the robot's: with `allow_mirror` (per-axis scale) the mirror goes into the depth
// scale's sign (R = Q·diag(1, 1, −1) is then a rotation); otherwise R is the nearest rotation.
struct LinearFit {
  Estimate start;
  double det_M = 0.0;
};

LinearFit LinearStart(const std::vector<PointPair>& pairs, const std::vector<int>& use, bool allow_mirror) {
  const bool poses = pairs[static_cast<std::size_t>(use.front())].R_flange.has_value();
  const Eigen::Index unknowns = poses ? 15 : 12;
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(3 * static_cast<Eigen::Index>(use.size()), unknowns);
  Eigen::VectorXd b(3 * static_cast<Eigen::Index>(use.size()));
  for (std::size_t k = 0; k < use.size(); ++k) {
    const PointPair& p = pairs[static_cast<std::size_t>(use[k])];
    for (int a = 0; a < 3; ++a) {
      const Eigen::Index row = 3 * static_cast<Eigen::Index>(k) + a;
      for (int c = 0; c < 3; ++c) A(row, 3 * a + c) = p.p_O[c];
      A(row, 9 + a) = 1.0;
      if (poses) {
        for (int c = 0; c < 3; ++c) A(row, 12 + c) = -(*p.R_flange)(a, c);
      }
      b(row) = p.p_R[a];
    }
  }
  const Eigen::VectorXd x = A.colPivHouseholderQr().solve(b);
  Eigen::Matrix3d M;
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) M(a, c) = x(3 * a + c);
  LinearFit fit;
  fit.det_M = M.determinant();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d Q = svd.matrixU() * svd.matrixV().transpose();
  Eigen::Vector3d sign = Eigen::Vector3d::Ones();
  if (Q.determinant() < 0.0) {
    if (allow_mirror) {
      sign.z() = -1.0;
      Q = Q * sign.asDiagonal();
    } else {
      Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
      D(2, 2) = -1.0;
      Q = svd.matrixU() * D * svd.matrixV().transpose();
    }
  }
  fit.start.R = Q;
  fit.start.T = x.segment<3>(9);
  if (poses) fit.start.offset = Eigen::Vector3d(x.segment<3>(12));
  // Scale start: the diagonal of Rᵀ M (its sign is `sign`).
  const Eigen::Vector3d diag = (Q.transpose() * M).diagonal();
  for (int a = 0; a < 3; ++a) fit.start.scale[a] = sign[a] * std::clamp(std::abs(diag[a]), 0.2, 5.0);
  return fit;
}

std::string Degeneracy(const std::vector<PointPair>& pairs, ScaleModel scale) {
  std::vector<Eigen::Vector3d> o;
  for (const PointPair& p : pairs) o.push_back(p.p_O);
  const Eigen::Vector3d m = Mean(o);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : o) C += (p - m) * (p - m).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C / static_cast<double>(o.size()));
  const Eigen::Vector3d spread = eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();  // ascending
  if (spread[2] < 1e-6) return "all OCT points coincide: nothing about the rotation can be observed";
  if (spread[1] < 1e-3 * spread[2]) {
    return "the OCT points are collinear: the rotation about their line cannot be observed (move along a "
           "second direction)";
  }
  if (scale == ScaleModel::kPerAxis && spread[0] < 1e-3 * spread[2]) {
    return "the OCT points are coplanar: the scale normal to their plane cannot be observed (move out of "
           "the plane, or use a rigid or similarity model)";
  }
  return "";
}

}  // namespace

bool RegistrationOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!(ransac_threshold_mm >= 0.0)) {
    why << "ransac_threshold_mm must be ≥ 0 (0 = automatic)";
  } else if (ransac_iterations < 1) {
    why << "ransac_iterations must be ≥ 1";
  } else if (!(kalman_measurement_sigma_mm >= 0.0) || !(kalman_process_sigma_mm > 0.0)) {
    why << "Kalman noise: measurement σ ≥ 0 (0 = estimated), process σ > 0";
  } else if (!(tre_distance_mm >= 0.0)) {
    why << "tre_distance_mm must be ≥ 0";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

Eigen::Matrix4d RegistrationSummary::Matrix() const {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  M.topLeftCorner<3, 3>() = R * scale.asDiagonal();
  M.topRightCorner<3, 1>() = T;
  return M;
}

void SvdRegistration(const std::vector<Eigen::Vector3d>& p_O, const std::vector<Eigen::Vector3d>& p_R,
                     const std::vector<double>* weights, bool with_scale, Eigen::Matrix3d* R, double* s,
                     Eigen::Vector3d* T) {
  const Eigen::Vector3d mo = Mean(p_O, weights), mr = Mean(p_R, weights);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  double variance = 0.0;
  for (std::size_t i = 0; i < p_O.size(); ++i) {
    const double w = weights ? (*weights)[i] : 1.0;
    H += w * (p_O[i] - mo) * (p_R[i] - mr).transpose();
    variance += w * (p_O[i] - mo).squaredNorm();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0) D(2, 2) = -1.0;  // reflection
  *R = svd.matrixV() * D * svd.matrixU().transpose();
  *s = with_scale ? (svd.singularValues().asDiagonal() * D).trace() / variance : 1.0;
  *T = mr - *s * *R * mo;
}

void QuaternionRegistration(const std::vector<Eigen::Vector3d>& p_O, const std::vector<Eigen::Vector3d>& p_R,
                            Eigen::Matrix3d* R, Eigen::Vector3d* T) {
  const Eigen::Vector3d mo = Mean(p_O), mr = Mean(p_R);
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();  // S_ab = Σ p'_a q'_b
  for (std::size_t i = 0; i < p_O.size(); ++i) S += (p_O[i] - mo) * (p_R[i] - mr).transpose();
  // Horn's N: its largest eigenvector is the quaternion (w, x, y, z) of R.
  Eigen::Matrix4d N;
  N << S(0, 0) + S(1, 1) + S(2, 2), S(1, 2) - S(2, 1), S(2, 0) - S(0, 2), S(0, 1) - S(1, 0), S(1, 2) - S(2, 1),
      S(0, 0) - S(1, 1) - S(2, 2), S(0, 1) + S(1, 0), S(2, 0) + S(0, 2), S(2, 0) - S(0, 2), S(0, 1) + S(1, 0),
      -S(0, 0) + S(1, 1) - S(2, 2), S(1, 2) + S(2, 1), S(0, 1) - S(1, 0), S(2, 0) + S(0, 2), S(1, 2) + S(2, 1),
      -S(0, 0) - S(1, 1) + S(2, 2);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(N);
  const Eigen::Vector4d q = eig.eigenvectors().col(3);
  *R = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  *T = mr - *R * mo;
}

std::vector<Eigen::Vector3d> KalmanSmoothTrack(const std::vector<Eigen::Vector3d>& z,
                                               const std::vector<Eigen::Vector3d>& p_R, const Eigen::Matrix3d& R_hat,
                                               double sigma_m, double sigma_p) {
  const std::size_t n = z.size();
  if (n == 0) return {};
  // Isotropic covariances stay isotropic: P is a scalar times I.
  std::vector<Eigen::Vector3d> x(n), x_prior(n);
  std::vector<double> P(n), P_prior(n);
  const double r = sigma_m * sigma_m, q = sigma_p * sigma_p;
  x[0] = x_prior[0] = z[0];
  P[0] = P_prior[0] = r;
  for (std::size_t k = 1; k < n; ++k) {
    x_prior[k] = x[k - 1] + R_hat.transpose() * (p_R[k] - p_R[k - 1]);
    P_prior[k] = P[k - 1] + q;
    const double K = P_prior[k] / (P_prior[k] + r);
    x[k] = x_prior[k] + K * (z[k] - x_prior[k]);
    P[k] = (1.0 - K) * P_prior[k];
  }
  // Rauch–Tung–Striebel: x_s,k = x_k + C_k (x_s,k+1 − x⁻_k+1), C_k = P_k / P⁻_k+1.
  std::vector<Eigen::Vector3d> smooth = x;
  for (std::size_t k = n - 1; k-- > 0;) {
    const double C = P[k] / P_prior[k + 1];
    smooth[k] = x[k] + C * (smooth[k + 1] - x_prior[k + 1]);
  }
  return smooth;
}

RegistrationSummary Register(const std::vector<PointPair>& pairs, const RegistrationOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("registration: " + error);
  RegistrationSummary out;
  out.method = options.method;
  out.scale_model = options.scale;
  const std::size_t n = pairs.size();
  const bool poses = n > 0 && pairs.front().R_flange.has_value();
  for (std::size_t i = 0; i < n; ++i) {
    const PointPair& p = pairs[i];
    if (!p.p_O.allFinite() || !p.p_R.allFinite() || (p.R_flange && !p.R_flange->allFinite())) {
      out.status = RegistrationStatus::kInvalidPairs;
      out.message = "pair " + std::to_string(i) + " has a coordinate that is not finite";
      return out;
    }
    if (p.R_flange.has_value() != poses) {
      out.status = RegistrationStatus::kMixedPairs;
      out.message = "frames mix tip positions and full poses";
      return out;
    }
  }
  const int unknowns = 6 +
                       (options.scale == ScaleModel::kSimilarity ? 1
                        : options.scale == ScaleModel::kPerAxis  ? 3
                                                                 : 0) +
                       (poses ? 3 : 0);
  const std::size_t min_pairs = poses ? 6 : 3;
  if (n < min_pairs) {
    out.status = RegistrationStatus::kTooFewPairs;
    out.message = "need at least " + std::to_string(min_pairs) + " pairs, got " + std::to_string(n);
    return out;
  }
  if (const std::string why = Degeneracy(pairs, options.scale); !why.empty()) {
    out.status = RegistrationStatus::kDegenerate;
    out.message = why;
    return out;
  }

  std::vector<int> all(n);
  std::iota(all.begin(), all.end(), 0);
  // A rotation cannot map a mirrored frame; only the per-axis model can reverse an axis.
  if (options.scale != ScaleModel::kPerAxis && n >= 10 && LinearStart(pairs, all, false).det_M < 0.0) {
    out.status = RegistrationStatus::kMirroredFrame;
    out.message =
        "the OCT frame is mirrored relative to the robot's (the affine fit of the pairs has a negative "
        "determinant): no rotation maps one onto the other; use the per-axis scale model, which can "
        "reverse an axis";
    return out;
  }
  const bool similarity = options.scale == ScaleModel::kSimilarity;
  const bool robust = options.method == RegistrationMethod::kRobust;

  // The estimator applied to a subset (also used for leave-one-out).
  const bool per_axis = options.scale == ScaleModel::kPerAxis;
  auto fit_on = [&](const std::vector<PointPair>& data, const std::vector<int>& subset) {
    if (poses) {
      Estimate start = LinearStart(data, subset, per_axis).start;
      if (!per_axis) start.scale = Eigen::Vector3d::Ones();
      return Refine(data, subset, options.scale, false, start);
    }
    Estimate estimate = ClosedForm(data, subset, robust ? RegistrationMethod::kSvdt : options.method, similarity);
    if (per_axis) {
      // The closed forms give rotations only: a mirrored OCT frame starts from the affine fit
      // (which needs more than the 12 equations of 4 pairs to be determined).
      if (subset.size() > 4) {
        const LinearFit linear = LinearStart(data, subset, true);
        if (linear.det_M < 0.0) estimate = linear.start;
      }
      estimate = Refine(data, subset, options.scale, false, estimate);
    }
    return estimate;
  };
  auto fit = [&](const std::vector<int>& subset) { return fit_on(pairs, subset); };

  std::vector<int> use = all;
  Estimate e;
  std::vector<PointPair> working = pairs;  // QKT replaces p_O by the smoothed track
  if (options.method == RegistrationMethod::kQkt && !poses) {
    const Estimate first = fit(all);
    double sum = 0.0;
    for (const PointPair& p : pairs) sum += std::pow(first.Error(p), 2);
    const double sigma_m = options.kalman_measurement_sigma_mm > 0.0
                               ? options.kalman_measurement_sigma_mm
                               : std::sqrt(sum / std::max(1.0, 3.0 * static_cast<double>(n) - unknowns));
    std::vector<Eigen::Vector3d> z, r;
    for (const PointPair& p : pairs) {
      z.push_back(p.p_O);
      r.push_back(p.p_R);
    }
    out.filtered_p_O = KalmanSmoothTrack(z, r, first.R, sigma_m, options.kalman_process_sigma_mm);
    for (std::size_t i = 0; i < n; ++i) working[i].p_O = out.filtered_p_O[i];
  }
  auto fit_working = [&](const std::vector<int>& subset) { return fit_on(working, subset); };
  e = fit_working(all);

  if (robust) {
    // Threshold: 4 × the robust residual scale of the all-point fit (≥ 5 µm).
    std::vector<double> r0;
    for (const PointPair& p : pairs) r0.push_back(e.Error(p));
    std::vector<double> sorted = r0;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(n / 2), sorted.end());
    const double scale0 = 1.4826 * sorted[n / 2];
    const double threshold =
        options.ransac_threshold_mm > 0.0 ? options.ransac_threshold_mm : std::max(0.005, 4.0 * scale0);
    SplitMix64 rng(options.seed);
    std::vector<int> best;
    const std::size_t sample_size = poses ? 6 : 3;
    for (int it = 0; it < options.ransac_iterations; ++it) {
      std::vector<int> sample;
      while (sample.size() < sample_size) {
        const int c = static_cast<int>(rng.Next() % n);
        if (std::find(sample.begin(), sample.end(), c) == sample.end()) sample.push_back(c);
      }
      std::vector<PointPair> sub;
      for (int c : sample) sub.push_back(pairs[static_cast<std::size_t>(c)]);
      if (!Degeneracy(sub, ScaleModel::kRigid).empty()) continue;
      const Estimate candidate = fit(sample);
      std::vector<int> inliers;
      for (std::size_t i = 0; i < n; ++i) {
        if (candidate.Error(pairs[i]) < threshold) inliers.push_back(static_cast<int>(i));
      }
      if (inliers.size() > best.size()) best = inliers;
    }
    if (best.size() < min_pairs) best = all;
    // Iteratively reweighted refit on the consensus (Cauchy weights, width = threshold / 2).
    use = best;
    e = fit(use);
    for (int it = 0; it < 10 && !poses && options.scale != ScaleModel::kPerAxis; ++it) {
      std::vector<double> w;
      for (int i : use) {
        const double u = e.Error(pairs[static_cast<std::size_t>(i)]) / (0.5 * threshold);
        w.push_back(1.0 / (1.0 + u * u));
      }
      const Estimate next = ClosedForm(pairs, use, RegistrationMethod::kSvdt, similarity, &w);
      e = next;
    }
    use.clear();
    for (std::size_t i = 0; i < n; ++i) {
      if (e.Error(pairs[i]) < threshold) use.push_back(static_cast<int>(i));
    }
    if (use.size() < min_pairs) use = best;
    e = fit(use);
  }

  out.R = e.R;
  out.scale = e.scale;
  out.T = e.T;
  out.tool_offset_mm = e.offset;
  out.inlier.assign(n, false);
  for (int i : use) out.inlier[static_cast<std::size_t>(i)] = true;
  // Residuals e_i against the measured (not filtered) OCT points.
  double sum_sq = 0.0;
  for (int i : use) {
    const double r = e.Error(pairs[static_cast<std::size_t>(i)]);
    out.residuals_mm.push_back(r);
    sum_sq += r * r;
  }
  // Leave-one-out: refit without pair i, predict it.
  if (use.size() > min_pairs) {
    for (std::size_t k = 0; k < use.size(); ++k) {
      std::vector<int> rest = use;
      rest.erase(rest.begin() + static_cast<long>(k));
      const Estimate loo = fit_working(rest);
      out.loo_errors_mm.push_back(loo.Error(pairs[static_cast<std::size_t>(use[k])]));
    }
  }

  // Uncertainty. σ² per axis from the residuals (3N − unknowns degrees of freedom).
  const double dof = std::max(1.0, 3.0 * static_cast<double>(use.size()) - unknowns);
  const double sigma2 = sum_sq / dof;
  out.fle_rms_mm = std::sqrt(3.0 * sigma2);
  std::vector<Eigen::Vector3d> o;
  for (int i : use) o.push_back(pairs[static_cast<std::size_t>(i)].p_O);
  const Eigen::Vector3d centroid = Mean(o);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (const auto& p : o) C += (p - centroid) * (p - centroid).transpose();
  C /= static_cast<double>(o.size());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(C);
  // Fitzpatrick et al. 1998: TRE² = FLE²/N (1 + ⅓ Σ_k d_k² / f_k²), with f_k² the fiducials'
  // mean squared distance from principal axis k (λ_j + λ_l) and, for a target at distance d
  // in a random direction, d_k² averaging ⅔ d².
  double sum_ratio = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double f2 = eig.eigenvalues().sum() - eig.eigenvalues()[k];
    sum_ratio += (2.0 / 3.0) * options.tre_distance_mm * options.tre_distance_mm / std::max(f2, 1e-12);
  }
  out.predicted_tre_mm =
      std::sqrt(out.fle_rms_mm * out.fle_rms_mm / static_cast<double>(o.size()) * (1.0 + sum_ratio / 3.0));
  // Rotation covariance of the linearised fit: σ² (Σ [a_i]×ᵀ [a_i]×)⁻¹, a_i = R (p_i − p̄).
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
  for (const auto& p : o) {
    const Eigen::Vector3d a = e.R * e.scale.cwiseProduct(p - centroid);
    Eigen::Matrix3d X;
    X << 0, -a.z(), a.y(), a.z(), 0, -a.x(), -a.y(), a.x(), 0;
    J += X.transpose() * X;
  }
  const Eigen::Matrix3d rotation_cov = sigma2 * J.inverse();
  out.rotation_stderr_deg = std::sqrt(std::max(0.0, rotation_cov.trace())) * kRadToDeg;
  // 90 % bound on the error angle |θ|, θ ~ N(0, Σ_θ), by Monte Carlo (deterministic). σ² is
  // itself estimated from `dof` residuals, so each draw also rescales it by dof / χ²_dof (the
  // predictive distribution); otherwise few points would give too tight a bound.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> cov_eig(rotation_cov);
  const Eigen::Vector3d sd = cov_eig.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  SplitMix64 rng(options.seed ^ 0xB0B0ULL);
  std::vector<double> angles(4000);
  const int chi_dof = static_cast<int>(std::min(dof, 2000.0));
  for (double& a : angles) {
    double chi2 = 0.0;
    for (int k = 0; k < chi_dof; ++k) chi2 += std::pow(rng.Gaussian(), 2);
    const double inflate = std::sqrt(chi_dof / std::max(chi2, 1e-12));
    a = inflate * Eigen::Vector3d(sd.x() * rng.Gaussian(), sd.y() * rng.Gaussian(), sd.z() * rng.Gaussian()).norm();
  }
  std::nth_element(angles.begin(), angles.begin() + 3600, angles.end());
  out.rotation_bound90_deg = angles[3600] * kRadToDeg;

  std::ostringstream report;
  double mean = 0.0;
  for (double r : out.residuals_mm) mean += r;
  mean /= static_cast<double>(out.residuals_mm.size());
  report << ToString(options.method) << " (" << ToString(options.scale) << ") on " << use.size() << " of " << n
         << " pairs: mean e_i " << 1000.0 * mean << " µm, predicted TRE " << 1000.0 * out.predicted_tre_mm << " µm at "
         << options.tre_distance_mm << " mm";
  out.message = report.str();
  out.status = RegistrationStatus::kOk;
  return out;
}

}  // namespace octcal
