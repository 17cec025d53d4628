#include "common/detection/tip_plausibility.h"

#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "common/detection/needle_detector.h"

namespace octcal::detection {
namespace {

// A volume with the real scanner's sampling (47 µm lateral, 5.9 µm deep) and a bright rod of
// radius 0.1 mm from `from` to `to` (raw mm), with its voxels between `gap_from` and `gap_to`
// (distance along the rod, mm) left dark.
Volume Rod(const Eigen::Vector3d& from, const Eigen::Vector3d& to, double gap_from = -1.0, double gap_to = -1.0) {
  const VolumeGeometry g{64, 64, 400, 0.046875, 0.046875, 0.005859375};
  Volume v(VoxelType::kUint8, g);
  const Eigen::Vector3d a = (to - from).normalized();
  const double length = (to - from).norm();
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      for (int k = 0; k < g.nz; ++k) {
        const Eigen::Vector3d d = g.RawPoint_mm(i, j, k) - from;
        const double t = d.dot(a);
        if (t < 0.0 || t > length || (d - t * a).norm() > 0.1) continue;
        if (t >= gap_from && t <= gap_to) continue;
        v.data<std::uint8_t>()[v.Offset(i, j, k)] = 200;
      }
    }
  }
  return v;
}

struct Scan {
  std::vector<double> threshold;
  std::vector<bool> artifact;
};
Scan Flat(const Volume& v) {
  return {std::vector<double>(v.geometry().ny, 50.0), std::vector<bool>(v.geometry().nz, false)};
}

const Eigen::Vector3d kFrom(0.0, 0.2, 0.6), kTo(1.8, 2.0, 1.4);
const Eigen::Vector3d kAxis = (kTo - kFrom).normalized();

// An ok tip whose needle figures pass checks 2 and 3 (a 20° bevel, a good fit, 0.05 mm RMS).
NeedleDetection Plausible() {
  NeedleDetection r;
  r.status = DetectionStatus::kOk;
  r.taper_slope = std::tan(20.0 * M_PI / 180.0);
  r.taper_rms_residual_mm = 0.1;
  r.axis_rms_residual_mm = 0.05;
  return r;
}

// The end distance is the distance from the tip to the rod's end, to within the sampling: the
// farthest rod voxel lies within half a lateral voxel (23 µm) of the end in the rod's direction,
// plus the rod's radius where the end face is sampled obliquely.
TEST(TipPlausibilityTest, EndDistanceIsTheDistanceFromTheTipToTheNeedlesEnd) {
  const Volume v = Rod(kFrom, kTo);
  const Scan s = Flat(v);
  for (double behind : {0.0, 0.25, 0.5, 0.9}) {
    const TipEndEvidence e = MeasureTipEnd(v, s.threshold, s.artifact, kTo - behind * kAxis, kAxis, 0.31, {});
    EXPECT_NEAR(e.end_distance_mm, behind, 0.06) << "tip " << behind << " mm behind the end";
    EXPECT_FALSE(e.reaches_edge);
    if (behind > 0.0) {
      EXPECT_GT(e.corridor_voxels, 0);  // at the end itself nothing lies beyond
    }
  }
}

// A hole of one voxel is bridged (the needle's image has such holes); one of 0.3 mm (six voxels)
// ends the run: beyond it is another object.
TEST(TipPlausibilityTest, BridgesHolesNarrowerThanTheGapOnly) {
  const Scan s = Flat(Rod(kFrom, kTo));
  const Eigen::Vector3d tip = kTo - 1.0 * kAxis;
  // Gaps are placed by their distance from the rod's start; the tip is 1 mm before its end.
  const double length = (kTo - kFrom).norm();
  const Volume narrow = Rod(kFrom, kTo, length - 0.8, length - 0.76);
  EXPECT_NEAR(MeasureTipEnd(narrow, s.threshold, s.artifact, tip, kAxis, 0.31, {}).end_distance_mm, 1.0, 0.06);
  const Volume wide = Rod(kFrom, kTo, length - 0.9, length - 0.6);
  EXPECT_LT(MeasureTipEnd(wide, s.threshold, s.artifact, tip, kAxis, 0.31, {}).end_distance_mm, 0.15);
}

TEST(TipPlausibilityTest, ARodThatRunsOutOfTheFieldReachesTheEdge) {
  const Eigen::Vector3d far(3.5, 3.7, 2.2);  // beyond the 2.95 mm field
  const Volume v = Rod(kFrom, far);
  const Scan s = Flat(v);
  const Eigen::Vector3d a = (far - kFrom).normalized();
  EXPECT_TRUE(MeasureTipEnd(v, s.threshold, s.artifact, kFrom + 2.0 * a, a, 0.31, {}).reaches_edge);
}

// Dark voxels, artefact rows and voxels off the axis do not count.
TEST(TipPlausibilityTest, IgnoresArtefactRowsAndWhatIsOffTheAxis) {
  const Volume v = Rod(kFrom, kTo);
  Scan s = Flat(v);
  const Eigen::Vector3d tip = kTo - 0.5 * kAxis;
  std::fill(s.artifact.begin(), s.artifact.end(), true);
  EXPECT_EQ(MeasureTipEnd(v, s.threshold, s.artifact, tip, kAxis, 0.31, {}).corridor_voxels, 0);
  const Eigen::Vector3d sideways = kAxis.cross(Eigen::Vector3d::UnitZ()).normalized();
  s = Flat(v);
  EXPECT_EQ(MeasureTipEnd(v, s.threshold, s.artifact, tip + 0.5 * sideways, kAxis, 0.31, {}).corridor_voxels, 0);
}

// The hook refuses an end-method tip more than end_window_mm behind the end, keeps one within it
// and reports the distance either way.
TEST(TipPlausibilityTest, TheHookRefusesATipThatIsNotAtTheNeedlesEnd) {
  const Volume v = Rod(kFrom, kTo);
  const Scan s = Flat(v);
  NeedleDetectorOptions o;
  o.method = TipMethod::kEnd;
  o.end_window_mm = 0.5;
  for (const auto& [behind, ok] : {std::pair{0.3, true}, std::pair{0.8, false}}) {
    NeedleDetection r = Plausible();
    r.tip_raw_mm = r.tip_mm = kTo - behind * kAxis;
    r.axis = kAxis;
    CheckTipPlausibility(v, s.threshold, s.artifact, std::nullopt, o, &r);
    EXPECT_EQ(r.ok(), ok) << behind << ": " << r.status << " " << r.message;
    EXPECT_NEAR(r.end_distance_mm, behind, 0.06);
    if (!ok) {
      EXPECT_EQ(r.status, DetectionStatus::kTipNotAtNeedleEnd);
      EXPECT_NE(r.message.find("continues"), std::string::npos) << r.message;
    }
  }
  // Check 4 is the end method's: an axis tip 0.4 mm behind the end is left to the footprint's checks.
  o.method = TipMethod::kAxis;
  NeedleDetection r = Plausible();
  r.tip_raw_mm = r.tip_mm = kTo - 0.4 * kAxis;
  r.axis = kAxis;
  CheckTipPlausibility(v, s.threshold, s.artifact, std::nullopt, o, &r);
  EXPECT_TRUE(r.ok()) << r.message;
  o.method = TipMethod::kEnd;
  // Disabled, or a failed detection: untouched.
  o.plausibility.enabled = false;
  r.status = DetectionStatus::kOk;
  r.end_distance_mm = 0.0;
  CheckTipPlausibility(v, s.threshold, s.artifact, std::nullopt, o, &r);
  EXPECT_TRUE(r.ok());
  EXPECT_EQ(r.end_distance_mm, 0.0);
}

// Checks 1–3, each on a tip that passes the others, at the rod's end: out of the box, a crooked
// needle (points 0.8 mm RMS about the axis, more than two 0.31 mm diameters), a footprint whose
// slope is no bevel's (2°, 75°: where the sampling tells) or whose silhouette does not fit (label RMS 0.45).
TEST(TipPlausibilityTest, RefusesATipOutOfTheBoxOrOfANeedleThatIsNoBevelledTube) {
  const Volume v = Rod(kFrom, kTo);
  const Scan s = Flat(v);
  NeedleDetectorOptions o;
  auto check = [&](NeedleDetection r) {
    r.tip_raw_mm = r.tip_mm = kTo;
    r.axis = kAxis;
    CheckTipPlausibility(v, s.threshold, s.artifact, std::nullopt, o, &r);
    return r;
  };
  EXPECT_TRUE(check(Plausible()).ok()) << check(Plausible()).message;
  NeedleDetection outside = Plausible();
  outside.axis = kAxis;
  outside.tip_raw_mm = outside.tip_mm = Eigen::Vector3d(1.0, 1.0, -0.02);
  CheckTipPlausibility(v, s.threshold, s.artifact, std::nullopt, o, &outside);
  EXPECT_EQ(outside.status, DetectionStatus::kTipOutOfView) << outside.message;
  NeedleDetection crooked = Plausible();
  crooked.axis_rms_residual_mm = 0.8;
  EXPECT_EQ(check(crooked).status, DetectionStatus::kTipImplausible);
  EXPECT_NE(check(crooked).message.find("straight"), std::string::npos) << check(crooked).message;
  // On the real scanner's 47 µm lattice a 2° taper is told from a 5° one (their widths differ by
  // more than a voxel over the last 0.15 mm of the window), a 75° or 85° one not from 60° (all
  // reach nearly full width within one voxel of the end), so those pass.
  for (const double bevel_deg : {2.0, 75.0, 85.0}) {
    NeedleDetection flat = Plausible();
    flat.taper_slope = std::tan(bevel_deg * M_PI / 180.0);
    if (bevel_deg < 5.0) {
      EXPECT_EQ(check(flat).status, DetectionStatus::kTipImplausible) << bevel_deg;
      EXPECT_NE(check(flat).message.find("bevel"), std::string::npos) << check(flat).message;
    } else {
      EXPECT_TRUE(check(flat).ok()) << bevel_deg << "°: " << check(flat).message;
    }
  }
  // On a lattice of 10 µm (the simulator's full size is 5.9 × 24 µm) both are refused.
  const Volume fine(VoxelType::kUint8, VolumeGeometry{200, 220, 260, 0.01, 0.01, 0.005859375});
  for (const double bevel_deg : {2.0, 75.0}) {
    NeedleDetection flat = Plausible();
    flat.taper_slope = std::tan(bevel_deg * M_PI / 180.0);
    flat.tip_raw_mm = flat.tip_mm = kTo;
    flat.axis = kAxis;
    CheckTipPlausibility(fine, std::vector<double>(220, 50.0), std::vector<bool>(260, false), std::nullopt, o, &flat);
    EXPECT_EQ(flat.status, DetectionStatus::kTipImplausible) << bevel_deg;
    EXPECT_NE(flat.message.find("bevel"), std::string::npos) << flat.message;
  }
  NeedleDetection misfit = Plausible();
  misfit.taper_rms_residual_mm = 0.45;
  EXPECT_EQ(check(misfit).status, DetectionStatus::kTipImplausible);
  // The `end` method fits no footprint: check 3 does not apply to it.
  o.method = TipMethod::kEnd;
  EXPECT_TRUE(check(misfit).ok()) << check(misfit).message;
}

TEST(TipPlausibilityTest, RefusesWhatItCannotHonour) {
  const Volume v = Rod(kFrom, kTo);
  const Scan s = Flat(v);
  EXPECT_THROW(MeasureTipEnd(v, std::vector<double>(3, 50.0), s.artifact, kTo, kAxis, 0.31, {}), std::invalid_argument);
  Volume floats(VoxelType::kFloat32, v.geometry());
  EXPECT_THROW(MeasureTipEnd(floats, s.threshold, s.artifact, kTo, kAxis, 0.31, {}), std::invalid_argument);
  TipPlausibilityOptions bad;
  bad.gap_voxels = 0.5;
  std::string why;
  EXPECT_FALSE(bad.IsValid(&why));
  EXPECT_NE(why.find("gap_voxels"), std::string::npos);
  NeedleDetectorOptions o;
  o.plausibility.look_ahead_mm = -1.0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("look_ahead"), std::string::npos) << why;
}

}  // namespace
}  // namespace octcal::detection
