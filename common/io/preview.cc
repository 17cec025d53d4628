#include "common/io/preview.h"

#include <algorithm>
#include <stdexcept>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace octcal {
namespace {

void Write(const std::filesystem::path& file, const cv::Mat& image) {
  if (!cv::imwrite(file.string(), image)) {
    throw std::runtime_error(file.string() + ": cannot write PNG");
  }
}

cv::Mat ToSquarePixels(const cv::Mat& image, double row_mm, double col_mm) {
  const double pixel = std::min(row_mm, col_mm);
  const cv::Size size(std::max(1, static_cast<int>(image.cols * col_mm / pixel + 0.5)),
                      std::max(1, static_cast<int>(image.rows * row_mm / pixel + 0.5)));
  cv::Mat out;
  cv::resize(image, out, size, 0, 0, cv::INTER_AREA);
  return out;
}

}  // namespace

cv::Mat BScanImage(const Volume& volume, int j) {
  const VolumeGeometry& g = volume.geometry();
  cv::Mat b = volume.BScan(j).t();  // rows: depth, cols: X
  return ToSquarePixels(b, g.dz_mm, g.dx_mm);
}

cv::Mat EnFaceImage(const Volume& volume) {
  const VolumeGeometry& g = volume.geometry();
  cv::Mat enface(g.ny, g.nx, CV_8U);
  for (int j = 0; j < g.ny; ++j) {
    cv::Mat b = volume.BScan(j);
    cv::Mat column;
    cv::reduce(b, column, 1, cv::REDUCE_MAX);  // Nx × 1
    cv::Mat row = column.t();
    row.copyTo(enface.row(j));
  }
  return ToSquarePixels(enface, g.dy_mm, g.dx_mm);
}

void WritePreview(const Volume& volume, const std::filesystem::path& prefix) {
  const int ny = volume.geometry().ny;
  const std::string p = prefix.string();
  Write(p + "_bscan_first.png", BScanImage(volume, 0));
  Write(p + "_bscan_middle.png", BScanImage(volume, ny / 2));
  Write(p + "_bscan_last.png", BScanImage(volume, ny - 1));
  Write(p + "_enface.png", EnFaceImage(volume));
}

}  // namespace octcal
