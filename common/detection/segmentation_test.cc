// Steps 1–2 and the whole-volume segmentation on a synthetic volume: thresholds per B-scan,
// artefact rows ignored, a needle's pixels voted and the tissue's not.

#include "common/detection/segmentation.h"

#include <cmath>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "common/detection/test_volumes.h"

namespace octcal::detection {
namespace {

TEST(SegmentationTest, TheThresholdIsMeanPlusKSigmaNeverBelowTheFloor) {
  NeedleDetectorOptions o;
  o.threshold_k = 2.0;
  o.min_threshold_grey = 20.0;
  EXPECT_DOUBLE_EQ(BScanThreshold(o, 30.0, 10.0), 50.0);
  EXPECT_DOUBLE_EQ(BScanThreshold(o, 2.0, 3.0), 20.0);
  EXPECT_EQ(ThresholdLevel(50.7), 50);  // cv::threshold keeps v > ⌊T⌋
  EXPECT_EQ(ThresholdLevel(900.0), 255);
}

// A bright rod along X over a flat bright slab, and one artefact row bright everywhere: the
// rod's pixels vote (its sections across X are half-ellipses of its diameter), the slab's and
// the artefact row's do not.
TEST(SegmentationTest, ARodVotesATissueSlabAndAnArtefactRowDoNot) {
  const int artefact_k = 10;
  const Volume volume = RodOverSlab(2.0, artefact_k);
  const VolumeGeometry& g = volume.geometry();
  const double slab_mm = 2.0;
  NeedleDetectorOptions o;
  Segmentation seg;
  seg.bscan_threshold.assign(static_cast<std::size_t>(g.ny), 0.0);
  DetectionTimings t;
  SegmentVolume(volume, o, &seg, &t);
  EXPECT_TRUE(seg.artifact_row[artefact_k]);
  int rod_votes = 0, other_votes = 0;
  for (const ForegroundPixel& p : seg.pixels) {
    EXPECT_NE(p.k, artefact_k) << "an artefact row's pixel is foreground";
    const bool on_rod = p.k * g.dz_mm < slab_mm - 0.05;
    if (p.voted) (on_rod ? rod_votes : other_votes) += 1;
  }
  EXPECT_GT(rod_votes, 100);
  EXPECT_EQ(other_votes, 0);
  EXPECT_GT(seg.ellipses.needle, 50);  // one per Y section over the rod's 2 mm
  // Pixels in (j, i, k) order.
  for (std::size_t n = 1; n < seg.pixels.size(); ++n) {
    const ForegroundPixel &a = seg.pixels[n - 1], &b = seg.pixels[n];
    EXPECT_TRUE(std::tie(a.j, a.i, a.k) < std::tie(b.j, b.i, b.k));
    if (!(std::tie(a.j, a.i, a.k) < std::tie(b.j, b.i, b.k))) break;
  }
}

}  // namespace
}  // namespace octcal::detection
