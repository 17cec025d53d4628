#pragma once

/// @file
/// OCT calibration from volumes of a flat glass slide (paper §III-A).
///
/// 1. Surface: in every A-scan the slide's top surface is the first sample above a threshold;
///    its depth is refined to a fraction of a sample around the peak (surface_peak.h: the
///    vertex of the parabola through the grey levels, which are log intensity, or the midpoint
///    of a saturated plateau).
/// 2. Joint fit (octcal's method): find the fan model F and one plane per volume v,
///    z' = a_v x' + b_v y' + c_v, minimising over all A-scans of all volumes at once
///
///        Σ_v Σ_p ( F(p)_z − a_v F(p)_x − b_v F(p)_y − c_v )²,   p = raw surface point,
///
///    by Levenberg–Marquardt (Ceres, automatic derivatives), then drop points whose residual
///    exceeds `outlier_mad_factor` robust standard deviations (1.4826·MAD) and fit again.
///    Gauge: only tilt − x_c/z_xc is observable from planes of unknown tilt (likewise for y),
///    so x_c and y_c are held at a gauge value (by default the field's centre) and only z_xc,
///    z_yc and the planes are estimated. An error in x_c or y_c is to first order a rotation
///    of the corrected space by δx_c / z_xc, which the hand-eye transform absorbs.
/// 3. The paper's recipe, reported beside it: a circle fitted (algebraically, Kåsa) to the
///    surface of every X B-scan, (x, z), and of every Y B-scan, (y, z). In raw coordinates a
///    level surface at depth w_v is an arc of radius ρ = z_pivot + w_v centred at
///    (u_pivot, w_v + ρ), so each circle gives u_pivot and z_pivot = 2ρ − w_c; the per-B-scan
///    values are averaged. It assumes a level slide, and the arc's sagitta is only a few µm
///    (z_yc ≈ 430 mm over 3 mm: 2.8 µm), so it is far noisier than the joint fit.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "common/base/enum_names.h"
#include "common/distortion/fan_model.h"
#include "common/volume/volume.h"

namespace octcal {

struct SlideCalibrationOptions {
  /// Grey level that marks the surface; 0 = automatic (halfway between the volume's median
  /// and its 99.99th percentile).
  double threshold_grey = 0.0;
  /// Gauge values for x_c and y_c (mm); unset = the centre of the raw field of view.
  std::optional<double> x_c_gauge_mm;
  std::optional<double> y_c_gauge_mm;
  double outlier_mad_factor = 5.0;
  /// Starting pivot distances (mm); the fit is insensitive to them within a factor ~10.
  double initial_z_mm = 200.0;
  int max_iterations = 200;
  /// Depth samples ignored at the top of each A-scan (reflection artefacts of some scanners).
  int skip_top_samples = 0;

  bool IsValid(std::string* error) const;
};

/// One located surface sample: raw coordinates (mm) of A-scan (i, j) of volume v.
struct SurfacePoint {
  int volume = 0;
  int i = 0, j = 0;
  Eigen::Vector3d p_raw_mm;
};

/// A slide calibration's outcome: a fan model (kOk), or why the volumes cannot give one.
enum class SlideCalibrationStatus {
  kOk,
  kInvalidSlides,  ///< None given, of different geometries or voxel types, or a point of no volume.
  kTooFewPoints,   ///< The surface was found in too few A-scans to see its curvature.
  kNotFlat,        ///< The located points do not fit one plane: not a slide.
  kFitFailed,      ///< The solver gave no usable solution.
};
inline constexpr EnumNames<SlideCalibrationStatus, 5> kSlideCalibrationStatusNames{
    {{SlideCalibrationStatus::kOk, "ok"},
     {SlideCalibrationStatus::kInvalidSlides, "invalid slides"},
     {SlideCalibrationStatus::kTooFewPoints, "too few surface points"},
     {SlideCalibrationStatus::kNotFlat, "not flat"},
     {SlideCalibrationStatus::kFitFailed, "fit failed"}}};
inline std::string ToString(SlideCalibrationStatus status) { return NameOf(kSlideCalibrationStatusNames, status); }

struct SlideCalibrationSummary {
  SlideCalibrationStatus status = SlideCalibrationStatus::kInvalidSlides;
  bool ok() const { return status == SlideCalibrationStatus::kOk; }
  std::string message;  ///< Why not; otherwise a one-line report.
  FanModel model;       ///< x_c, y_c are the gauge values.
  double z_xc_stderr_mm = 0.0;
  double z_yc_stderr_mm = 0.0;
  /// The paper's recipe (circle per B-scan, centres averaged), for comparison.
  FanModel paper_recipe;
  double flatness_rms_before_mm = 0.0;  ///< RMS distance of raw points from their best plane.
  double flatness_rms_after_mm = 0.0;   ///< RMS distance of corrected points from the plane.
  int points_used = 0;
  int points_rejected = 0;              ///< Outliers, saturated or missing surfaces.
  std::vector<Eigen::Vector3d> planes;  ///< (a, b, c) of z' = a x' + b y' + c per volume.
  int iterations = 0;
};

/// Finds the slide's top surface in every A-scan of a uint8 `volume` (index `volume_index` in
/// the result). A-scans without a surface are skipped. Throws std::invalid_argument for other
/// voxel types.
std::vector<SurfacePoint> FindSlideSurface(const Volume& volume, int volume_index,
                                           const SlideCalibrationOptions& options);

/// Estimates the fan model from one or more slide volumes (all of the same geometry).
/// Returns its status with a message (never throws on bad data) when there are too few surface
/// points or the fit fails; throws std::invalid_argument on invalid options.
SlideCalibrationSummary CalibrateFromSlides(const std::vector<const Volume*>& volumes,
                                            const SlideCalibrationOptions& options);

/// The same fit from the surfaces FindSlideSurface found in `volume_count` slide volumes of
/// `geometry`, indexed 0 … volume_count − 1, so that a caller that sees one volume at a time
/// keeps its surface (a few MiB) rather than the volume. Returns its status with a message as
/// CalibrateFromSlides does, and for a point whose volume index is out of range.
SlideCalibrationSummary CalibrateFromSlideSurfaces(const VolumeGeometry& geometry, int volume_count,
                                                   const std::vector<SurfacePoint>& points,
                                                   const SlideCalibrationOptions& options);

}  // namespace octcal
