#include "tools/octcal/track_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace octcal::cli {
namespace {

// One panel: data coordinates (x in hours, y in µm) to pixels, with axes, ticks and labels.
struct Panel {
  cv::Rect area;
  double x0, x1, y0, y1;
  cv::Point At(double x, double y) const {
    const double u = (x - x0) / std::max(1e-12, x1 - x0), v = (y - y0) / std::max(1e-12, y1 - y0);
    return {area.x + static_cast<int>(std::lround(u * area.width)),
            area.y + area.height - static_cast<int>(std::lround(std::clamp(v, -0.02, 1.02) * area.height))};
  }
};

double NiceStep(double range) {
  const double raw = range / 6.0, magnitude = std::pow(10.0, std::floor(std::log10(std::max(raw, 1e-12))));
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * magnitude >= raw) return m * magnitude;
  }
  return 10.0 * magnitude;
}

void Text(cv::Mat& image, const std::string& s, cv::Point p, double size = 0.45) {
  cv::putText(image, s, p, cv::FONT_HERSHEY_SIMPLEX, size, cv::Scalar(30, 30, 30), 1, cv::LINE_AA);
}

void DrawAxes(cv::Mat& image, const Panel& p, const std::string& y_label) {
  cv::rectangle(image, p.area, cv::Scalar(90, 90, 90), 1);
  char buf[32];
  const double xs = NiceStep(p.x1 - p.x0), ys = NiceStep(p.y1 - p.y0);
  for (double x = std::ceil(p.x0 / xs) * xs; x <= p.x1 + 1e-9; x += xs) {
    const cv::Point a = p.At(x, p.y0);
    cv::line(image, a, {a.x, p.area.y}, cv::Scalar(230, 230, 230), 1);
    std::snprintf(buf, sizeof(buf), "%g", x);
    Text(image, buf, {a.x - 8, a.y + 18});
  }
  for (double y = std::ceil(p.y0 / ys) * ys; y <= p.y1 + 1e-9; y += ys) {
    const cv::Point a = p.At(p.x0, y);
    cv::line(image, a, {p.area.x + p.area.width, a.y}, cv::Scalar(230, 230, 230), 1);
    std::snprintf(buf, sizeof(buf), "%g", y);
    Text(image, buf, {a.x - 48, a.y + 5});
  }
  Text(image, y_label, {p.area.x, p.area.y - 8}, 0.5);
}

}  // namespace

void WriteTrackPlot(const std::vector<TrackPlotPoint>& points, double threshold_mm, const std::string& file) {
  const int width = 1400, height = 900, left = 80, right = 30;
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  double t0 = 0.0, t1 = 1.0, e_max = 1000 * threshold_mm * 3.0, d_min = 0.0, d_max = 0.0;
  if (!points.empty()) t0 = points.front().time_h, t1 = std::max(points.back().time_h, t0 + 1e-3);
  std::vector<double> errors;
  for (const TrackPlotPoint& p : points) {
    if (std::isfinite(p.error_mm)) errors.push_back(1000 * p.error_mm);
    if (p.started) {
      d_min = std::min(d_min, 1000 * p.drift_mm.minCoeff());
      d_max = std::max(d_max, 1000 * p.drift_mm.maxCoeff());
    }
  }
  if (!errors.empty()) {  // the error axis to the 99th percentile: a few wild frames do not flatten the rest
    std::sort(errors.begin(), errors.end());
    e_max = std::max(e_max, 1.1 * errors[static_cast<std::size_t>(0.99 * static_cast<double>(errors.size() - 1))]);
  }
  const Panel top{cv::Rect(left, 40, width - left - right, 470), t0, t1, 0.0, e_max};
  const double pad = std::max(5.0, 0.1 * (d_max - d_min));
  const Panel bottom{cv::Rect(left, 580, width - left - right, 270), t0, t1, d_min - pad, d_max + pad};
  // Alarm periods shaded in both panels.
  for (std::size_t k = 0; k < points.size(); ++k) {
    if (!points[k].alarm) continue;
    const double x_end = k + 1 < points.size() ? points[k + 1].time_h : points[k].time_h;
    for (const Panel* p : {&top, &bottom}) {
      cv::rectangle(image, cv::Point(p->At(points[k].time_h, p->y1).x, p->area.y),
                    cv::Point(p->At(x_end, p->y1).x, p->area.y + p->area.height), cv::Scalar(215, 225, 255),
                    cv::FILLED);
    }
  }
  DrawAxes(image, top,
           "prequential error (um): dots; predicted error of the current calibration: blue; "
           "threshold: red; alarm shaded; steps: green lines");
  DrawAxes(image, bottom, "drift of the calibration at the working point since the start (um): x red, y green, z blue");
  Text(image, "time (h)", {width / 2, height - 12}, 0.5);
  const cv::Point th_a = top.At(t0, 1000 * threshold_mm), th_b = top.At(t1, 1000 * threshold_mm);
  cv::line(image, th_a, th_b, cv::Scalar(40, 40, 220), 1, cv::LINE_AA);
  const cv::Scalar axis_colour[3] = {cv::Scalar(60, 60, 220), cv::Scalar(60, 170, 60), cv::Scalar(220, 90, 40)};
  std::optional<cv::Point> last_pred;
  std::optional<cv::Point> last_drift[3];
  for (const TrackPlotPoint& p : points) {
    if (p.step) {
      for (const Panel* panel : {&top, &bottom}) {
        const int x = panel->At(p.time_h, 0).x;
        cv::line(image, {x, panel->area.y}, {x, panel->area.y + panel->area.height}, cv::Scalar(40, 160, 40), 1);
      }
    }
    if (std::isfinite(p.error_mm)) {
      const cv::Point q = top.At(p.time_h, 1000 * p.error_mm);
      cv::circle(image, q, 2, cv::Scalar(70, 70, 70), p.outlier ? 1 : cv::FILLED, cv::LINE_AA);
    }
    if (!p.started) continue;
    const cv::Point q = top.At(p.time_h, 1000 * p.predicted_error_mm);
    if (last_pred) cv::line(image, *last_pred, q, cv::Scalar(200, 80, 0), 2, cv::LINE_AA);
    last_pred = q;
    for (int a = 0; a < 3; ++a) {
      const cv::Point r = bottom.At(p.time_h, 1000 * p.drift_mm[a]);
      if (last_drift[a]) cv::line(image, *last_drift[a], r, axis_colour[a], 2, cv::LINE_AA);
      last_drift[a] = r;
    }
  }
  if (!cv::imwrite(file, image)) throw std::runtime_error(file + ": cannot write PNG");
}

}  // namespace octcal::cli
