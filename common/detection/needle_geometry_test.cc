// The needle's shared geometry on synthetic clusters: the line fit, the distance to the box's
// faces, and which end is the tip.

#include "common/detection/needle_geometry.h"

#include <cmath>
#include <vector>

#include <gtest/gtest.h>

namespace octcal::detection {
namespace {

VolumeGeometry Box() {
  VolumeGeometry g;
  g.nx = 100;
  g.ny = 80;
  g.nz = 200;
  g.dx_mm = 0.01;
  g.dy_mm = 0.02;
  g.dz_mm = 0.005;
  return g;
}

// One cluster (0) of pixels along X from i0 to i1 at (j, k), in (j, i, k) order.
Segmentation RodAlongX(int i0, int i1, int j, int k) {
  Segmentation seg;
  for (int i = i0; i <= i1; ++i) {
    seg.pixels.push_back(
        {static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(j), static_cast<std::uint16_t>(k), true});
    seg.pixel_cluster.push_back(0);
  }
  return seg;
}

std::vector<Eigen::Vector3d> RawPoints(const Segmentation& seg, const VolumeGeometry& g) {
  std::vector<Eigen::Vector3d> points;
  for (const ForegroundPixel& p : seg.pixels) points.push_back(g.RawPoint_mm(p.i, p.j, p.k));
  return points;
}

TEST(NeedleGeometryTest, FitLineIsExactOnALine) {
  const Eigen::Vector3d origin(0.3, -0.2, 1.1), direction = Eigen::Vector3d(1.0, 2.0, -0.5).normalized();
  std::vector<Eigen::Vector3d> points;
  for (int n = 0; n < 50; ++n) points.push_back(origin + 0.01 * n * direction);
  Eigen::Vector3d centroid, fitted;
  double rms = 1.0;
  FitLine(points, &centroid, &fitted, &rms);
  EXPECT_NEAR(std::abs(fitted.dot(direction)), 1.0, 1e-12);
  EXPECT_LT(rms, 1e-12);
  EXPECT_LT((centroid - (origin + 0.245 * direction)).norm(), 1e-12);
}

TEST(NeedleGeometryTest, EdgeDistanceIsToTheNearestFace) {
  const VolumeGeometry g = Box();  // extent 1.0 × 1.6 × 1.0 mm
  const Eigen::Vector3d e = g.Extent_mm();
  EXPECT_DOUBLE_EQ(EdgeDistance(g, 0.5 * e), 0.5 * std::min({e.x(), e.y(), e.z()}));
  EXPECT_NEAR(EdgeDistance(g, Eigen::Vector3d(0.03, 0.8, 0.5)), 0.03, 1e-12);
  EXPECT_NEAR(EdgeDistance(g, Eigen::Vector3d(0.5, 0.8, e.z() - 0.01)), 0.01, 1e-12);
}

TEST(NeedleGeometryTest, TheTipIsTheEndAwayFromTheFieldsEdge) {
  const VolumeGeometry g = Box();
  const NeedleDetectorOptions o;
  for (const double sign : {1.0, -1.0}) {
    // Enters at i = 0 (the field's edge), ends at i = 60: the tip is towards +x.
    const Segmentation seg = RodAlongX(0, 60, 40, 100);
    Eigen::Vector3d axis = sign * Eigen::Vector3d::UnitX();
    NeedleDetection r;
    ASSERT_TRUE(OrientTowardsTip(g, seg, 0, o, std::nullopt, RawPoints(seg, g), &axis, &r)) << r.message;
    EXPECT_GT(axis.x(), 0.0);
  }
  // Enters at the far edge: the tip is towards −x.
  const Segmentation from_far = RodAlongX(30, g.nx - 1, 40, 100);
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  NeedleDetection r;
  ASSERT_TRUE(OrientTowardsTip(g, from_far, 0, o, std::nullopt, RawPoints(from_far, g), &axis, &r));
  EXPECT_LT(axis.x(), 0.0);
}

TEST(NeedleGeometryTest, AnEndCannotBeToldIsAStatus) {
  const VolumeGeometry g = Box();
  NeedleDetectorOptions o;
  // Both ends inside the field, no insertion direction: ambiguous; with one: that end.
  const Segmentation inside = RodAlongX(20, 60, 40, 100);
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
  NeedleDetection r;
  EXPECT_FALSE(OrientTowardsTip(g, inside, 0, o, std::nullopt, RawPoints(inside, g), &axis, &r));
  EXPECT_EQ(r.status, DetectionStatus::kTipAmbiguous);
  o.insertion_direction = InsertionDirection::kMinusX;
  EXPECT_TRUE(OrientTowardsTip(g, inside, 0, o, std::nullopt, RawPoints(inside, g), &axis, &r));
  EXPECT_LT(axis.x(), 0.0);
  // Edge to edge: the tip is out of view.
  const Segmentation across = RodAlongX(0, g.nx - 1, 40, 100);
  axis = Eigen::Vector3d::UnitX();
  EXPECT_FALSE(OrientTowardsTip(g, across, 0, o, std::nullopt, RawPoints(across, g), &axis, &r));
  EXPECT_EQ(r.status, DetectionStatus::kTipOutOfView);
  // Along the beam: too steep to tell.
  axis = Eigen::Vector3d(0.1, 0.0, 1.0).normalized();
  EXPECT_FALSE(OrientTowardsTip(g, inside, 0, o, std::nullopt, RawPoints(inside, g), &axis, &r));
  EXPECT_EQ(r.status, DetectionStatus::kTooSteep);
}

TEST(NeedleGeometryTest, NearestInsertionDirection) {
  EXPECT_EQ(NearestInsertionDirection(Eigen::Vector3d(0.9, 0.3, 0.2)), InsertionDirection::kPlusX);
  EXPECT_EQ(NearestInsertionDirection(Eigen::Vector3d(-0.2, -0.9, 0.2)), InsertionDirection::kMinusY);
  EXPECT_EQ(DirectionVector(InsertionDirection::kMinusX), -Eigen::Vector3d::UnitX());
}

}  // namespace
}  // namespace octcal::detection
