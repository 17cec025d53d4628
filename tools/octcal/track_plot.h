#pragma once

/// @file
/// The figure of `octcal track --plot`: above, every scored frame's prequential error (µm; gated
/// outliers hollow, steps marked) with the predicted error of the current calibration and the
/// alarm threshold, alarm periods shaded; below, the drift of the calibration at the working
/// point since the start (µm per robot axis), against the recording's time in hours.

#include <string>
#include <vector>

#include <Eigen/Core>

namespace octcal::cli {

struct TrackPlotPoint {
  double time_h = 0.0;
  double error_mm = 0.0;  ///< NaN: not scored.
  bool outlier = false;
  bool step = false;
  bool started = false;  ///< A calibration existed (predicted error and drift are set).
  double predicted_error_mm = 0.0;
  Eigen::Vector3d drift_mm = Eigen::Vector3d::Zero();
  bool alarm = false;
};

/// Draws with OpenCV and writes a PNG. Throws std::runtime_error if it cannot be written.
void WriteTrackPlot(const std::vector<TrackPlotPoint>& points, double threshold_mm, const std::string& file);

}  // namespace octcal::cli
