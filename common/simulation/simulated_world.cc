#include "common/simulation/simulated_world.h"

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "common/simulation/random.h"

namespace octcal {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

double Gaussian(SplitMix64* rng) { return RandomTables::Get().gaussian[rng->Next() & RandomTables::kMask]; }

Eigen::Vector3d RandomUnit(SplitMix64* rng) {
  Eigen::Vector3d v(Gaussian(rng), Gaussian(rng), Gaussian(rng));
  return v.norm() > 1e-9 ? v.normalized() : Eigen::Vector3d::UnitX();
}

}  // namespace

std::vector<Eigen::Vector3d> PaperTrajectory1(double step_mm) {
  std::vector<Eigen::Vector3d> out{Eigen::Vector3d::Zero()};
  const Eigen::Vector3d axes[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()};
  for (const Eigen::Vector3d& axis : axes) {
    for (int s = 0; s < 10; ++s) out.push_back(out.back() + step_mm * axis);
  }
  return out;
}

std::vector<Eigen::Vector3d> PaperTrajectory2(double step_mm) {
  std::vector<Eigen::Vector3d> out{Eigen::Vector3d::Zero()};
  for (int repeat = 0; repeat < 2; ++repeat) {
    const Eigen::Vector3d axes[3] = {Eigen::Vector3d::UnitX(), Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitY()};
    for (const Eigen::Vector3d& axis : axes) {
      for (int s = 0; s < 5; ++s) out.push_back(out.back() + step_mm * axis);
    }
  }
  return out;
}

VolumeGeometry PaperGeometry(VolumeSize size) {
  const int scale = size == VolumeSize::kFull ? 1 : size == VolumeSize::kSmall ? 2 : 4;
  const int nx = 512 / scale, ny = 128 / scale, nz = 1024 / scale;
  return VolumeGeometry{nx, ny, nz, 3.01 / (nx - 1), 3.10 / (ny - 1), 2.60 / (nz - 1)};
}

bool MountDrift::Moves() const {
  return !translation_mm_per_h.isZero() || !rotation_deg_per_h.isZero() ||
         (step_time_s && (!step_translation_mm.isZero() || !step_rotation_deg.isZero()));
}

bool MountDrift::IsValid(std::string* error) const {
  const bool finite = translation_mm_per_h.allFinite() && rotation_deg_per_h.allFinite() &&
                      step_translation_mm.allFinite() && step_rotation_deg.allFinite();
  if (!finite || (step_time_s && !(std::isfinite(*step_time_s) && *step_time_s >= 0.0))) {
    if (error) *error = "mount drift: rates and step must be finite, the step time ≥ 0";
    return false;
  }
  if (translation_mm_per_h.norm() > 10.0 || rotation_deg_per_h.norm() > 10.0 || step_translation_mm.norm() > 10.0 ||
      step_rotation_deg.norm() > 10.0) {
    if (error) *error = "mount drift: rates beyond 10 mm/h or 10°/h, or steps beyond 10 mm or 10°, leave the field";
    return false;
  }
  return true;
}

bool SimulatedWorldOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  std::string sub;
  if (!geometry.IsValid(&sub)) {
    why << "geometry: " << sub;
  } else if (!distortion.IsValid(&sub)) {
    why << "distortion: " << sub;
  } else if (!realism.IsValid(&sub)) {
    why << "realism: " << sub;
  } else if (!needle.IsValid(&sub)) {
    why << "needle: " << sub;
  } else if (!(encoder_noise_mm >= 0.0 && encoder_noise_mm < 0.1)) {
    why << "encoder_noise_mm = " << encoder_noise_mm << " is outside [0, 0.1)";
  } else if (!(mount_perturbation_deg >= 0.0 && mount_perturbation_deg <= 180.0)) {
    why << "mount_perturbation_deg = " << mount_perturbation_deg << " is outside [0, 180]";
  } else if (!(pose_rotation_deg >= 0.0 && pose_rotation_deg <= 20.0)) {
    why << "pose_rotation_deg = " << pose_rotation_deg << " is outside [0, 20]";
  } else if (!(header_spacing_scale.minCoeff() > 0.1 && header_spacing_scale.maxCoeff() < 10.0)) {
    why << "header_spacing_scale must be in (0.1, 10) on every axis";
  } else if (!mount_drift.IsValid(&sub)) {
    why << sub;
  } else if (!(frame_period_s > 0.0 && frame_period_s < 1e6)) {
    why << "frame_period_s = " << frame_period_s << " is outside (0, 1e6)";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

SimulatedWorld::SimulatedWorld(const SimulatedWorldOptions& options) : options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("simulated world: " + error);
  SplitMix64 rng(MixSeed(options.seed, 0x6d6f756e74));  // "mount"
  // Nominal mount: robot z up, OCT z down (a half turn about X), then a random tilt.
  const Eigen::Matrix3d nominal = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const double angle = options.mount_perturbation_deg * kDegToRad * (2.0 * rng.Uniform() - 1.0);
  Eigen::Matrix3d R_RO = Eigen::AngleAxisd(angle, RandomUnit(&rng)).toRotationMatrix() * nominal;
  if (options.mirrored_frame) R_RO = R_RO * Eigen::Vector3d(1.0, -1.0, 1.0).asDiagonal();
  const Eigen::Vector3d t_RO(40.0 * (2.0 * rng.Uniform() - 1.0), 40.0 * (2.0 * rng.Uniform() - 1.0),
                             20.0 + 30.0 * rng.Uniform());
  X_RO_.setIdentity();
  X_RO_.linear() = R_RO;
  X_RO_.translation() = t_RO;

  start_tip_R_ = X_RO_ * options.needle.p_Tip_O;
  axis_tool_ = R_RO * options.needle.axis_O.normalized();
  if (options.full_poses) {
    // Hexapod-like: the tip sits some 20–40 mm from the platform's pivot.
    tool_offset_mm_ = RandomUnit(&rng) * (20.0 + 20.0 * rng.Uniform());
    start_R_ = start_tip_R_ - tool_offset_mm_;  // flange position at the start (R = I)
  } else {
    // The reported tool reference point is some distance from the visible tip.
    tool_offset_mm_ = RandomUnit(&rng) * 5.0;
    start_R_ = start_tip_R_ - tool_offset_mm_;
  }
}

Eigen::Matrix3d SimulatedWorld::RotationForFrame(int index) const {
  if (!options_.full_poses || index == 0) return Eigen::Matrix3d::Identity();
  SplitMix64 rng(MixSeed(options_.seed, 0x706f7365ULL + static_cast<std::uint64_t>(index)));
  const Eigen::Vector3d w(Gaussian(&rng), Gaussian(&rng), Gaussian(&rng));
  const Eigen::Vector3d rotation_vector = w * options_.pose_rotation_deg * kDegToRad;
  if (rotation_vector.norm() < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(rotation_vector.norm(), rotation_vector.normalized()).toRotationMatrix();
}

Eigen::Isometry3d SimulatedWorld::X_RO_At(double time_s) const {
  const MountDrift& d = options_.mount_drift;
  if (!d.Moves()) return X_RO_;
  // A rigid motion of the mount about the tip's start position p: x ↦ Rot·(x − p) + p + shift.
  auto about_tip = [&](const Eigen::Vector3d& rotation_deg, const Eigen::Vector3d& shift_mm) {
    Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
    const Eigen::Vector3d w = rotation_deg * kDegToRad;
    if (w.norm() > 0.0) D.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    D.translation() = start_tip_R_ - D.linear() * start_tip_R_ + shift_mm;
    return D;
  };
  const double hours = time_s / 3600.0;
  Eigen::Isometry3d D = about_tip(hours * d.rotation_deg_per_h, hours * d.translation_mm_per_h);
  if (d.step_time_s && time_s >= *d.step_time_s) D = about_tip(d.step_rotation_deg, d.step_translation_mm) * D;
  return D * X_RO_;
}

FrameTruth SimulatedWorld::TruthAt(const Eigen::Vector3d& offset_mm, const Eigen::Matrix3d& R_flange,
                                   double time_s) const {
  FrameTruth t;
  t.time_s = time_s;
  t.X_RO = X_RO_At(time_s);
  t.p_Tip_R = R_flange * tool_offset_mm_ + start_R_ + offset_mm;
  const Eigen::Isometry3d X_OR = t.X_RO.inverse();
  t.p_Tip_O = X_OR * t.p_Tip_R;
  t.p_Tip_raw = options_.distortion.Distort(t.p_Tip_O);
  t.axis_O = X_OR.linear() * (R_flange * axis_tool_);
  if (options_.ball) {
    // The ball is glued on the needle's end, its centre on the axis a little past the tip.
    NeedleModel n = options_.needle;
    n.p_Tip_O = t.p_Tip_O;
    n.axis_O = t.axis_O;
    const Eigen::Vector3d up = (-Eigen::Vector3d::UnitZ() - (-t.axis_O.z()) * t.axis_O).normalized();
    t.p_Ball_O = t.p_Tip_O + 0.5 * n.diameter_mm * up + 0.1 * t.axis_O;
  }
  return t;
}

Scene SimulatedWorld::SceneFor(const FrameTruth& truth) const {
  Scene scene;
  NeedleModel n = options_.needle;
  n.p_Tip_O = truth.p_Tip_O;
  n.axis_O = truth.axis_O;
  scene.needles = {n};
  if (truth.p_Ball_O) scene.ball = BallModel{*truth.p_Ball_O, 0.25};
  if (options_.retina) scene.retina = options_.retina_model;
  if (options_.retina) scene.vessels = options_.vessels;
  scene.floaters = options_.floaters;
  scene.vitreous_haze_db = options_.vitreous_haze_db;
  return scene;
}

SimulatedFrame SimulatedWorld::Acquire(const Eigen::Vector3d& offset_mm, int index) const {
  SimulatedFrame frame = Move(offset_mm, index);
  frame.volume = RenderOctVolume(SceneFor(frame.truth), options_.geometry, options_.distortion, options_.realism,
                                 MixSeed(options_.seed, 1000 + index));
  if (options_.header_spacing_scale != Eigen::Vector3d::Ones()) {
    VolumeGeometry header = options_.geometry;
    header.dx_mm /= options_.header_spacing_scale.x();
    header.dy_mm /= options_.header_spacing_scale.y();
    header.dz_mm /= options_.header_spacing_scale.z();
    frame.volume = Volume(frame.volume.type(), header, frame.volume.ReleaseBytes());
  }
  return frame;
}

SimulatedFrame SimulatedWorld::Move(const Eigen::Vector3d& offset_mm, int index) const {
  SplitMix64 rng(MixSeed(options_.seed, 0x656e63ULL + static_cast<std::uint64_t>(index) * 7919));
  const Eigen::Vector3d encoder_error(Gaussian(&rng), Gaussian(&rng), Gaussian(&rng));
  const Eigen::Matrix3d R_flange = RotationForFrame(index);
  SimulatedFrame frame;
  frame.reported_position_mm = start_R_ + offset_mm;
  if (options_.full_poses) frame.reported_rotation = Eigen::Quaterniond(R_flange);
  frame.truth =
      TruthAt(offset_mm + options_.encoder_noise_mm * encoder_error, R_flange, index * options_.frame_period_s);
  return frame;
}

SlidePlacement RandomSlide(const VolumeGeometry& geometry, std::uint64_t seed, int index, double tilt_deg) {
  // One generator per seed, drawn in order, so that slide `index` is the same however it is asked for.
  SplitMix64 rng(MixSeed(seed, 0x736c696465));  // "slide"
  SlidePlacement p;
  for (int n = 0; n <= index; ++n) {
    p.tilt_about_y_deg = tilt_deg * (2.0 * rng.Uniform() - 1.0);
    p.tilt_about_x_deg = tilt_deg * (2.0 * rng.Uniform() - 1.0);
    p.depth_mm = 0.9 + 0.6 * rng.Uniform();
  }
  p.slide.p_Point_O = Eigen::Vector3d(0.5 * geometry.Extent_mm().x(), 0.5 * geometry.Extent_mm().y(), p.depth_mm);
  p.slide.normal_O = Eigen::AngleAxisd(p.tilt_about_y_deg * kDegToRad, Eigen::Vector3d::UnitY()) *
                     Eigen::AngleAxisd(p.tilt_about_x_deg * kDegToRad, Eigen::Vector3d::UnitX()) *
                     Eigen::Vector3d::UnitZ();
  return p;
}

std::vector<Eigen::Vector3d> SimulatedWorld::RandomTrajectory(int count, double cube_mm) const {
  SplitMix64 rng(MixSeed(options_.seed, 0x72616e64));  // "rand"
  const Eigen::Vector3d extent = options_.geometry.Extent_mm();
  std::vector<Eigen::Vector3d> out;
  int attempts = 0;
  while (static_cast<int>(out.size()) < count) {
    if (++attempts > 1000 * count) {
      throw std::invalid_argument("random trajectory: no feasible positions in a " + std::to_string(cube_mm) +
                                  " mm cube");
    }
    const Eigen::Vector3d offset =
        cube_mm * Eigen::Vector3d(rng.Uniform() - 0.5, rng.Uniform() - 0.5, rng.Uniform() - 0.5);
    const Eigen::Vector3d p = TruthAt(offset, Eigen::Matrix3d::Identity()).p_Tip_raw;
    const double margin = 0.25;
    // 0.3 mm clearance above the retina, plus up to 0.2 mm for the bowl rising off-centre.
    const double deepest = options_.retina ? options_.retina_model.p_Apex_O.z() - 0.5 : extent.z();
    const bool inside = p.x() > margin && p.x() < extent.x() - margin && p.y() > margin &&
                        p.y() < extent.y() - margin && p.z() > 0.2 && p.z() < deepest;
    if (inside) out.push_back(offset);
  }
  return out;
}

}  // namespace octcal
