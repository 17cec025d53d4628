// The ball locator on the simulated ball, against its true centre, and its refusal where no
// ball is.

#include "common/detection/ball_locator.h"

#include <gtest/gtest.h>

#include "common/detection/grown_segmentation.h"
#include "common/simulation/simulated_world.h"

namespace octcal::detection {
namespace {

int SegmentAndChoose(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg) {
  seg->bscan_threshold.assign(static_cast<std::size_t>(volume.geometry().ny), 0.0);
  GrownWorkspace workspace;
  DetectionTimings t;
  SegmentAndGrow(volume, o, &workspace, seg, &t);
  int needle = 0;
  for (std::size_t c = 1; c < seg->cluster_votes.size(); ++c) {
    if (seg->cluster_votes[c] > seg->cluster_votes[static_cast<std::size_t>(needle)]) needle = static_cast<int>(c);
  }
  return needle;
}

// Absolute, against the simulator's true centre: within 2 µm (the paper's ball reference is
// 7 µm; octcal's target for the reference is 2 µm), with the 0.25 mm radius found to 5 µm.
TEST(BallLocatorTest, FindsTheBallsCentre) {
  SimulatedWorldOptions w;
  w.geometry = PaperGeometry(VolumeSize::kSmall);
  w.realism.threads = 2;
  w.ball = true;
  const SimulatedWorld world(w);
  for (int f : {0, 20}) {
    const SimulatedFrame frame = world.Acquire(PaperTrajectory1()[static_cast<std::size_t>(f)], f);
    NeedleDetectorOptions o;
    o.ball = true;
    Segmentation seg;
    const int needle = SegmentAndChoose(frame.volume, o, &seg);
    NeedleDetection r;
    LocateBall(frame.volume, seg, needle, o, w.distortion, &r);
    ASSERT_EQ(r.status, DetectionStatus::kOk) << r.message;
    EXPECT_LT(1000.0 * (r.tip_mm - *frame.truth.p_Ball_O).norm(), 2.0) << "frame " << f;
    EXPECT_NEAR(r.ball_radius_mm, 0.25, 0.005);
  }
}

TEST(BallLocatorTest, ANeedleWithoutABallIsNoBall) {
  SimulatedWorldOptions w;
  w.geometry = PaperGeometry(VolumeSize::kSmall);
  w.realism.threads = 2;
  const SimulatedWorld world(w);
  const SimulatedFrame frame = world.Acquire(Eigen::Vector3d::Zero(), 0);
  NeedleDetectorOptions o;
  o.ball = true;
  Segmentation seg;
  const int needle = SegmentAndChoose(frame.volume, o, &seg);
  NeedleDetection r;
  LocateBall(frame.volume, seg, needle, o, w.distortion, &r);
  EXPECT_EQ(r.status, DetectionStatus::kNoBall) << r.message;
}

}  // namespace
}  // namespace octcal::detection
