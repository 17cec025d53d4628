#include "common/detection/ball_locator.h"

#include <cmath>
#include <memory>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <ceres/ceres.h>
#include <pcl/console/print.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/ransac.h>
#include <pcl/sample_consensus/sac_model_sphere.h>
#include <Eigen/Eigenvalues>

#include "common/detection/needle_geometry.h"

namespace octcal::detection {
namespace {

// Least-squares sphere |p − c| = r.
struct SphereResidual {
  explicit SphereResidual(const Eigen::Vector3d& point) : p(point) {}
  template <typename T>
  bool operator()(const T* centre, const T* radius, T* residual) const {
    const T dx = T(p.x()) - centre[0], dy = T(p.y()) - centre[1], dz = T(p.z()) - centre[2];
    residual[0] = ceres::sqrt(dx * dx + dy * dy + dz * dz) - radius[0];
    return true;
  }
  Eigen::Vector3d p;
};

// RANSAC sphere with the radius prior (PCL's sphere model). Returns false if no sphere has
// enough inliers or the sphere is not under its cap (the ball is seen from above).
bool RansacSphere(const std::vector<Eigen::Vector3d>& points, const NeedleDetectorOptions& o, Eigen::Vector3d* centre,
                  double* radius, std::vector<int>* inliers) {
  // No sphere is a status (reported by the caller), not a console message from PCL.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : points) {
    cloud->push_back(pcl::PointXYZ(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z())));
  }
  // PCL's RANSAC over its sphere model, called as pcl::SACSegmentation does (without
  // libpcl_segmentation, see the includes).
  auto model = std::make_shared<pcl::SampleConsensusModelSphere<pcl::PointXYZ>>(cloud);
  model->setRadiusLimits(o.ball_radius_mm - o.ball_radius_tolerance_mm, o.ball_radius_mm + o.ball_radius_tolerance_mm);
  pcl::RandomSampleConsensus<pcl::PointXYZ> ransac(model, o.ransac_distance_mm);
  ransac.setMaxIterations(5000);
  ransac.setProbability(0.999);
  if (!ransac.computeModel()) return false;
  pcl::PointIndices found;
  ransac.getInliers(found.indices);
  Eigen::VectorXf coefficients;
  ransac.getModelCoefficients(coefficients);
  // PCL's own least-squares refinement of the sphere, and the inliers selected again by it:
  // the paper's method. octcal's refines the cap's inliers itself (LocateBall).
  if (o.method == TipMethod::kPaper) {
    Eigen::VectorXf refined;
    model->optimizeModelCoefficients(found.indices, coefficients, refined);
    coefficients = refined;
    model->selectWithinDistance(coefficients, o.ransac_distance_mm, found.indices);
  }
  if (coefficients.size() < 4 || found.indices.size() < 30) return false;
  *centre = Eigen::Vector3d(coefficients[0], coefficients[1], coefficients[2]);
  *radius = coefficients[3];
  *inliers = found.indices;
  // A ball shows a cap: its inliers cover a disc seen from above (4σ across ≥ the radius),
  // where a sphere matched to a patch of the needle's cylinder covers only a strip.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int n : found.indices) mean += points[static_cast<std::size_t>(n)];
  mean /= static_cast<double>(found.indices.size());
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (int n : found.indices) {
    const Eigen::Vector2d d = (points[static_cast<std::size_t>(n)] - mean).head<2>();
    scatter += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter / static_cast<double>(found.indices.size()));
  const double narrow_extent = 4.0 * std::sqrt(std::max(0.0, eig.eigenvalues()[0]));
  return centre->z() > mean.z() &&  // z grows downward: the centre lies below the visible cap
         narrow_extent >= o.ball_radius_mm;
}

}  // namespace

void LocateBall(const Volume& volume, const Segmentation& seg, int needle, const NeedleDetectorOptions& o,
                const std::optional<FanModel>& fan, NeedleDetection* r) {
  const VolumeGeometry& g = volume.geometry();
  // The ball may be its own cluster beside the needle's: try every cluster that holds votes
  // (tissue holds none) and keep the sphere with most inliers.
  std::vector<Eigen::Vector3d> points;
  Eigen::Vector3d centre;
  double radius = 0.0;
  std::vector<int> inliers;
  for (std::size_t c = 0; c < seg.cluster_votes.size(); ++c) {
    if (static_cast<int>(c) != needle && seg.cluster_votes[c] < std::max(1, o.min_needle_votes / 3)) continue;
    std::vector<Eigen::Vector3d> candidate;
    if (o.method == TipMethod::kPaper) {
      // The paper: the cluster's voxel-grid points (raw), the centre corrected afterwards.
      for (std::size_t n = 0; n < seg.grid.size(); ++n) {
        if (seg.grid_cluster[n] != static_cast<int>(c)) continue;
        const GridPoint& q = seg.grid[n];
        candidate.emplace_back(q.x, q.y, q.z);
      }
    } else {
      // octcal: the sub-sample top surface, corrected, then a least-squares refinement.
      for (const SurfaceSample& s : NeedleSurface(volume, seg, static_cast<int>(c), fan)) candidate.push_back(s.p);
    }
    Eigen::Vector3d candidate_centre;
    double candidate_radius = 0.0;
    std::vector<int> candidate_inliers;
    if (RansacSphere(candidate, o, &candidate_centre, &candidate_radius, &candidate_inliers) &&
        candidate_inliers.size() > inliers.size()) {
      points = std::move(candidate);
      centre = candidate_centre;
      radius = candidate_radius;
      inliers = std::move(candidate_inliers);
    }
  }
  // Coverage: a ball's cap (within 45° of the beam) fills the A-scans under it; a sphere
  // matched to some curved patch of the needle leaves most of them empty.
  if (!inliers.empty()) {
    const double a = radius * std::sin(3.14159265358979323846 / 4.0);
    std::set<std::pair<int, int>> covered;
    for (int n : inliers) {
      const Eigen::Vector3d& p = points[static_cast<std::size_t>(n)];
      if ((p - centre).head<2>().norm() < a) {
        covered.insert(
            {static_cast<int>(std::lround(p.x() / g.dx_mm)), static_cast<int>(std::lround(p.y() / g.dy_mm))});
      }
    }
    const double disc_a_scans = 3.14159265358979323846 * a * a / (g.dx_mm * g.dy_mm);
    if (static_cast<double>(covered.size()) < o.ball_min_cap_coverage * disc_a_scans) inliers.clear();
  }
  if (inliers.empty()) {
    r->status = DetectionStatus::kNoBall;
    r->message = "RANSAC found no sphere of radius " + std::to_string(o.ball_radius_mm) + " ± " +
                 std::to_string(o.ball_radius_tolerance_mm) + " mm under a visible cap";
    return;
  }
  r->ball_inlier_ratio = static_cast<double>(inliers.size()) / static_cast<double>(points.size());
  if (o.method == TipMethod::kPaper) {
    r->tip_raw_mm = centre;
    r->tip_mm = fan ? fan->Correct(centre) : centre;
    r->ball_radius_mm = radius;
  } else {
    // Only the cap facing the beam: on steep flanks the beam's width smears the surface
    // outwards and downwards (by several µm at 60°), which would bias the centre down.
    const double min_cos = std::cos(o.ball_cap_max_angle_deg * 3.14159265358979323846 / 180.0);
    std::vector<int> cap;
    for (int n : inliers) {
      if ((centre.z() - points[static_cast<std::size_t>(n)].z()) / radius >= min_cos) cap.push_back(n);
    }
    if (cap.size() < 30) cap = inliers;
    inliers = cap;
    double c[3] = {centre.x(), centre.y(), centre.z()};
    ceres::Problem problem;
    for (int n : inliers) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<SphereResidual, 1, 3, 1>(
                                   new SphereResidual(points[static_cast<std::size_t>(n)])),
                               new ceres::HuberLoss(0.5 * o.ransac_distance_mm), c, &radius);
    }
    ceres::Solver::Options options;
    options.linear_solver_type = ceres::DENSE_QR;
    ceres::Solver::Summary summary;
    ceres::Solve(options, &problem, &summary);
    r->tip_mm = Eigen::Vector3d(c[0], c[1], c[2]);
    r->tip_raw_mm = fan ? fan->Distort(r->tip_mm) : r->tip_mm;
    r->ball_radius_mm = radius;
    double sum = 0.0;
    for (int n : inliers) sum += std::pow((points[static_cast<std::size_t>(n)] - r->tip_mm).norm() - radius, 2);
    r->ball_rms_residual_mm = std::sqrt(sum / static_cast<double>(inliers.size()));
  }
  r->edge_distance_mm = EdgeDistance(g, r->tip_raw_mm);
  r->status = DetectionStatus::kOk;
}

}  // namespace octcal::detection
