#include "common/distortion/slide_calibration.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include <ceres/ceres.h>
#include <Eigen/QR>
#include "common/volume/surface_peak.h"

namespace octcal {
namespace {

double Percentile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  const std::size_t n = static_cast<std::size_t>(q * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<long>(n), values.end());
  return values[n];
}

double AutoThreshold(const Volume& volume) {
  std::vector<double> sample;
  const std::size_t stride = std::max<std::size_t>(1, volume.voxel_count() / 200000);
  for (std::size_t n = 0; n < volume.voxel_count(); n += stride) {
    sample.push_back(volume.ValueAtOffset(n));
  }
  return 0.5 * (Percentile(sample, 0.5) + Percentile(sample, 0.9999));
}

// Least-squares plane z = a x + b y + c through points; returns RMS of vertical residuals.
double PlaneRms(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 3) return 0.0;
  Eigen::MatrixXd A(static_cast<Eigen::Index>(points.size()), 3);
  Eigen::VectorXd z(static_cast<Eigen::Index>(points.size()));
  for (std::size_t n = 0; n < points.size(); ++n) {
    const auto r = static_cast<Eigen::Index>(n);
    A(r, 0) = points[n].x();
    A(r, 1) = points[n].y();
    A(r, 2) = 1.0;
    z(r) = points[n].z();
  }
  const Eigen::Vector3d abc = A.colPivHouseholderQr().solve(z);
  return std::sqrt((A * abc - z).squaredNorm() / static_cast<double>(points.size()));
}

// Kåsa circle fit of (u, w) points: u² + w² + D u + E w + F = 0. Returns the centre (u_c, w_c)
// and the radius.
bool FitCircle(const std::vector<Eigen::Vector2d>& points, Eigen::Vector2d* centre, double* radius) {
  if (points.size() < 5) return false;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::MatrixXd A(static_cast<Eigen::Index>(points.size()), 3);
  Eigen::VectorXd b(static_cast<Eigen::Index>(points.size()));
  for (std::size_t n = 0; n < points.size(); ++n) {
    const Eigen::Vector2d q = points[n] - mean;  // centred for conditioning
    const auto r = static_cast<Eigen::Index>(n);
    A(r, 0) = q.x();
    A(r, 1) = q.y();
    A(r, 2) = 1.0;
    b(r) = -q.squaredNorm();
  }
  const Eigen::Vector3d def = A.colPivHouseholderQr().solve(b);
  const Eigen::Vector2d c(-0.5 * def[0], -0.5 * def[1]);
  const double r2 = c.squaredNorm() - def[2];
  if (!c.allFinite() || !(r2 > 0.0)) return false;
  *centre = mean + c;
  *radius = std::sqrt(r2);
  return true;
}

// The paper's per-B-scan estimate of one mirror's pivot from its circle fit. Seen in raw
// coordinates a level surface at depth w_v has radius of curvature z_pivot + w_v about a
// centre below it at w_c = w_v + radius, so z_pivot = 2·radius − w_c; the lateral pivot is u_c.
bool PivotFromCircle(const std::vector<Eigen::Vector2d>& points, Eigen::Vector2d* pivot) {
  Eigen::Vector2d centre;
  double radius = 0.0;
  if (!FitCircle(points, &centre, &radius)) return false;
  *pivot = Eigen::Vector2d(centre.x(), 2.0 * radius - centre.y());
  return true;
}

// Residual of one surface point: corrected depth minus the volume's plane at (x', y').
struct PlaneResidual {
  explicit PlaneResidual(const Eigen::Vector3d& p) : p_raw(p) {}
  template <typename T>
  bool operator()(const T* fan, const T* plane, T* residual) const {
    const Eigen::Matrix<T, 3, 1> q = CorrectWith(fan, p_raw.cast<T>().eval());
    residual[0] = q.z() - (plane[0] * q.x() + plane[1] * q.y() + plane[2]);
    return true;
  }
  Eigen::Vector3d p_raw;
};

}  // namespace

bool SlideCalibrationOptions::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!(threshold_grey >= 0.0)) {
    why << "threshold_grey = " << threshold_grey << " must be ≥ 0 (0 = automatic)";
  } else if (!(outlier_mad_factor >= 1.0)) {
    why << "outlier_mad_factor = " << outlier_mad_factor << " must be ≥ 1";
  } else if (!(initial_z_mm > 1.0)) {
    why << "initial_z_mm = " << initial_z_mm << " must exceed 1 mm";
  } else if (max_iterations < 1) {
    why << "max_iterations must be ≥ 1";
  } else if (skip_top_samples < 0) {
    why << "skip_top_samples must be ≥ 0";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

std::vector<SurfacePoint> FindSlideSurface(const Volume& volume, int volume_index,
                                           const SlideCalibrationOptions& options) {
  if (volume.type() != VoxelType::kUint8) {
    throw std::invalid_argument("slide calibration needs uint8 (log-compressed) volumes, not " +
                                ToString(volume.type()));
  }
  const VolumeGeometry& g = volume.geometry();
  const double threshold = options.threshold_grey > 0.0 ? options.threshold_grey : AutoThreshold(volume);
  const auto a_scan = [&](int i, int j) { return volume.data<std::uint8_t>() + volume.Offset(i, j, 0); };
  std::vector<SurfacePoint> points;
  points.reserve(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny));
  for (int j = 0; j < g.ny; ++j) {
    for (int i = 0; i < g.nx; ++i) {
      int k = options.skip_top_samples;
      while (k < g.nz && volume.ValueAt(i, j, k) < threshold) ++k;
      if (k >= g.nz) continue;
      const std::optional<double> depth = SurfacePeakDepth(a_scan(i, j), g.nz, k);
      if (!depth) continue;
      points.push_back({volume_index, i, j, g.RawPoint_mm(i, j, *depth)});
    }
  }
  return points;
}

SlideCalibrationSummary CalibrateFromSlides(const std::vector<const Volume*>& volumes,
                                            const SlideCalibrationOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("slide calibration: " + error);
  SlideCalibrationSummary summary;
  if (volumes.empty()) {
    summary.message = "no slide volumes given";
    return summary;
  }
  const VolumeGeometry& g = volumes.front()->geometry();
  for (const Volume* v : volumes) {
    if (!(v->geometry() == g)) {
      summary.message = "slide volumes differ in sizes or spacings";
      return summary;
    }
    if (v->type() != VoxelType::kUint8) {
      summary.message = "slide volumes must be uint8 (log-compressed), not " + ToString(v->type());
      return summary;
    }
  }

  std::vector<SurfacePoint> points;
  for (std::size_t v = 0; v < volumes.size(); ++v) {
    const std::vector<SurfacePoint> found = FindSlideSurface(*volumes[v], static_cast<int>(v), options);
    points.insert(points.end(), found.begin(), found.end());
  }
  return CalibrateFromSlideSurfaces(g, static_cast<int>(volumes.size()), points, options);
}

SlideCalibrationSummary CalibrateFromSlideSurfaces(const VolumeGeometry& g, int volume_count,
                                                   const std::vector<SurfacePoint>& points,
                                                   const SlideCalibrationOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("slide calibration: " + error);
  SlideCalibrationSummary summary;
  if (volume_count < 1) {
    summary.message = "no slide volumes given";
    return summary;
  }
  for (const SurfacePoint& p : points) {
    if (p.volume < 0 || p.volume >= volume_count) {
      summary.message = "a surface point of volume " + std::to_string(p.volume) + ", but the slide volumes are 0 … " +
                        std::to_string(volume_count - 1);
      return summary;
    }
  }
  const std::size_t volumes = static_cast<std::size_t>(volume_count);
  const std::size_t a_scans = volumes * static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny);
  // The fit needs the surface across most of the field to see its curvature.
  if (points.size() < 0.2 * static_cast<double>(a_scans) || points.size() < 50) {
    std::ostringstream why;
    why << "slide surface found in only " << points.size() << " of " << a_scans
        << " A-scans (is this a slide volume? try --threshold)";
    summary.status = SlideCalibrationStatus::kTooFewPoints;
    summary.message = why.str();
    return summary;
  }

  const Eigen::Vector3d extent = g.Extent_mm();
  double fan[4] = {options.x_c_gauge_mm.value_or(0.5 * extent.x()), options.initial_z_mm,
                   options.y_c_gauge_mm.value_or(0.5 * extent.y()), options.initial_z_mm};
  std::vector<Eigen::Vector3d> planes(volumes, Eigen::Vector3d::Zero());
  for (std::size_t v = 0; v < volumes; ++v) {  // start each plane at its mean depth
    double sum = 0.0;
    int n = 0;
    for (const SurfacePoint& p : points) {
      if (p.volume == static_cast<int>(v)) {
        sum += p.p_raw_mm.z();
        ++n;
      }
    }
    planes[v].z() = n > 0 ? sum / n : 0.0;
  }

  std::vector<bool> inlier(points.size(), true);
  ceres::Solver::Summary solver_summary;
  for (int round = 0; round < 2; ++round) {
    ceres::Problem problem;
    for (std::size_t n = 0; n < points.size(); ++n) {
      if (!inlier[n]) continue;
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PlaneResidual, 1, 4, 3>(new PlaneResidual(points[n].p_raw_mm)), nullptr, fan,
          planes[static_cast<std::size_t>(points[n].volume)].data());
    }
    problem.SetManifold(fan, new ceres::SubsetManifold(4, {0, 2}));  // the gauge: x_c, y_c
    problem.SetParameterLowerBound(fan, 1, 2.0);
    problem.SetParameterLowerBound(fan, 3, 2.0);
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_QR;
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.function_tolerance = 1e-14;
    solver_options.parameter_tolerance = 1e-12;
    solver_options.gradient_tolerance = 1e-16;
    ceres::Solve(solver_options, &problem, &solver_summary);
    summary.iterations += static_cast<int>(solver_summary.iterations.size());
    if (!solver_summary.IsSolutionUsable()) {
      summary.status = SlideCalibrationStatus::kFitFailed;
      summary.message = "fit failed: " + solver_summary.message;
      return summary;
    }

    // Residuals of all points under the current fit, then a robust outlier cut.
    const FanModel model{fan[0], fan[1], fan[2], fan[3]};
    std::vector<double> residuals(points.size());
    std::vector<double> inlier_abs;
    for (std::size_t n = 0; n < points.size(); ++n) {
      const Eigen::Vector3d q = model.Correct(points[n].p_raw_mm);
      const Eigen::Vector3d& pl = planes[static_cast<std::size_t>(points[n].volume)];
      residuals[n] = q.z() - (pl.x() * q.x() + pl.y() * q.y() + pl.z());
      if (inlier[n]) inlier_abs.push_back(std::abs(residuals[n]));
    }
    if (round == 0) {
      const double sigma = 1.4826 * Percentile(inlier_abs, 0.5);
      const double cut = std::max(options.outlier_mad_factor * sigma, 1e-7);
      for (std::size_t n = 0; n < points.size(); ++n) inlier[n] = std::abs(residuals[n]) <= cut;
    }
  }

  summary.model = FanModel{fan[0], fan[1], fan[2], fan[3]};
  summary.planes = planes;

  // Standard errors of z_xc, z_yc from the Gauss–Newton covariance scaled by the residual
  // variance (assumes independent, equal-variance depth errors).
  {
    ceres::Problem problem;
    int used = 0;
    for (std::size_t n = 0; n < points.size(); ++n) {
      if (!inlier[n]) continue;
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PlaneResidual, 1, 4, 3>(new PlaneResidual(points[n].p_raw_mm)), nullptr, fan,
          planes[static_cast<std::size_t>(points[n].volume)].data());
      ++used;
    }
    problem.SetManifold(fan, new ceres::SubsetManifold(4, {0, 2}));
    double cost = 0.0;
    problem.Evaluate(ceres::Problem::EvaluateOptions(), &cost, nullptr, nullptr, nullptr);
    const int dof = used - 2 - 3 * static_cast<int>(volumes);
    const double variance = dof > 0 ? 2.0 * cost / dof : 0.0;
    ceres::Covariance::Options cov_options;
    cov_options.algorithm_type = ceres::DENSE_SVD;
    cov_options.null_space_rank = -1;
    ceres::Covariance covariance(cov_options);
    std::vector<std::pair<const double*, const double*>> blocks{{fan, fan}};
    if (covariance.Compute(blocks, &problem)) {
      double c[16];
      covariance.GetCovarianceBlock(fan, fan, c);
      summary.z_xc_stderr_mm = std::sqrt(std::max(0.0, c[5] * variance));
      summary.z_yc_stderr_mm = std::sqrt(std::max(0.0, c[15] * variance));
    }
  }

  // Flatness before and after, per volume, pooled as RMS.
  double sum_before = 0.0, sum_after = 0.0;
  int used = 0;
  for (std::size_t v = 0; v < volumes; ++v) {
    std::vector<Eigen::Vector3d> raw, corrected;
    for (std::size_t n = 0; n < points.size(); ++n) {
      if (!inlier[n] || points[n].volume != static_cast<int>(v)) continue;
      raw.push_back(points[n].p_raw_mm);
      corrected.push_back(summary.model.Correct(points[n].p_raw_mm));
    }
    const double before = PlaneRms(raw), after = PlaneRms(corrected);
    sum_before += before * before * static_cast<double>(raw.size());
    sum_after += after * after * static_cast<double>(raw.size());
    used += static_cast<int>(raw.size());
  }
  summary.points_used = used;
  summary.points_rejected = static_cast<int>(a_scans) - used;
  summary.flatness_rms_before_mm = std::sqrt(sum_before / std::max(1, used));
  summary.flatness_rms_after_mm = std::sqrt(sum_after / std::max(1, used));
  // A slide is one flat surface: most located points fit it, to within a few depth samples.
  const double flatness_limit_mm = std::max(4.0 * g.dz_mm, 0.01);
  if (used < static_cast<int>(0.5 * static_cast<double>(points.size())) ||
      summary.flatness_rms_after_mm > flatness_limit_mm) {
    std::ostringstream why;
    why << "no flat surface: " << used << " of " << points.size() << " located points fit one plane, with "
        << 1000.0 * summary.flatness_rms_after_mm << " µm RMS (limit " << 1000.0 * flatness_limit_mm
        << " µm); is this a slide volume?";
    summary.status = SlideCalibrationStatus::kNotFlat;
    summary.message = why.str();
    return summary;
  }

  // The paper's recipe: circle centres per B-scan along X and along Y, averaged.
  Eigen::Vector2d x_sum = Eigen::Vector2d::Zero(), y_sum = Eigen::Vector2d::Zero();
  int x_count = 0, y_count = 0;
  for (std::size_t v = 0; v < volumes; ++v) {
    std::vector<std::vector<Eigen::Vector2d>> by_j(static_cast<std::size_t>(g.ny)),
        by_i(static_cast<std::size_t>(g.nx));
    for (std::size_t n = 0; n < points.size(); ++n) {
      if (!inlier[n] || points[n].volume != static_cast<int>(v)) continue;
      const Eigen::Vector3d& p = points[n].p_raw_mm;
      by_j[static_cast<std::size_t>(points[n].j)].push_back({p.x(), p.z()});
      by_i[static_cast<std::size_t>(points[n].i)].push_back({p.y(), p.z()});
    }
    Eigen::Vector2d c;
    for (const auto& scan : by_j) {
      if (PivotFromCircle(scan, &c)) {
        x_sum += c;
        ++x_count;
      }
    }
    for (const auto& scan : by_i) {
      if (PivotFromCircle(scan, &c)) {
        y_sum += c;
        ++y_count;
      }
    }
  }
  if (x_count > 0 && y_count > 0) {
    summary.paper_recipe = FanModel{x_sum.x() / x_count, x_sum.y() / x_count, y_sum.x() / y_count, y_sum.y() / y_count};
  }

  std::ostringstream report;
  report << "z_xc = " << summary.model.z_xc << " ± " << summary.z_xc_stderr_mm << " mm, z_yc = " << summary.model.z_yc
         << " ± " << summary.z_yc_stderr_mm << " mm; flatness " << 1000.0 * summary.flatness_rms_before_mm << " → "
         << 1000.0 * summary.flatness_rms_after_mm << " µm RMS over " << used << " points";
  summary.message = report.str();
  summary.status = SlideCalibrationStatus::kOk;
  return summary;
}

}  // namespace octcal
