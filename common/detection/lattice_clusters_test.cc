// The lattice's connected components against PCL's Euclidean clusters (pcl_clusters.h) on
// synthetic foregrounds: the same voxel grid and the same partition into clusters.

#include "common/detection/lattice_clusters.h"

#include <algorithm>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "common/detection/pcl_clusters.h"

namespace octcal::detection {
namespace {

VolumeGeometry Geometry() {
  VolumeGeometry g;
  g.nx = 128;
  g.ny = 32;
  g.nz = 256;
  g.dx_mm = 3.01 / 128;
  g.dy_mm = 3.10 / 32;
  g.dz_mm = 2.6 / 256;
  return g;
}

// Blobs of random sizes and positions (some touching, some alone, some a few pixels), a random
// fraction of their pixels voted; pixels in (j, i, k) order as every segmentation lists them.
Segmentation Blobs(const VolumeGeometry& g, unsigned seed) {
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  struct Blob {
    Eigen::Vector3d centre, radius;
    double voted;
  };
  std::vector<Blob> blobs;
  for (int b = 0; b < 12; ++b) {
    blobs.push_back({Eigen::Vector3d(u(random) * g.nx, u(random) * g.ny, u(random) * g.nz),
                     Eigen::Vector3d(1 + 8 * u(random), 0.5 + 2 * u(random), 1 + 10 * u(random)),
                     u(random) < 0.5 ? 0.1 : 0.0});
  }
  Segmentation seg;
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      for (int k = 0; k < g.nz; ++k) {
        for (const Blob& b : blobs) {
          if (((Eigen::Vector3d(i, j, k) - b.centre).cwiseQuotient(b.radius)).squaredNorm() > 1.0) continue;
          seg.pixels.push_back({static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(j),
                                static_cast<std::uint16_t>(k), u(random) < b.voted});
          break;
        }
      }
    }
  }
  return seg;
}

// Clusters as sets of pixels (PCL orders equal-sized clusters arbitrarily): pixel n's cluster,
// renamed by the first pixel of each.
std::vector<int> Partition(const Segmentation& seg) {
  std::map<int, int> name;
  std::vector<int> out;
  for (std::size_t n = 0; n < seg.pixels.size(); ++n) {
    const int c = seg.pixel_cluster[n];
    out.push_back(c < 0 ? -1 : name.emplace(c, static_cast<int>(n)).first->second);
  }
  return out;
}

std::vector<std::pair<int, int>> SizesAndVotes(const Segmentation& seg) {
  std::vector<std::pair<int, int>> out;
  for (std::size_t c = 0; c < seg.cluster_points.size(); ++c)
    out.emplace_back(seg.cluster_points[c], seg.cluster_votes[c]);
  std::sort(out.begin(), out.end());
  return out;
}

TEST(LatticeClustersTest, SameClustersAsPcl) {
  const VolumeGeometry g = Geometry();
  const Volume volume(VoxelType::kUint8, g);
  for (unsigned seed = 1; seed <= 6; ++seed) {
    Segmentation lattice = Blobs(g, seed), pcl = lattice;
    ASSERT_GT(lattice.pixels.size(), 100u);
    NeedleDetectorOptions o;
    o.min_cluster_points = 5;
    DetectionTimings t;
    ClusterPixelsGrid(volume, o, &lattice, &t);
    ClusterPixelsPcl(volume, o, &pcl, &t);
    EXPECT_EQ(lattice.grid.size(), pcl.grid.size()) << "seed " << seed;
    EXPECT_EQ(SizesAndVotes(lattice), SizesAndVotes(pcl)) << "seed " << seed;
    EXPECT_EQ(Partition(lattice), Partition(pcl)) << "seed " << seed;
    EXPECT_GE(lattice.cluster_points.size(), 3u) << "seed " << seed;
    // Largest first.
    EXPECT_TRUE(std::is_sorted(lattice.cluster_points.rbegin(), lattice.cluster_points.rend())) << "seed " << seed;
  }
}

TEST(LatticeClustersTest, TheToleranceFollowsTheLateralSpacing) {
  VolumeGeometry g = Geometry();
  NeedleDetectorOptions o;
  EXPECT_DOUBLE_EQ(ClusterTolerance(o, g), 1.6 * g.dy_mm);
  g.dx_mm = g.dy_mm = 0.01;
  EXPECT_DOUBLE_EQ(ClusterTolerance(o, g), 0.05);
  o.cluster_tolerance_mm = 0.07;
  EXPECT_DOUBLE_EQ(ClusterTolerance(o, g), 0.07);
}

TEST(LatticeClustersTest, RefusesLatticesItCannotIndex) {
  const VolumeGeometry g = Geometry();
  NeedleDetectorOptions o;
  o.voxel_leaf_mm = 0.001;  // the reach would be ~150 cells
  EXPECT_THROW(NeighbourReach(o, g), std::invalid_argument);
  EXPECT_THROW(RequireLatticeFits((std::size_t{1} << 31) + 1, 0.001), std::invalid_argument);
  EXPECT_NO_THROW(RequireLatticeFits(std::size_t{1} << 31, 0.001));
}

}  // namespace
}  // namespace octcal::detection
