#pragma once

/// @file
/// The volume-level step of the detector without PCL: the voxel grid and the Euclidean
/// clusters of the paper (PCL's VoxelGrid + EuclideanClusterExtraction, pcl_clusters.h) as
/// connected components on the voxel lattice — the same clusters, ~50× faster.

#include <cstddef>

#include "common/detection/needle_detector.h"
#include "common/detection/segmentation.h"
#include "common/volume/volume.h"

namespace octcal::detection {

/// The voxel lattices index their cells with 4-byte ids.
void RequireLatticeFits(std::size_t cells, double leaf_mm);

/// The Euclidean cluster tolerance t (mm): the option, or max(0.05 mm, 1.6 × the coarser lateral
/// spacing) so that neighbouring B-scans of one object always connect.
double ClusterTolerance(const NeedleDetectorOptions& o, const VolumeGeometry& g);

/// Centroids of cells d cells apart are at least (d − 1)·leaf apart, so only cells within
/// r = ⌊t / leaf⌋ + 1 of each other can connect. Throws std::invalid_argument when a leaf far
/// below the tolerance would make every cell search (2r + 1)³ others.
int NeighbourReach(const NeedleDetectorOptions& o, const VolumeGeometry& g);

/// The same two steps without PCL, as connected components on the voxel lattice (octcal's
/// default, ~50× faster, same clusters):
/// - voxel grid: cell = ⌊p / leaf⌋ per axis (computed in float, as PCL does), the centroid and
///   the vote (any voted pixel) of each occupied cell, cells in PCL's order (x fastest);
/// - Euclidean clusters: two cells connect when their centroids are within the tolerance t.
///   Centroids of cells d cells apart are at least (d − 1)·leaf apart, so only cells within
///   r = ⌊t / leaf⌋ + 1 of each other need testing: a dense lattice of cell ids makes every test
///   one array read, and a union–find joins them. Clusters smaller than min_cluster_points are
///   dropped; the rest are ordered by size, largest first (as PCL orders them).
void ClusterPixelsGrid(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t);

}  // namespace octcal::detection
