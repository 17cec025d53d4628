#pragma once

/// @file
/// Hand-eye calibration by point registration (paper §III-C): find p_R = R·S·p_O + T from
/// pairs of OCT tip positions p_O (corrected, mm) and robot tip positions p_R (mm), where S is
/// identity (rigid), s·I (similarity) or diag(s_x, s_y, s_z) (per-axis scale, for OCT spacings
/// that are not exactly known). X_RO = [R·S | T] maps OCT to robot.
///
/// Methods:
/// - SVDT (Arun et al. 1987, Umeyama 1991): with centred sets P, Q, H = Σ p_i q_iᵀ = U Σ Vᵀ,
///   R = V diag(1, 1, det(V Uᵀ)) Uᵀ (the reflection case flips the weakest axis),
///   T = q̄ − R p̄; similarity: s = tr(Σ D) / Σ|p_i|².
/// - QT (Horn 1987): the unit quaternion maximising Σ q_i · (R p_i) is the eigenvector of the
///   largest eigenvalue of the symmetric 4×4 matrix N built from H.
/// - QKT: QT after a linear Kalman filter + Rauch–Tung–Striebel smoother on the OCT track
///   (see KalmanSmoothTrack).
/// - robust (default): RANSAC over 3-point samples, then iteratively reweighted SVDT with
///   Cauchy weights; outliers are reported, not used.
/// Per-axis scale and the tool offset (frames with full robot poses, p_R,i = R_i·o + t_i) are
/// fitted jointly by Levenberg–Marquardt (Ceres) from a linear start.

#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/base/enum_names.h"

namespace octcal {

enum class RegistrationMethod { kSvdt, kQt, kQkt, kRobust };
inline constexpr EnumNames<RegistrationMethod, 4> kRegistrationMethodNames{{{RegistrationMethod::kSvdt, "svdt"},
                                                                            {RegistrationMethod::kQt, "qt"},
                                                                            {RegistrationMethod::kQkt, "qkt"},
                                                                            {RegistrationMethod::kRobust, "robust"}}};
enum class ScaleModel { kRigid, kSimilarity, kPerAxis };
inline constexpr EnumNames<ScaleModel, 3> kScaleModelNames{
    {{ScaleModel::kRigid, "rigid"}, {ScaleModel::kSimilarity, "similarity"}, {ScaleModel::kPerAxis, "per-axis"}}};

/// A registration's outcome: a transform (kOk), or why the pairs cannot give one.
enum class RegistrationStatus {
  kOk,
  kInvalidPairs,  ///< A pair has a coordinate or rotation that is not finite.
  kMixedPairs,    ///< Some frames give tip positions, others full poses.
  kTooFewPairs,
  kDegenerate,     ///< The track cannot observe the transform (coincident, collinear, coplanar).
  kMirroredFrame,  ///< The OCT frame is mirrored; only the per-axis model can represent it.
};
inline constexpr EnumNames<RegistrationStatus, 6> kRegistrationStatusNames{
    {{RegistrationStatus::kOk, "ok"},
     {RegistrationStatus::kInvalidPairs, "invalid pairs"},
     {RegistrationStatus::kMixedPairs, "mixed pairs"},
     {RegistrationStatus::kTooFewPairs, "too few pairs"},
     {RegistrationStatus::kDegenerate, "degenerate track"},
     {RegistrationStatus::kMirroredFrame, "mirrored frame"}}};

inline std::string ToString(RegistrationMethod method) { return NameOf(kRegistrationMethodNames, method); }
inline std::string ToString(ScaleModel model) { return NameOf(kScaleModelNames, model); }
inline std::string ToString(RegistrationStatus status) { return NameOf(kRegistrationStatusNames, status); }
inline std::ostream& operator<<(std::ostream& out, RegistrationStatus status) { return out << ToString(status); }

struct RegistrationOptions {
  RegistrationMethod method = RegistrationMethod::kRobust;
  ScaleModel scale = ScaleModel::kRigid;
  /// RANSAC inlier threshold (mm) for the robust method; 0 = automatic (4 × the robust
  /// residual scale of an all-point fit, at least 5 µm).
  double ransac_threshold_mm = 0.0;
  int ransac_iterations = 500;
  std::uint64_t seed = 1;
  /// Kalman filter (QKT): measurement noise σ per axis (mm; 0 = estimated from the residuals
  /// of a first QT fit) and process noise σ per step (mm), the robot's step error.
  double kalman_measurement_sigma_mm = 0.0;
  double kalman_process_sigma_mm = 0.001;
  /// Distance (mm) from the calibration points' centroid at which TRE is predicted.
  double tre_distance_mm = 1.0;

  bool IsValid(std::string* error) const;
};

/// One pair. `R_flange` set ⇒ p_R is the flange position t_i, and the tip is R_i·o + t_i.
struct PointPair {
  Eigen::Vector3d p_O;
  Eigen::Vector3d p_R;
  std::optional<Eigen::Matrix3d> R_flange;
};

struct RegistrationSummary {
  RegistrationStatus status = RegistrationStatus::kTooFewPairs;
  bool ok() const { return status == RegistrationStatus::kOk; }
  std::string message;  ///< Why not (what cannot be observed), or a one-line report.
  RegistrationMethod method = RegistrationMethod::kRobust;
  ScaleModel scale_model = ScaleModel::kRigid;

  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< Rotation robot ← OCT.
  Eigen::Vector3d scale = Eigen::Vector3d::Ones();  ///< Diagonal of S.
  Eigen::Vector3d T = Eigen::Vector3d::Zero();      ///< mm.
  std::optional<Eigen::Vector3d> tool_offset_mm;    ///< o, flange frame (full poses).
  Eigen::Matrix4d Matrix() const;                   ///< [R·S | T; 0 0 0 1].
  Eigen::Vector3d Apply(const Eigen::Vector3d& p_O) const { return R * scale.cwiseProduct(p_O) + T; }

  std::vector<bool> inlier;                   ///< Per input pair (robust: false = outlier).
  std::vector<double> residuals_mm;           ///< e_i = |p_R,i − X p_O,i| per used pair.
  std::vector<double> loo_errors_mm;          ///< Leave-one-out prediction error per used pair.
  double fle_rms_mm = 0.0;                    ///< Estimated fiducial localisation error (3D RMS).
  double predicted_tre_mm = 0.0;              ///< Fitzpatrick TRE at tre_distance_mm from the centroid.
  double rotation_stderr_deg = 0.0;           ///< RMS of the rotation error predicted by the fit.
  double rotation_bound90_deg = 0.0;          ///< 90 % bound on the rotation error angle.
  std::vector<Eigen::Vector3d> filtered_p_O;  ///< QKT: the smoothed OCT track.
};

/// Estimates the transform. Never throws on bad data: pairs that are not finite, too few,
/// collinear or (for per-axis scale) coplanar tracks return their status with a message saying
/// what cannot be observed. Throws std::invalid_argument on invalid options.
RegistrationSummary Register(const std::vector<PointPair>& pairs, const RegistrationOptions& options);

/// SVDT on plain point sets, optionally weighted and with similarity scale. Exposed for tests.
void SvdRegistration(const std::vector<Eigen::Vector3d>& p_O, const std::vector<Eigen::Vector3d>& p_R,
                     const std::vector<double>* weights, bool with_scale, Eigen::Matrix3d* R, double* s,
                     Eigen::Vector3d* T);
/// Horn's quaternion method on plain point sets. Exposed for tests.
void QuaternionRegistration(const std::vector<Eigen::Vector3d>& p_O, const std::vector<Eigen::Vector3d>& p_R,
                            Eigen::Matrix3d* R, Eigen::Vector3d* T);

/// Linear Kalman filter with RTS smoothing of an OCT tip track (QKT).
///   state x_k = p_O,k (3D tip position, mm);
///   motion x_k = x_{k−1} + u_k + w_k, u_k = R̂ᵀ(p_R,k − p_R,k−1) the commanded robot step
///   mapped into OCT by a preliminary rotation R̂ (from QT), w_k ~ N(0, σ_p² I);
///   measurement z_k = x_k + v_k, v_k ~ N(0, σ_m² I).
/// Returns the smoothed positions.
std::vector<Eigen::Vector3d> KalmanSmoothTrack(const std::vector<Eigen::Vector3d>& z_O,
                                               const std::vector<Eigen::Vector3d>& p_R, const Eigen::Matrix3d& R_hat,
                                               double sigma_measurement_mm, double sigma_process_mm);

}  // namespace octcal
