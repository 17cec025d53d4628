#pragma once

/// @file
/// Is a located tip the needle's end? Checks run by the detector after every tip method (not for
/// the ball) that turn a doubtful tip into a refusal with its reason instead of a wrong point
/// (issue #23: the `end` method reported a break in the needle's image 0.7 mm before its end as
/// the tip). In order; the first that fails sets the status and the message:
///
/// 1. Bounds: the tip (raw mm) inside the scanned box, `edge_margin_mm` from its faces →
///    kTipOutOfView.
/// 2. Straightness: the needle's points (the tip method's: surface or voxels, corrected mm) lie
///    about their fitted line with an RMS ρ; a straight tube's image has ρ of the order of its
///    diameter D (its points spread over its cross-section and, for `end` on the real scanner,
///    the second band 0.58 mm below: ρ = 0.31–0.34 mm on the real frames with D = 0.31 mm
///    nominal). ρ > max_axis_rms_diameters·D says the cluster is not one straight needle →
///    kTipImplausible.
/// 3. Footprint (`axis` only): the fitted bevel slope k = tan β must be a bevel's,
///    β ∈ [min_bevel_deg, max_bevel_deg] — or not distinguishable from the nearest bound at the
///    volume's sampling (BevelsDistinguishable: at the real scanner's 47 µm lateral voxels no bevel
///    steeper than 60° can be told from a square end, nor 3° from 5°) — and the silhouette must fit
///    its labels, RMS of label residuals ≤ max_footprint_rms (0 perfect, 0.5 no better than a coin)
///    → kTipImplausible.
/// 4. The end (`end` only: the other methods model the tip's shape, check 3, and under the
///    paper's σ 40 speckle the corridor's bright voxels bridge every gap): along the axis a beyond the tip p, the
///    bright voxels (above their B-scan's threshold, outside the artefact rows) within the needle's radius r of the
///    line p + t·a, t ≥ 0, are the needle's last part and then nothing:
///      end distance t_end = the largest t reached from t = 0 by steps shorter than the gap g
///                   (g = gap_voxels lateral voxels: a needle's image has no holes wider).
///    The `end` method puts its point at the centroid of the needle's last L mm: within L of the
///    end. A larger t_end says the needle goes on past the point the detector took for its end —
///    its image has a gap (the cluster stopped there) or something touches it in line →
///    kTipNotAtNeedleEnd, or kTipOutOfView when that corridor runs on to a face of the box.
/// The end distance is reported with every tip (NeedleDetection::end_distance_mm): across the
/// frames of one needle it is nearly constant. Consistency with other frames is judged where they
/// are: `octcal evaluate` lists the frames whose error against the calibration is beyond Tukey's
/// far-out fence (docs/real-data.md).

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"

namespace octcal {

struct NeedleDetection;
struct NeedleDetectorOptions;

struct TipPlausibilityOptions {
  bool enabled = true;
  /// Check 2: largest RMS of the needle's points about their axis, in needle diameters.
  double max_axis_rms_diameters = 2.0;
  /// Check 3: the bevel angles a footprint may show (deg) and the largest label RMS.
  double min_bevel_deg = 5.0;
  double max_bevel_deg = 60.0;
  double max_footprint_rms = 0.35;
  /// Check 4: how far beyond the tip the corridor is searched (mm); past every method's allowance.
  double look_ahead_mm = 1.5;
  /// Corridor radius in needle radii (the needle's own cross-section).
  double corridor_radii = 1.0;
  /// Largest hole in the needle's image, in lateral voxels (the coarser of dx, dy).
  double gap_voxels = 2.0;

  bool IsValid(std::string* error) const;
};

namespace detection {

/// What the corridor beyond a tip holds (check 4).
struct TipEndEvidence {
  double end_distance_mm = 0.0;  ///< t_end (mm, along the axis).
  int corridor_voxels = 0;       ///< Bright voxels in the searched corridor.
  bool reaches_edge = false;     ///< The run from the tip reaches a face of the scanned box.
};

/// The corridor beyond `tip_raw_mm` along `axis_raw` (unit, raw mm, towards the tip): bright
/// voxels are those above `bscan_threshold[j]`, outside `artifact_row[k]`. The volume must be
/// uint8. Throws std::invalid_argument on sizes that do not match the volume.
TipEndEvidence MeasureTipEnd(const Volume& volume, const std::vector<double>& bscan_threshold,
                             const std::vector<bool>& artifact_row, const Eigen::Vector3d& tip_raw_mm,
                             const Eigen::Vector3d& axis_raw, double needle_diameter_mm,
                             const TipPlausibilityOptions& options);

/// Check 3's resolution: whether the footprints of bevels with slopes k1 and k2 (tan β) on a tube
/// of radius R differ in what a lattice with A-scan spacings `across_mm` (across the needle) and
/// `along_mm` (along it) labels within the fit's window of `length_mm` behind the cut's end.
/// Footprint full width 2h, h(Δs) = √(2Ru − u²), u = min(R, k Δs) (the symmetric model); the two
/// are told apart when their widths differ by at least one across spacing over a stretch at least
/// one along spacing long (so that some row of A-scans sees the difference whatever the lattice's
/// phase).
bool BevelsDistinguishable(double k1, double k2, double radius_mm, double length_mm, double across_mm, double along_mm);

/// Check 4's allowance for the detector's tip method: how far behind the needle's end its tip may lie (mm).
double EndDistanceAllowance(const NeedleDetectorOptions& options, const VolumeGeometry& geometry);

/// The detector's hook: runs checks 1–4 on an ok tip, stores the end distance in `r` and refuses
/// the tip (status and message) when a check fails. The axis is r->axis (corrected frame, mapped
/// to raw through `distortion` when given). Does nothing for the ball, a failed detection or when
/// options.plausibility.enabled is false.
void CheckTipPlausibility(const Volume& volume, const std::vector<double>& bscan_threshold,
                          const std::vector<bool>& artifact_row, const std::optional<FanModel>& distortion,
                          const NeedleDetectorOptions& options, NeedleDetection* r);

}  // namespace detection
}  // namespace octcal
