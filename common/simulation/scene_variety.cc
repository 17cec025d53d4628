#include "common/simulation/scene_variety.h"

#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "common/random/splitmix64.h"

namespace octcal {
namespace {

constexpr double kDegToRad = 3.14159265358979323846 / 180.0;

// Nominal diameters of regular-wall hypodermic tubing (the Stubs/Birmingham gauge table that
// ISO 9626 follows), mm.
constexpr std::array<NeedleGauge, 9> kGauges{{
    {25, 0.5144, 0.2604},
    {26, 0.4636, 0.2604},
    {27, 0.4128, 0.2096},
    {28, 0.3620, 0.1842},
    {29, 0.3366, 0.1842},
    {30, 0.3112, 0.1588},
    {31, 0.2604, 0.1334},
    {32, 0.2350, 0.1080},
    {33, 0.2096, 0.1080},
}};

double Between(SplitMix64* rng, double lo, double hi) { return lo + (hi - lo) * rng->Uniform(); }

}  // namespace

std::optional<NeedleGauge> FindGauge(int gauge) {
  for (const NeedleGauge& g : kGauges) {
    if (g.gauge == gauge) return g;
  }
  return std::nullopt;
}

Eigen::Vector3d NeedleAxis(double pitch_deg, double yaw_deg) {
  const double pitch = pitch_deg * kDegToRad, yaw = yaw_deg * kDegToRad;
  return {std::sin(yaw) * std::cos(pitch), std::cos(yaw) * std::cos(pitch), std::sin(pitch)};
}

bool NeedleVariety::IsValid(std::string* error) const {
  std::ostringstream why;
  if (bevel_roll_deg && !std::isfinite(*bevel_roll_deg)) {
    why << "bevel roll must be finite";
  } else if (bevel_angle_deg && !(*bevel_angle_deg > 5.0 && *bevel_angle_deg <= 90.0)) {
    why << "bevel angle " << *bevel_angle_deg << "° is outside (5, 90]";
  } else if (gauge && !FindGauge(*gauge)) {
    why << "gauge " << *gauge << "G is not one of 25G–33G";
  } else if (pitch_deg && !(*pitch_deg >= 0.0 && *pitch_deg <= 60.0)) {
    why << "pitch " << *pitch_deg << "° is outside [0, 60]";
  } else if (yaw_deg && !(*yaw_deg >= -60.0 && *yaw_deg <= 60.0)) {
    why << "yaw " << *yaw_deg << "° is outside [−60, 60]";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

NeedleModel FixNeedle(const NeedleModel& base, const NeedleVariety& fixed) {
  std::string error;
  if (!fixed.IsValid(&error)) throw std::invalid_argument("needle: " + error);
  NeedleModel n = base;
  if (fixed.bevel_roll_deg) n.bevel_roll_deg = *fixed.bevel_roll_deg;
  if (fixed.bevel_angle_deg) n.bevel_angle_deg = *fixed.bevel_angle_deg;
  if (fixed.gauge) {
    const NeedleGauge g = *FindGauge(*fixed.gauge);
    n.diameter_mm = g.outer_mm;
    n.inner_diameter_mm = g.inner_mm;
  }
  if (fixed.pitch_deg || fixed.yaw_deg) {
    const Eigen::Vector3d a = base.axis_O.normalized();
    const double pitch = fixed.pitch_deg ? *fixed.pitch_deg : std::asin(a.z()) / kDegToRad;
    const double yaw = fixed.yaw_deg ? *fixed.yaw_deg : std::atan2(a.x(), a.y()) / kDegToRad;
    n.axis_O = NeedleAxis(pitch, yaw);
  }
  return n;
}

NeedleModel RandomNeedle(const NeedleModel& base, const NeedleVariety& fixed, std::uint64_t seed,
                         const NeedleRanges& ranges) {
  // Every field is drawn, in a fixed order, whether or not it is then overridden, so that fixing
  // one field leaves the others as the same seed drew them.
  SplitMix64 rng(MixSeed(seed, 0x6e6565646c65));  // "needle"
  NeedleVariety drawn;
  drawn.bevel_roll_deg = Between(&rng, 0.0, 360.0);
  drawn.bevel_angle_deg = Between(&rng, ranges.bevel_angle_min_deg, ranges.bevel_angle_max_deg);
  drawn.gauge = ranges.gauge_min +
                static_cast<int>(rng.Next() % static_cast<std::uint64_t>(ranges.gauge_max - ranges.gauge_min + 1));
  drawn.pitch_deg = Between(&rng, ranges.pitch_min_deg, ranges.pitch_max_deg);
  drawn.yaw_deg = Between(&rng, -ranges.yaw_max_deg, ranges.yaw_max_deg);
  if (fixed.bevel_roll_deg) drawn.bevel_roll_deg = fixed.bevel_roll_deg;
  if (fixed.bevel_angle_deg) drawn.bevel_angle_deg = fixed.bevel_angle_deg;
  if (fixed.gauge) drawn.gauge = fixed.gauge;
  if (fixed.pitch_deg) drawn.pitch_deg = fixed.pitch_deg;
  if (fixed.yaw_deg) drawn.yaw_deg = fixed.yaw_deg;
  std::string error;
  if (!fixed.IsValid(&error)) throw std::invalid_argument("needle: " + error);
  return FixNeedle(base, drawn);
}

Distractors RandomDistractors(const VolumeGeometry& geometry, const RetinaModel& retina, std::uint64_t seed,
                              const NeedleModel* keep_clear) {
  SplitMix64 rng(MixSeed(seed, 0x64697374));  // "dist"
  const Eigen::Vector3d extent = geometry.Extent_mm();
  Distractors d;
  const int vessels = 1 + static_cast<int>(rng.Next() % 3);
  for (int v = 0; v < vessels; ++v) {
    VesselModel m;
    m.p_Point_O = Eigen::Vector2d(Between(&rng, 0.1, 0.9) * extent.x(), Between(&rng, 0.1, 0.9) * extent.y());
    m.direction_deg = Between(&rng, 0.0, 180.0);
    m.radius_mm = Between(&rng, 0.015, 0.05);
    m.depth_mm = Between(&rng, 0.03, 0.08);
    d.vessels.push_back(m);
  }
  const int floaters = 1 + static_cast<int>(rng.Next() % 4);
  const double deepest = std::max(0.35, retina.p_Apex_O.z() - 0.25);
  // Distance from p to the needle's shaft: the half-line from the tip backwards along −axis.
  auto shaft_distance = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector3d a = keep_clear->axis_O.normalized();
    const double s = std::min(0.0, (p - keep_clear->p_Tip_O).dot(a));
    return (p - keep_clear->p_Tip_O - s * a).norm();
  };
  for (int f = 0; f < floaters; ++f) {
    FloaterModel m;
    for (int attempt = 0; attempt < 100; ++attempt) {
      m.p_Centre_O = Eigen::Vector3d(Between(&rng, 0.0, 1.0) * extent.x(), Between(&rng, 0.0, 1.0) * extent.y(),
                                     Between(&rng, 0.3, deepest));
      m.radii_mm = Eigen::Vector3d(Between(&rng, 0.04, 0.2), Between(&rng, 0.04, 0.2), Between(&rng, 0.02, 0.06));
      m.relative_db = Between(&rng, -16.0, -6.0);
      if (!keep_clear || shaft_distance(m.p_Centre_O) >= 0.5 + m.radii_mm.maxCoeff() + 0.5 * keep_clear->diameter_mm) {
        d.floaters.push_back(m);
        break;
      }
    }
  }
  d.vitreous_haze_db = Between(&rng, -24.0, -16.0);
  return d;
}

}  // namespace octcal
