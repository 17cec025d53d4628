#pragma once

/// @file
/// The paper's volume-level step with PCL (Clustering::kPcl): VoxelGrid of leaf
/// `voxel_leaf_mm` over the foreground pixels, then EuclideanClusterExtraction over a kd-tree of
/// the voxel centroids. lattice_clusters.h gives the same clusters without PCL.

#include "common/detection/needle_detector.h"
#include "common/detection/segmentation.h"
#include "common/volume/volume.h"

namespace octcal::detection {

/// The paper's volume-level step with PCL: VoxelGrid, then EuclideanClusterExtraction over a
/// kd-tree of the voxel centroids.
void ClusterPixelsPcl(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t);

}  // namespace octcal::detection
