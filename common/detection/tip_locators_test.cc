// The `end` tip on a synthetic rod, where the tip it must report is computed from the voxels:
// the centroid of the rod's last end_window_mm, and a refusal when that end leaves the field.

#include "common/detection/tip_locators.h"

#include <gtest/gtest.h>

#include "common/detection/lattice_clusters.h"
#include "common/detection/test_volumes.h"

namespace octcal::detection {
namespace {

// Segmentation and clusters, and the cluster with most votes (Algorithm 1).
int SegmentAndChoose(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg) {
  seg->bscan_threshold.assign(static_cast<std::size_t>(volume.geometry().ny), 0.0);
  DetectionTimings t;
  SegmentVolume(volume, o, seg, &t);
  ClusterPixelsGrid(volume, o, seg, &t);
  int needle = 0;
  for (std::size_t c = 1; c < seg->cluster_votes.size(); ++c) {
    if (seg->cluster_votes[c] > seg->cluster_votes[static_cast<std::size_t>(needle)]) needle = static_cast<int>(c);
  }
  return needle;
}

TEST(TipLocatorsTest, EndIsTheCentroidOfTheRodsLastWindow) {
  const double rod_end_mm = 2.0;
  const Volume volume = RodOverSlab(rod_end_mm, -1);
  const VolumeGeometry& g = volume.geometry();
  NeedleDetectorOptions o;
  o.method = TipMethod::kEnd;
  Segmentation seg;
  const int needle = SegmentAndChoose(volume, o, &seg);
  ASSERT_GT(seg.cluster_votes[static_cast<std::size_t>(needle)], 0);
  NeedleDetection r;
  LocateTipEnd(volume, seg, needle, o, std::nullopt, &r);
  ASSERT_EQ(r.status, DetectionStatus::kOk) << r.message;
  // The expected point from the volume: the rod's bright voxels with x ≥ x_max − L.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int count = 0;
  const int i_last = static_cast<int>(rod_end_mm / g.dx_mm);
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      for (int k = 0; k < g.nz; ++k) {
        const Eigen::Vector3d p = g.RawPoint_mm(i, j, k);
        if (p.z() > 1.5 || volume.data<std::uint8_t>()[volume.Offset(i, j, k)] == 0) continue;
        if (p.x() < i_last * g.dx_mm - o.end_window_mm) continue;
        sum += p;
        ++count;
      }
    }
  }
  const Eigen::Vector3d expected = sum / count;
  // The axis is fitted to the rod's voxels, X to within their lattice's asymmetry: the window's
  // boundary may move by a voxel's fraction, so the centroid agrees to 1 µm.
  EXPECT_LT((r.tip_mm - expected).norm(), 0.001) << r.tip_mm.transpose() << " vs " << expected.transpose();
  EXPECT_GT(r.axis.x(), 0.99);
  EXPECT_EQ(r.insertion_direction, InsertionDirection::kPlusX);
}

TEST(TipLocatorsTest, EndRefusesATipAtTheFieldsEdge) {
  // The rod crosses the whole field: both ends at an edge.
  const Volume volume = RodOverSlab(10.0, -1);
  NeedleDetectorOptions o;
  o.method = TipMethod::kEnd;
  Segmentation seg;
  const int needle = SegmentAndChoose(volume, o, &seg);
  NeedleDetection r;
  LocateTipEnd(volume, seg, needle, o, std::nullopt, &r);
  EXPECT_EQ(r.status, DetectionStatus::kTipOutOfView) << r.message;
}

}  // namespace
}  // namespace octcal::detection
