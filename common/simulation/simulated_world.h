#pragma once

/// @file
/// The simulated world of the embedded default: a needle (optionally with the reference ball)
/// on a robot, an eye phantom under a microscope-integrated OCT, and the hidden ground truth.
/// Only the simulated robot and the simulated OCT may read the truth; nothing that estimates.
///
/// Frames: O = corrected OCT frame (mm, z down), R = robot base frame (mm, z up).
/// X_RO maps O to R: p_R = X_RO · p_O. The robot reports its tool reference point; with pure
/// translations the needle tip sits at p_Tip_R = reported + ε (encoder noise ε, ~1 µm) plus
/// a constant offset that the hand-eye translation absorbs. With full poses the tip is at
/// R_flange · o + p_flange with the tool offset o unknown to the estimator.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/distortion/fan_model.h"
#include "common/simulation/oct_renderer.h"
#include "common/simulation/scene.h"
#include "common/volume/volume.h"

namespace octcal {

/// Paper trajectory #1: from the start, 10 steps of `step_mm` along robot X, then 10 along Z,
/// then 10 along Y (31 positions, offsets from the start).
std::vector<Eigen::Vector3d> PaperTrajectory1(double step_mm = 0.02);
/// Paper trajectory #2 (zigzag): 5 steps along X, 5 along Z, 5 along Y, repeated once
/// (31 positions).
std::vector<Eigen::Vector3d> PaperTrajectory2(double step_mm = 0.02);

/// A mount that moves (for online calibration): X_RO(t) = D(t) · X_RO(0), where D(t) turns
/// about the needle tip's start position in R by `rotation_deg_per_h`·t (a rotation vector)
/// and shifts by `translation_mm_per_h`·t (t in hours), and from `step_time_s` on also by the
/// step (`step_rotation_deg` about the same point, then `step_translation_mm`).
struct MountDrift {
  Eigen::Vector3d translation_mm_per_h = Eigen::Vector3d::Zero();
  Eigen::Vector3d rotation_deg_per_h = Eigen::Vector3d::Zero();
  std::optional<double> step_time_s;
  Eigen::Vector3d step_translation_mm = Eigen::Vector3d::Zero();
  Eigen::Vector3d step_rotation_deg = Eigen::Vector3d::Zero();

  bool Moves() const;
  bool IsValid(std::string* error) const;
};

enum class VolumeSize { kFull, kSmall, kTiny };
/// "full", "small", "tiny".
inline constexpr EnumNames<VolumeSize, 3> kVolumeSizeNames{
    {{VolumeSize::kFull, "full"}, {VolumeSize::kSmall, "small"}, {VolumeSize::kTiny, "tiny"}}};
/// The paper's field of view 3.01 × 3.10 × 2.60 mm sampled at 512 × 128 × 1024 (full),
/// 256 × 64 × 512 (small) or 128 × 32 × 256 (tiny, unit tests).
VolumeGeometry PaperGeometry(VolumeSize size);

struct SimulatedWorldOptions {
  VolumeGeometry geometry = PaperGeometry(VolumeSize::kFull);
  FanModel distortion = FanModel::Paper();
  OctRealism realism;
  NeedleModel needle;  ///< The needle at the robot's start position, in O.
  bool ball = false;   ///< Glue the 0.5 mm reference ball on the needle's end.
  bool retina = true;  ///< Eye phantom under the needle.
  RetinaModel retina_model;
  /// Tissue distractors of every volume (scene.h): vessels (with a retina), floaters, haze.
  std::vector<VesselModel> vessels;
  std::vector<FloaterModel> floaters;
  std::optional<double> vitreous_haze_db;
  /// The scanner's frame is mirrored relative to the robot's (det X_RO = −1: the OCT's y axis is
  /// reversed before the mount's rotation), as in the real Thorlabs recording.
  bool mirrored_frame = false;
  /// True spacing ÷ the spacing the volume's header states, per axis (x, y, z): a scanner whose
  /// nominal field of view is only approximate. Rendering uses the true spacings (`geometry`);
  /// the written volumes carry geometry.d / this.
  Eigen::Vector3d header_spacing_scale = Eigen::Vector3d::Ones();
  double encoder_noise_mm = 0.001;       ///< σ per axis between reported and actual position.
  double mount_perturbation_deg = 20.0;  ///< Random mount: nominal (z flipped) ± this.
  bool full_poses = false;               ///< Robot reports flange poses and rotates the tool.
  double pose_rotation_deg = 3.0;        ///< σ of the random tool rotation per frame (full poses).
  MountDrift mount_drift;                ///< None by default: X_RO is constant.
  double frame_period_s = 15.0;          ///< Frame i is acquired at i · frame_period_s.
  std::uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

/// A flat glass slide for the distortion calibration, tilted by up to ±`tilt_deg` about both
/// lateral axes and placed 0.9–1.5 mm deep at the field's centre; draw `index` of `seed`.
struct SlidePlacement {
  double tilt_about_y_deg = 0.0;
  double tilt_about_x_deg = 0.0;
  double depth_mm = 0.0;
  SlideModel slide;
};
SlidePlacement RandomSlide(const VolumeGeometry& geometry, std::uint64_t seed, int index, double tilt_deg);

/// What the world hides: the truth for one acquisition.
struct FrameTruth {
  Eigen::Vector3d p_Tip_O;                                 ///< Needle's sharp point, corrected OCT frame (mm).
  Eigen::Vector3d p_Tip_raw;                               ///< Same point in raw (distorted) OCT coordinates (true mm).
  Eigen::Vector3d axis_O;                                  ///< Needle direction towards the tip.
  std::optional<Eigen::Vector3d> p_Ball_O;                 ///< Ball centre when there is a ball.
  Eigen::Vector3d p_Tip_R;                                 ///< The tip in the robot frame (actual, not reported).
  double time_s = 0.0;                                     ///< Acquisition time.
  Eigen::Isometry3d X_RO = Eigen::Isometry3d::Identity();  ///< The mount at that time.
};

/// One acquisition: the robot's report and the OCT volume taken there, plus the truth.
struct SimulatedFrame {
  Eigen::Vector3d reported_position_mm;                 ///< Tool reference point (translations).
  std::optional<Eigen::Quaterniond> reported_rotation;  ///< Flange rotation (full poses).
  Volume volume;
  FrameTruth truth;
};

class SimulatedWorld {
 public:
  /// Draws the hidden mount (X_RO), the robot's start position and, for full poses, the tool
  /// offset. Throws std::invalid_argument if the options are invalid.
  explicit SimulatedWorld(const SimulatedWorldOptions& options);

  /// Moves the robot to `offset_mm` from its start (robot frame; with full poses also to a
  /// random tool rotation) and acquires a volume. Frame `index` seeds the noise.
  SimulatedFrame Acquire(const Eigen::Vector3d& offset_mm, int index) const;
  /// Acquire without the volume: the robot's report and the truth (a robot that has moved).
  SimulatedFrame Move(const Eigen::Vector3d& offset_mm, int index) const;

  /// The truth at `offset_mm` without rendering (for choosing feasible targets).
  FrameTruth TruthAt(const Eigen::Vector3d& offset_mm, const Eigen::Matrix3d& R_flange, double time_s = 0.0) const;

  /// The mount at the start (time 0).
  const Eigen::Isometry3d& X_RO() const { return X_RO_; }
  /// The mount at `time_s` (options().mount_drift).
  Eigen::Isometry3d X_RO_At(double time_s) const;
  const Eigen::Vector3d& tool_offset_mm() const { return tool_offset_mm_; }
  const Eigen::Vector3d& start_position_mm() const { return start_R_; }
  const SimulatedWorldOptions& options() const { return options_; }

  /// A trajectory of `count` random offsets in a cube of side `cube_mm` around the start,
  /// keeping the tip inside the field of view (≥ 0.25 mm from every lateral edge) and
  /// ≥ 0.3 mm above the retina.
  std::vector<Eigen::Vector3d> RandomTrajectory(int count, double cube_mm) const;

 private:
  Eigen::Matrix3d RotationForFrame(int index) const;
  Scene SceneFor(const FrameTruth& truth) const;

  SimulatedWorldOptions options_;
  Eigen::Isometry3d X_RO_;
  Eigen::Vector3d start_R_;         ///< Reported position at the start.
  Eigen::Vector3d tool_offset_mm_;  ///< Tip in the flange frame (full poses).
  Eigen::Vector3d axis_tool_;       ///< Needle direction in the flange frame.
  Eigen::Vector3d start_tip_R_;     ///< Tip in R at the start.
};

}  // namespace octcal
