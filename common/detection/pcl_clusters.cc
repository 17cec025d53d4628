#include "common/detection/pcl_clusters.h"

#include <limits>
#include <vector>

#include <pcl/filters/voxel_grid.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>
// EuclideanClusterExtraction instantiated here from PCL's own template: the paper's pipeline is
// the only user of libpcl_segmentation, which would load libpcl_features and libpcl_ml with it
// (~24 MiB of their symbol tables resident in every process that links the detector).
#include <pcl/segmentation/impl/extract_clusters.hpp>

#include "common/detection/lattice_clusters.h"

namespace octcal::detection {

// The paper's volume-level step with PCL: VoxelGrid, then EuclideanClusterExtraction over a
// kd-tree of the voxel centroids.
void ClusterPixelsPcl(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t) {
  const VolumeGeometry& g = volume.geometry();
  const auto t0 = Clock::now();
  pcl::PointCloud<pcl::PointXYZI>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZI>);
  cloud->reserve(seg->pixels.size());
  for (const ForegroundPixel& p : seg->pixels) {
    pcl::PointXYZI q;
    q.x = static_cast<float>(p.i * g.dx_mm);
    q.y = static_cast<float>(p.j * g.dy_mm);
    q.z = static_cast<float>(p.k * g.dz_mm);
    q.intensity = p.voted ? 1.0f : 0.0f;
    cloud->push_back(q);
  }
  pcl::VoxelGrid<pcl::PointXYZI> grid;
  grid.setInputCloud(cloud);
  const float leaf = static_cast<float>(o.voxel_leaf_mm);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.setSaveLeafLayout(true);
  pcl::PointCloud<pcl::PointXYZI>::Ptr centroids(new pcl::PointCloud<pcl::PointXYZI>);
  grid.filter(*centroids);
  std::vector<int> pixel_leaf(seg->pixels.size());
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) pixel_leaf[n] = grid.getCentroidIndex((*cloud)[n]);
  const auto t1 = Clock::now();

  pcl::search::KdTree<pcl::PointXYZI>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZI>);
  tree->setInputCloud(centroids);
  std::vector<pcl::PointIndices> clusters;
  pcl::EuclideanClusterExtraction<pcl::PointXYZI> extraction;
  extraction.setClusterTolerance(ClusterTolerance(o, g));
  extraction.setMinClusterSize(o.min_cluster_points);
  extraction.setMaxClusterSize(std::numeric_limits<int>::max());
  extraction.setSearchMethod(tree);
  extraction.setInputCloud(centroids);
  extraction.extract(clusters);

  seg->grid.clear();
  for (const pcl::PointXYZI& q : *centroids) seg->grid.push_back({q.x, q.y, q.z, q.intensity > 0.0f});
  seg->grid_cluster.assign(seg->grid.size(), -1);
  seg->cluster_votes.assign(clusters.size(), 0);
  seg->cluster_points.assign(clusters.size(), 0);
  for (std::size_t c = 0; c < clusters.size(); ++c) {
    for (int index : clusters[c].indices) {
      seg->grid_cluster[static_cast<std::size_t>(index)] = static_cast<int>(c);
      ++seg->cluster_points[c];
      // Algorithm 1: a voxel votes if it holds a voted pixel.
      if (seg->grid[static_cast<std::size_t>(index)].voted) ++seg->cluster_votes[c];
    }
  }
  seg->pixel_cluster.resize(seg->pixels.size());
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    seg->pixel_cluster[n] = pixel_leaf[n] >= 0 ? seg->grid_cluster[static_cast<std::size_t>(pixel_leaf[n])] : -1;
  }
  t->cloud_voxel_grid_s += Seconds(t0, t1);
  t->clustering_s += Seconds(t1, Clock::now());
}

}  // namespace octcal::detection
