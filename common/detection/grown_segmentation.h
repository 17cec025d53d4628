#pragma once

/// @file
/// octcal's default pipeline (Clustering::kGrown): the segmentation and the clusters of
/// SegmentVolume + ClusterPixelsGrid — the same thresholds, filters, contours, ellipses, votes,
/// voxel-grid centroids and connectivity — for the clusters that hold votes, the only ones
/// Algorithm 1 and the tip can use. The needle and the tissue's surface are a small part of the
/// volume, so nothing else is filtered or read:
///   1. one pass over the volume: thresholds, artefact rows, chunk maxima (ScanVolume);
///   2. the first filtered foreground sample of every A-scan (LazyForeground), then steps 3–4;
///   3. step 5 over the foreground inside each needle ellipse's box only;
///   4. the voxel-grid cells of the voted pixels are the seeds; a breadth-first search adds
///      every cell whose centroid is within the tolerance of one already found (the test of
///      ClusterPixelsGrid), computing each cell's centroid from its pixels when first reached.
/// A component is the union–find component of ClusterPixelsGrid that contains the seed, so the
/// clusters with votes, their sizes, votes and order are the same; the components without
/// votes are never built (NeedleDetection::clusters counts the voted ones).

#include <cstdint>
#include <vector>

#include "common/detection/foreground.h"
#include "common/detection/needle_detector.h"
#include "common/detection/segmentation.h"
#include "common/volume/volume.h"

namespace octcal::detection {

/// Whether the grown pipeline gives SegmentVolume + ClusterPixelsGrid's result for these options
/// and this geometry (it needs the 3×3 filter kernels).
bool GrownPipelineApplies(const NeedleDetectorOptions& o, const VolumeGeometry& g);

/// The grown pipeline's working memory (~0.6 × a volume), kept by the detector between volumes
/// so that a stream of volumes does not fault it in again for each (see LazyForeground::Workspace).
struct GrownWorkspace {
  VolumeScan scan;
  LazyForeground::Workspace foreground;
  std::vector<std::int32_t> lattice;  // all 0 between volumes
  std::vector<bool> artifact_rows;    // the previous volume's
};

/// Segmentation and clusters (with votes) of `volume` into *seg, reusing *workspace.
void SegmentAndGrow(const Volume& volume, const NeedleDetectorOptions& o, GrownWorkspace* workspace, Segmentation* seg,
                    DetectionTimings* t);

}  // namespace octcal::detection
