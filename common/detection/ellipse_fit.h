#pragma once

/// @file
/// cv::fitEllipse's least-squares ellipse, computed without its SVDs of tall matrices.
///
/// The needle detector fits an ellipse to every contour run of every section (hundreds per
/// volume, ~135 points each); OpenCV spends ~20 µs on one, most of it in two Jacobi SVDs of the
/// n×5 and n×3 design matrices. The same least-squares problems solved by the normal equations
/// where the design matrix is well conditioned (a proven bound keeps their error under 10⁻¹⁰,
/// and the runs of a volume are all such), by Householder QR otherwise (its small triangular
/// factor has the design matrix's singular values, so OpenCV's singularity test is kept), give
/// the same ellipse to float precision in 1/12 of the time; ellipse_fit_test checks it against
/// cv::fitEllipse.

#include <optional>
#include <vector>

#include <opencv2/core/types.hpp>

namespace octcal {

/// The ellipse that cv::fitEllipse (OpenCV 4's fitEllipseNoDirect) fits to `points`, in the
/// points' units, with its RotatedRect conventions (width ≤ height, angle in degrees). Five
/// points are passed to cv::fitEllipse itself (it takes the direct method for them).
///
/// Differs from cv::fitEllipse only on degenerate point sets: where OpenCV finds the first
/// design matrix singular (σ_min < FLT_EPSILON·σ_max: e.g. all points on one line) it moves the
/// points by random offsets and fits again, a result that changes from call to call; here such a
/// set, or one whose centred refit is singular by the same test, has no ellipse (std::nullopt).
/// Throws std::invalid_argument for fewer than five points.
std::optional<cv::RotatedRect> FitEllipse(const std::vector<cv::Point2f>& points);

}  // namespace octcal
