#include "common/detection/ellipse_fit.h"

#include <cfloat>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

namespace octcal {
namespace {

template <int C>
using Vector = Eigen::Matrix<double, C, 1>;

// min ‖M x − b·1‖ over x for the tall rows×C matrix M (overwritten by its QR factors), or
// nullopt when σ_min(M) < FLT_EPSILON·σ_max(M), cv::fitEllipse's test of a singular design
// matrix. With M = QR the C×C factor R has M's singular values. Since σ_max ≤ ‖R‖_F and
// 1 / σ_min ≤ ‖R⁻¹‖_F, a product ‖R‖_F·‖R⁻¹‖_F < 1 / FLT_EPSILON proves the test passed; that
// bound exceeds the condition number by at most a factor C, so R's SVD (three times the cost of
// the rest of the fit) decides only the sets within a factor C of singular.
template <int C>
std::optional<Vector<C>> LeastSquaresByQr(Eigen::Ref<Eigen::MatrixXd> m, double b) {
  using Square = Eigen::Matrix<double, C, C>;
  const Eigen::HouseholderQR<Eigen::Ref<Eigen::MatrixXd>> qr(m);
  const Square r = qr.matrixQR().template topRows<C>().template triangularView<Eigen::Upper>();
  const Square r_inverse = r.template triangularView<Eigen::Upper>().solve(Square::Identity());
  if (!(r.norm() * r_inverse.norm() < 1.0 / FLT_EPSILON)) {
    const Vector<C> sigma = Eigen::JacobiSVD<Square>(r).singularValues();
    if (!(sigma(C - 1) >= FLT_EPSILON * sigma(0))) return std::nullopt;
  }
  return Vector<C>(qr.solve(Eigen::VectorXd::Constant(m.rows(), b)));
}

// min ‖M x − b·1‖ over x for the n×C matrix M whose row i is row(i). First by the normal
// equations MᵀM x = b·Mᵀ1, in one pass and a C×C Cholesky factorisation: their error grows as
// κ(M)² ε, so they are used only when ‖MᵀM‖_F·‖(MᵀM)⁻¹‖_F (≥ κ(M)²) is below 10⁶, where it is
// below 10⁻¹⁰ relative, far under the float result's resolution (the needle's and the tissue's
// runs have κ(M) ≈ 6–40, the singularity test's threshold is 8·10⁶). Otherwise by QR, in
// *buffer, with cv::fitEllipse's singularity test.
template <int C, typename Row>
std::optional<Vector<C>> LeastSquares(int n, double b, const Row& row, std::vector<double>* buffer) {
  using Square = Eigen::Matrix<double, C, C>;
  Square normal = Square::Zero();
  Vector<C> sum = Vector<C>::Zero();
  for (int i = 0; i < n; ++i) {
    const Vector<C> a = row(i);
    normal.noalias() += a * a.transpose();
    sum += a;
  }
  const Eigen::LLT<Square> cholesky(normal);
  if (cholesky.info() == Eigen::Success) {
    const Square inverse = cholesky.solve(Square::Identity());
    if (normal.norm() * inverse.norm() < 1e6) return Vector<C>(cholesky.solve(b * sum));
  }
  buffer->resize(static_cast<std::size_t>(n) * C);
  Eigen::Map<Eigen::MatrixXd> m(buffer->data(), n, C);
  for (int i = 0; i < n; ++i) m.row(i) = row(i).transpose();
  return LeastSquaresByQr<C>(m, b);
}

}  // namespace

// OpenCV 4's fitEllipseNoDirect (D. Weiss), step by step.
//   Normalise: c = mean of the points (in float, as OpenCV: the algebraic fit is not invariant
//   to translation, so the centring is part of the result), s = Σ |x − c_x| + |y − c_y|,
//   (u, v) = (100 / s)·(p − c).
//   1. The conic −A u² − B v² − C uv + D u + E v = 10⁴ in the least-squares sense: (A … E).
//   2. Its centre r, where the gradient vanishes: [2A  C; C  2B] r = [D; E] (solved by SVD, as
//      OpenCV's DECOMP_SVD: the pseudo-inverse when singular).
//   3. With r fixed, A' (u − r_u)² + B' (v − r_v)² + C' (u − r_u)(v − r_v) = 1 in the
//      least-squares sense.
//   4. θ = −½ atan2(C', B' − A'); t = C' / sin(−2θ) (B' − A' when |C'| ≤ 10⁻⁸); the semi-axes
//      are √(2 / |A' + B' ∓ t|) (left as |A' + B' ∓ t| when that is ≤ 10⁻⁸), scaled back by s / 100.
std::optional<cv::RotatedRect> FitEllipse(const std::vector<cv::Point2f>& points) {
  const auto n = static_cast<int>(points.size());
  if (n < 5) throw std::invalid_argument("FitEllipse: an ellipse needs at least 5 points, got " + std::to_string(n));
  if (n == 5) return cv::fitEllipse(points);
  constexpr double kMinEps = 1e-8;

  cv::Point2f c(0.0f, 0.0f);
  for (const cv::Point2f& p : points) c += p;
  c.x /= static_cast<float>(n);
  c.y /= static_cast<float>(n);
  double s = 0.0;
  for (const cv::Point2f& p : points) s += std::fabs(p.x - c.x) + std::fabs(p.y - c.y);
  const double scale = 100.0 / (s > FLT_EPSILON ? s : FLT_EPSILON);

  // The centred, scaled points, and the QR's design matrices, in memory kept per thread (no
  // allocation per fit).
  thread_local std::vector<double> buffer, u, v;
  u.resize(static_cast<std::size_t>(n));
  v.resize(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const cv::Point2f d = points[static_cast<std::size_t>(i)] - c;
    u[static_cast<std::size_t>(i)] = d.x * scale;
    v[static_cast<std::size_t>(i)] = d.y * scale;
  }

  const std::optional<Vector<5>> g = LeastSquares<5>(
      n, 10000.0,
      [&](int i) {
        const double x = u[static_cast<std::size_t>(i)], y = v[static_cast<std::size_t>(i)];
        return Vector<5>(-x * x, -y * y, -x * y, x, y);
      },
      &buffer);
  if (!g) return std::nullopt;

  Eigen::Matrix2d centre_system;
  centre_system << 2.0 * (*g)(0), (*g)(2), (*g)(2), 2.0 * (*g)(1);
  const Eigen::Vector2d r = Eigen::JacobiSVD<Eigen::Matrix2d>(centre_system, Eigen::ComputeFullU | Eigen::ComputeFullV)
                                .solve(Eigen::Vector2d((*g)(3), (*g)(4)));

  const std::optional<Vector<3>> h = LeastSquares<3>(
      n, 1.0,
      [&](int i) {
        const double x = u[static_cast<std::size_t>(i)] - r(0), y = v[static_cast<std::size_t>(i)] - r(1);
        return Vector<3>(x * x, y * y, x * y);
      },
      &buffer);
  if (!h) return std::nullopt;

  const double a = (*h)(0), b = (*h)(1), cross = (*h)(2);
  const double theta = -0.5 * std::atan2(cross, b - a);
  const double t = std::fabs(cross) > kMinEps ? cross / std::sin(-2.0 * theta) : b - a;
  double semi_1 = std::fabs(a + b - t), semi_2 = std::fabs(a + b + t);
  if (semi_1 > kMinEps) semi_1 = std::sqrt(2.0 / semi_1);
  if (semi_2 > kMinEps) semi_2 = std::sqrt(2.0 / semi_2);

  cv::RotatedRect box;
  box.center.x = static_cast<float>(r(0) / scale) + c.x;
  box.center.y = static_cast<float>(r(1) / scale) + c.y;
  box.size.width = static_cast<float>(semi_1 * 2.0 / scale);
  box.size.height = static_cast<float>(semi_2 * 2.0 / scale);
  box.angle = 0.0f;  // OpenCV's, for the axis-aligned case that keeps width ≤ height
  if (box.size.width > box.size.height) {
    std::swap(box.size.width, box.size.height);
    box.angle = static_cast<float>(90.0 + theta * 180.0 / CV_PI);
  }
  if (box.angle < -180.0f) box.angle += 360.0f;
  if (box.angle > 360.0f) box.angle -= 360.0f;
  return box;
}

}  // namespace octcal
