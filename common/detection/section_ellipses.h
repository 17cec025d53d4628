#pragma once

/// @file
/// Steps 3–5 of the detector's segmentation (paper §III-B), on sections of the volume:
///   3. topmost contours: the first foreground sample of every A-scan, grouped into runs of
///      neighbouring A-scans whose depths differ by less than `contour_max_jump_mm`;
///   4. an ellipse fitted to every run (FitEllipse, cv::fitEllipse's least squares, in mm); it is
///      a needle cross-section if its minor axis is at most m_e — and, beyond the paper, at least
///      half the diameter, the run at least `min_run_width_fraction` of the diameter wide and
///      fitted to `ellipse_max_rms_mm` (speckled tissue makes short, jagged runs that an
///      unconstrained ellipse fits with any minor axis);
///   5. votes: a foreground pixel votes "needle" if it lies within `vote_tolerance_mm` of a
///      needle ellipse.
/// Beyond the paper, the sections are both the X B-scans (fixed j) and the Y sections across
/// them (fixed i), so that a needle at any lateral angle crosses one family at 45° or more.

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/core.hpp>

#include "common/detection/needle_detector.h"
#include "common/volume/volume.h"

namespace octcal::detection {

/// What the ellipse step fitted and found, per section and then for the volume.
struct EllipseTally {
  int fitted = 0;
  int needle = 0;
  double sq_residual_sum = 0.0;
  int residual_count = 0;
  std::vector<NeedleDetection::Ellipse> list;
  void Add(const EllipseTally& other) {
    fitted += other.fitted;
    needle += other.needle;
    sq_residual_sum += other.sq_residual_sum;
    residual_count += other.residual_count;
    list.insert(list.end(), other.list.begin(), other.list.end());
  }
};

/// Distance (mm, approximate) from point q to the ellipse `e` (mm units).
double DistanceToEllipse(const cv::RotatedRect& e, double x, double z);

/// The vote test of one needle ellipse, prepared once for the many pixels it is tried on:
/// DistanceToEllipse(e, x, z) ≤ tol ⇔ |ρ − 1| ≤ t with t = tol / min(a, b) ⇔ ρ² within
/// [(1 − t)², (1 + t)²] — no square root, no trigonometry per pixel — and nothing outside the
/// bounding box of the ellipse grown by (1 + t) can pass, so most pixels cost two comparisons.
struct VoteEllipse {
  double cx, cz, cos_a, sin_a, inv_a2, inv_b2, rho2_min, rho2_max;
  double half_x, half_z;  ///< Bounding box of the grown ellipse.
  VoteEllipse(const cv::RotatedRect& e, double tol) {
    const double angle = e.angle * CV_PI / 180.0;
    const double a = 0.5 * e.size.width, b = 0.5 * e.size.height;
    const double t = tol / std::min(a, b);
    cx = e.center.x;
    cz = e.center.y;
    cos_a = std::cos(angle);
    sin_a = std::sin(angle);
    inv_a2 = 1.0 / (a * a);
    inv_b2 = 1.0 / (b * b);
    rho2_min = t < 1.0 ? (1.0 - t) * (1.0 - t) : 0.0;
    rho2_max = (1.0 + t) * (1.0 + t);
    const double ga = a * (1.0 + t), gb = b * (1.0 + t);
    half_x = std::sqrt(ga * ga * cos_a * cos_a + gb * gb * sin_a * sin_a);
    half_z = std::sqrt(ga * ga * sin_a * sin_a + gb * gb * cos_a * cos_a);
  }
  bool Votes(double x, double z) const {
    const double dx = x - cx, dz = z - cz;
    if (std::abs(dx) > half_x || std::abs(dz) > half_z) return false;
    const double u = cos_a * dx + sin_a * dz, w = -sin_a * dx + cos_a * dz;
    const double rho2 = u * u * inv_a2 + w * w * inv_b2;
    return rho2 >= rho2_min && rho2 <= rho2_max;
  }
};

/// m_e: the largest minor axis of a needle ellipse.
double MaxNeedleMinorMm(const NeedleDetectorOptions& o);

/// Whether a run of A-scans [begin, end) is too wide for any ellipse the needle test accepts to
/// fit it, so that the fit (two least-squares solves over the run's points: most of the contour
/// step on the long tissue runs) can be skipped without changing any result. An accepted ellipse has
/// semi-axes p ≤ q ≤ A = R·m_e / 2 (R = ellipse_max_axis_ratio) with q / p ≤ R, so the test's
/// distance D = |ρ − 1|·p of a point at distance r from its centre, ρ ≥ r / q, is at least
/// (r − A) / R. The run's points lie one per A-scan at lateral positions x_n, so for any centre c
/// Σ D² ≥ Σ max(0, |x_n − c| − A)² / R², a convex function of c, symmetric about the run's middle
/// and smallest there: if even that exceeds N·rms_max², the RMS test must fail.
bool CannotBeNeedleSection(int begin, int end, double pitch_mm, const NeedleDetectorOptions& o);

/// Steps 3–4 along one line of A-scans: `top[n]` is the first foreground depth sample of the
/// n-th A-scan (−1: none), `pitch_mm` the lateral spacing. Returns the needle ellipses, in mm
/// of (lateral position along the line, depth).
std::vector<cv::RotatedRect> NeedleEllipses(const std::vector<int>& top, double pitch_mm, double dz_mm,
                                            const NeedleDetectorOptions& o, int slice, EllipseTally* tally);

/// The needle ellipses of every section, prepared for the vote test: x[j] in the X B-scan j
/// (lateral = x), y[i] in the Y section i (lateral = y).
struct SectionEllipses {
  std::vector<std::vector<VoteEllipse>> x, y;
  /// Step 5: whether the pixel (i, j, k) lies on a needle ellipse of either family.
  bool Votes(const VolumeGeometry& g, int i, int j, int k) const {
    for (const VoteEllipse& e : x[static_cast<std::size_t>(j)]) {
      if (e.Votes(i * g.dx_mm, k * g.dz_mm)) return true;
    }
    for (const VoteEllipse& e : y[static_cast<std::size_t>(i)]) {
      if (e.Votes(j * g.dy_mm, k * g.dz_mm)) return true;
    }
    return false;
  }
};

/// Steps 3–4 from the first foreground sample of every A-scan (top[j·Nx + i], −1: none). Beyond
/// the paper, the ellipses are sought both in the X B-scans (fixed j) and across them (fixed i),
/// so that a needle at any lateral angle crosses one family of sections at 45° or more.
SectionEllipses FindNeedleEllipses(const std::vector<int>& top, const VolumeGeometry& g, const NeedleDetectorOptions& o,
                                   EllipseTally* tally);

}  // namespace octcal::detection
