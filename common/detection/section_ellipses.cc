#include "common/detection/section_ellipses.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include <opencv2/core.hpp>

#include "common/detection/ellipse_fit.h"
#include "common/parallel/parallel_for.h"

namespace octcal::detection {

// Distance (mm, approximate) from point q to the ellipse `e` (mm units).
double DistanceToEllipse(const cv::RotatedRect& e, double x, double z) {
  const double angle = e.angle * CV_PI / 180.0;
  const double dx = x - e.center.x, dz = z - e.center.y;
  const double u = std::cos(angle) * dx + std::sin(angle) * dz;
  const double w = -std::sin(angle) * dx + std::cos(angle) * dz;
  const double a = 0.5 * e.size.width, b = 0.5 * e.size.height;
  const double rho = std::sqrt((u / a) * (u / a) + (w / b) * (w / b));
  return std::abs(rho - 1.0) * std::min(a, b);
}

// m_e: the largest minor axis of a needle ellipse.
double MaxNeedleMinorMm(const NeedleDetectorOptions& o) {
  return o.ellipse_max_minor_mm > 0.0 ? o.ellipse_max_minor_mm : 1.25 * o.needle_diameter_mm;
}

// Whether a run of A-scans [begin, end) is too wide for any ellipse the needle test accepts to
// fit it, so that the fit (two least-squares solves over the run's points: most of the contour
// step on the long tissue runs) can be skipped without changing any result. An accepted ellipse has
// semi-axes p ≤ q ≤ A = R·m_e / 2 (R = ellipse_max_axis_ratio) with q / p ≤ R, so the test's
// distance D = |ρ − 1|·p of a point at distance r from its centre, ρ ≥ r / q, is at least
// (r − A) / R. The run's points lie one per A-scan at lateral positions x_n, so for any centre c
// Σ D² ≥ Σ max(0, |x_n − c| − A)² / R², a convex function of c, symmetric about the run's middle
// and smallest there: if even that exceeds N·rms_max², the RMS test must fail.
bool CannotBeNeedleSection(int begin, int end, double pitch_mm, const NeedleDetectorOptions& o) {
  const double m_e = MaxNeedleMinorMm(o);
  const double ratio = o.ellipse_max_axis_ratio, reach = 0.5 * ratio * m_e;
  const double middle = 0.5 * (begin + end - 1) * pitch_mm;
  if (0.5 * (end - 1 - begin) * pitch_mm <= reach) return false;
  double sum_sq = 0.0;
  for (int a = begin; a < end; ++a) {
    const double beyond = std::abs(a * pitch_mm - middle) - reach;
    if (beyond > 0.0) sum_sq += beyond * beyond;
  }
  return sum_sq > ratio * ratio * (end - begin) * o.ellipse_max_rms_mm * o.ellipse_max_rms_mm;
}

// Steps 3–4 along one line of A-scans: `top[n]` is the first foreground depth sample of the
// n-th A-scan (−1: none), `pitch_mm` the lateral spacing. Returns the needle ellipses, in mm
// of (lateral position along the line, depth).
std::vector<cv::RotatedRect> NeedleEllipses(const std::vector<int>& top, double pitch_mm, double dz_mm,
                                            const NeedleDetectorOptions& o, int slice, EllipseTally* tally) {
  std::vector<cv::RotatedRect> out;
  const double max_jump_mm = std::max(o.contour_max_jump_mm, 2.0 * pitch_mm);
  const double m_e = MaxNeedleMinorMm(o);
  const int n = static_cast<int>(top.size());
  auto fit_run = [&](int begin, int end) {  // A-scans [begin, end)
    if (end - begin < o.min_run_points) return;
    if ((end - begin) * pitch_mm < o.min_run_width_fraction * o.needle_diameter_mm) return;
    if (CannotBeNeedleSection(begin, end, pitch_mm, o)) return;
    std::vector<cv::Point2f> points;
    for (int a = begin; a < end; ++a) {
      points.emplace_back(static_cast<float>(a * pitch_mm),
                          static_cast<float>(top[static_cast<std::size_t>(a)] * dz_mm));
    }
    const std::optional<cv::RotatedRect> fitted = FitEllipse(points);
    ++tally->fitted;
    if (!fitted) return;
    const cv::RotatedRect& e = *fitted;
    const double minor = std::min(e.size.width, e.size.height);
    const double major = std::max(e.size.width, e.size.height);
    if (!std::isfinite(minor) || !std::isfinite(major)) return;
    if (minor > m_e || minor < 0.5 * o.needle_diameter_mm || major > o.ellipse_max_axis_ratio * minor) return;
    double sum_sq = 0.0;
    for (const cv::Point2f& p : points) sum_sq += std::pow(DistanceToEllipse(e, p.x, p.y), 2);
    if (std::sqrt(sum_sq / static_cast<double>(points.size())) > o.ellipse_max_rms_mm) return;
    out.push_back(e);
    ++tally->needle;
    tally->sq_residual_sum += sum_sq;
    tally->residual_count += static_cast<int>(points.size());
    tally->list.push_back({slice, e.center.x, e.center.y, e.size.width, e.size.height, e.angle});
  };
  int run_start = -1;
  for (int a = 0; a <= n; ++a) {
    const bool has = a < n && top[static_cast<std::size_t>(a)] >= 0;
    const bool continues =
        has && run_start >= 0 &&
        std::abs(top[static_cast<std::size_t>(a)] - top[static_cast<std::size_t>(a - 1)]) * dz_mm <= max_jump_mm;
    if (run_start >= 0 && !continues) {
      fit_run(run_start, a);
      run_start = -1;
    }
    if (has && run_start < 0) run_start = a;
  }
  return out;
}

// Steps 3–4 from the first foreground sample of every A-scan (top[j·Nx + i], −1: none). Beyond
// the paper, the ellipses are sought both in the X B-scans (fixed j) and across them (fixed i),
// so that a needle at any lateral angle crosses one family of sections at 45° or more.
SectionEllipses FindNeedleEllipses(const std::vector<int>& top, const VolumeGeometry& g, const NeedleDetectorOptions& o,
                                   EllipseTally* tally) {
  SectionEllipses out;
  out.x.resize(static_cast<std::size_t>(g.ny));
  out.y.resize(static_cast<std::size_t>(g.nx));
  // Sections 0 … Ny − 1 are the B-scans, Ny … Ny + Nx − 1 the Y sections; each has its own
  // tally, added up in that order whatever the threads.
  const auto nx = static_cast<std::size_t>(g.nx), ny = static_cast<std::size_t>(g.ny);
  std::vector<EllipseTally> tallies(nx + ny);
  ParallelFor(g.ny + g.nx, o.threads, [&](int section) {
    std::vector<int> line;
    std::vector<cv::RotatedRect> found;
    std::vector<VoteEllipse>* to;
    if (section < g.ny) {
      const auto j = static_cast<std::size_t>(section);
      line.assign(top.begin() + static_cast<std::ptrdiff_t>(j * nx),
                  top.begin() + static_cast<std::ptrdiff_t>((j + 1) * nx));
      found = NeedleEllipses(line, g.dx_mm, g.dz_mm, o, section, &tallies[j]);
      to = &out.x[j];
    } else {
      const auto i = static_cast<std::size_t>(section - g.ny);
      for (std::size_t j = 0; j < ny; ++j) line.push_back(top[j * nx + i]);
      found = NeedleEllipses(line, g.dy_mm, g.dz_mm, o, -1 - static_cast<int>(i), &tallies[ny + i]);
      to = &out.y[i];
    }
    for (const cv::RotatedRect& e : found) to->emplace_back(e, o.vote_tolerance_mm);
  });
  for (const EllipseTally& t : tallies) tally->Add(t);
  return out;
}

}  // namespace octcal::detection
