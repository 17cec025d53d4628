// The grown pipeline against the whole-volume one (SegmentVolume + ClusterPixelsGrid): the
// clusters that hold votes, with the same cells, pixels and votes; and a workspace reused
// over a stream gives what a fresh one gives.

#include "common/detection/grown_segmentation.h"

#include <algorithm>
#include <set>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "common/detection/lattice_clusters.h"
#include "common/simulation/simulated_world.h"

namespace octcal::detection {
namespace {

Segmentation Whole(const Volume& volume, const NeedleDetectorOptions& o) {
  Segmentation seg;
  seg.bscan_threshold.assign(static_cast<std::size_t>(volume.geometry().ny), 0.0);
  DetectionTimings t;
  SegmentVolume(volume, o, &seg, &t);
  ClusterPixelsGrid(volume, o, &seg, &t);
  return seg;
}

Segmentation Grown(const Volume& volume, const NeedleDetectorOptions& o, GrownWorkspace* workspace) {
  Segmentation seg;
  seg.bscan_threshold.assign(static_cast<std::size_t>(volume.geometry().ny), 0.0);
  DetectionTimings t;
  SegmentAndGrow(volume, o, workspace, &seg, &t);
  return seg;
}

// The pixels (i, j, k, voted) of every cluster with votes, cluster by cluster in order.
std::vector<std::set<std::tuple<int, int, int, bool>>> VotedClusters(const Segmentation& seg) {
  std::vector<std::set<std::tuple<int, int, int, bool>>> out;
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (seg.cluster_votes[c] == 0) continue;
    std::set<std::tuple<int, int, int, bool>> pixels;
    for (std::size_t n = 0; n < seg.pixels.size(); ++n) {
      if (seg.pixel_cluster[n] != static_cast<int>(c)) continue;
      const ForegroundPixel& p = seg.pixels[n];
      pixels.insert({p.i, p.j, p.k, p.voted});
    }
    out.push_back(pixels);
  }
  return out;
}

std::vector<Volume> Stream() {
  SimulatedWorldOptions w;
  w.geometry = PaperGeometry(VolumeSize::kSmall);
  w.realism.added_noise_sigma = 20.0;
  w.realism.threads = 2;
  const SimulatedWorld world(w);
  std::vector<Volume> volumes;
  const std::vector<Eigen::Vector3d> trajectory = PaperTrajectory1();
  for (int f : {0, 15, 30}) volumes.push_back(world.Acquire(trajectory[static_cast<std::size_t>(f)], f).volume);
  return volumes;
}

TEST(GrownSegmentationTest, TheClustersWithVotesOfTheWholeVolumePipeline) {
  const NeedleDetectorOptions o;
  GrownWorkspace workspace;
  for (const Volume& volume : Stream()) {
    ASSERT_TRUE(GrownPipelineApplies(o, volume.geometry()));
    const Segmentation whole = Whole(volume, o), grown = Grown(volume, o, &workspace);
    EXPECT_EQ(grown.bscan_threshold, whole.bscan_threshold);
    EXPECT_EQ(grown.artifact_row, whole.artifact_row);
    EXPECT_EQ(grown.ellipses.needle, whole.ellipses.needle);
    const auto grown_clusters = VotedClusters(grown), whole_clusters = VotedClusters(whole);
    ASSERT_FALSE(grown_clusters.empty());
    EXPECT_EQ(grown_clusters, whole_clusters);
  }
}

TEST(GrownSegmentationTest, AReusedWorkspaceGivesWhatAFreshOneGives) {
  const NeedleDetectorOptions o;
  GrownWorkspace reused;
  const std::vector<Volume> stream = Stream();
  for (int pass = 0; pass < 2; ++pass) {
    for (const Volume& volume : stream) {
      GrownWorkspace fresh;
      const Segmentation a = Grown(volume, o, &reused), b = Grown(volume, o, &fresh);
      EXPECT_EQ(a.cluster_votes, b.cluster_votes);
      EXPECT_EQ(a.cluster_points, b.cluster_points);
      EXPECT_EQ(a.pixel_cluster, b.pixel_cluster);
      ASSERT_EQ(a.grid.size(), b.grid.size());
      for (std::size_t n = 0; n < a.grid.size(); ++n) {
        EXPECT_EQ(std::tie(a.grid[n].x, a.grid[n].y, a.grid[n].z, a.grid[n].voted),
                  std::tie(b.grid[n].x, b.grid[n].y, b.grid[n].z, b.grid[n].voted));
      }
    }
  }
}

TEST(GrownSegmentationTest, NeedsTheThreeByThreeFilters) {
  NeedleDetectorOptions o;
  const VolumeGeometry g = PaperGeometry(VolumeSize::kTiny);
  EXPECT_TRUE(GrownPipelineApplies(o, g));
  o.median_kernel_px = 5;
  EXPECT_FALSE(GrownPipelineApplies(o, g));
}

}  // namespace
}  // namespace octcal::detection
