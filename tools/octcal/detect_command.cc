// octcal detect: the needle tip (or the ball's centre) in one OCT volume.

#include <algorithm>
#include <memory>
#include <sstream>

#include <pcl/io/ply_io.h>
#include <pcl/point_types.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "common/detection/needle_detector.h"
#include "common/io/dataset.h"
#include "common/io/input_error.h"
#include "common/io/nrrd.h"
#include "services/options/detector_options.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

struct DetectArgs {
  std::string volume;
  std::string distortion;
  std::string method = "axis";
  std::string insertion_direction;
  std::string overlay;
  std::string ply;
  NeedleDetectorOptions options;
  bool json = false;
};

// The B-scan nearest the tip with the needle ellipses of that B-scan and the tip marked.
void WriteOverlay(const Volume& volume, const NeedleDetection& d, const std::string& file) {
  const VolumeGeometry& g = volume.geometry();
  const int j = std::clamp(static_cast<int>(std::lround(d.tip_raw_mm.y() / g.dy_mm)), 0, g.ny - 1);
  cv::Mat grey = volume.BScan(j).t();  // depth down
  cv::Mat image;
  cv::cvtColor(grey, image, cv::COLOR_GRAY2BGR);
  const double sx = 1.0 / g.dx_mm, sz = 1.0 / g.dz_mm;  // mm → pixels
  for (const NeedleDetection::Ellipse& e : d.needle_ellipse_list) {
    if (e.j != j) continue;
    const cv::RotatedRect rect(
        cv::Point2f(static_cast<float>(e.centre_x_mm * sx), static_cast<float>(e.centre_z_mm * sz)),
        cv::Size2f(static_cast<float>(e.width_mm * sx), static_cast<float>(e.height_mm * sz)),
        static_cast<float>(e.angle_deg));
    cv::ellipse(image, rect, cv::Scalar(0, 200, 0), 1);
  }
  if (d.ok()) {
    cv::drawMarker(image, cv::Point(static_cast<int>(d.tip_raw_mm.x() * sx), static_cast<int>(d.tip_raw_mm.z() * sz)),
                   cv::Scalar(0, 255, 255), cv::MARKER_CROSS, 15, 2);
  }
  if (!cv::imwrite(file, image)) throw std::runtime_error(file + ": cannot write PNG");
}

// The clusters, coloured: voted voxels red, the rest of each cluster in its own grey-blue.
void WritePly(const NeedleDetection& d, const std::string& file) {
  pcl::PointCloud<pcl::PointXYZRGB> cloud;
  for (const NeedleDetection::ClusterPoint& p : d.cloud) {
    pcl::PointXYZRGB q;
    q.x = p.p_raw_mm.x();
    q.y = p.p_raw_mm.y();
    q.z = p.p_raw_mm.z();
    if (p.voted) {
      q.r = 255, q.g = 40, q.b = 40;
    } else {
      const int shade = p.cluster < 0 ? 90 : 120 + (p.cluster * 53) % 120;
      q.r = q.g = static_cast<std::uint8_t>(shade);
      q.b = 255;
    }
    cloud.push_back(q);
  }
  if (cloud.empty() || pcl::io::savePLYFileBinary(file, cloud) != 0) {
    throw std::runtime_error(file + ": cannot write PLY (no points?)");
  }
}

}  // namespace

nlohmann::json DetectionJson(const NeedleDetection& d, const NeedleDetectorOptions& o) {
  nlohmann::json j{
      {"status", ToString(d.status)}, {"method", ToString(o.method)}, {"target", o.ball ? "ball" : "needle tip"}};
  if (!d.message.empty()) j["message"] = d.message;
  if (d.ok()) {
    j["tip_mm"] = ToJson(d.tip_mm);
    j["tip_raw_mm"] = ToJson(d.tip_raw_mm);
    if (!o.ball && o.method == TipMethod::kAxis) j["axis"] = ToJson(d.axis);
  }
  if (d.insertion_direction) j["insertion_direction"] = ToString(*d.insertion_direction);
  j["quality"] = {{"needle_votes", d.needle_votes},
                  {"needle_cluster_points", d.needle_cluster_points},
                  {"second_cluster_votes", d.second_cluster_votes},
                  {"clusters", d.clusters},
                  {"ellipses_fitted", d.ellipses_fitted},
                  {"needle_ellipses", d.needle_ellipses},
                  {"ellipse_rms_residual_mm", d.ellipse_rms_residual_mm},
                  {"footprint_a_scans", d.footprint_a_scans},
                  {"taper_slope", d.taper_slope},
                  {"footprint_fit_rms", d.taper_rms_residual_mm},
                  {"edge_distance_mm", d.edge_distance_mm},
                  {"artifact_rows", d.artifact_rows}};
  if (o.ball) {
    j["quality"]["ball_radius_mm"] = d.ball_radius_mm;
    j["quality"]["ball_inlier_ratio"] = d.ball_inlier_ratio;
    j["quality"]["ball_rms_residual_mm"] = d.ball_rms_residual_mm;
  }
  j["timings_s"] = {{"threshold_filter", d.timings.threshold_filter_s},
                    {"contours_ellipses", d.timings.contours_ellipses_s},
                    {"cloud_voxel_grid", d.timings.cloud_voxel_grid_s},
                    {"clustering", d.timings.clustering_s},
                    {"tip", d.timings.tip_s},
                    {"total", d.timings.total_s}};
  return j;
}

namespace {

int Run(DetectArgs& a) {
  cli::ApplyDetectorOptions(&a.options, a.method, a.insertion_direction);
  std::optional<FanModel> fan;
  if (!a.distortion.empty()) fan = ReadFanModel(a.distortion);
  Volume volume = ReadNrrd(a.volume);
  if (volume.type() != VoxelType::kUint8) {
    throw InputError(a.volume + ": the detector needs uint8 (log-compressed) volumes, this one is " +
                     ToString(volume.type()));
  }
  const NeedleDetection d = DetectNeedle(volume, fan, a.options);
  if (!a.overlay.empty()) WriteOverlay(volume, d, a.overlay);
  if (!a.ply.empty()) WritePly(d, a.ply);
  nlohmann::json j = DetectionJson(d, a.options);
  j["volume"] = a.volume;
  j["distortion_applied"] = fan.has_value();
  if (!d.ok()) return Fail(ToString(d.status) + (d.message.empty() ? "" : ": " + d.message), a.json, j);
  std::ostringstream human;
  human << (a.options.ball ? "ball centre" : "needle tip") << " (" << ToString(a.options.method)
        << "): " << d.tip_mm.transpose() << " mm" << (fan ? " (corrected)" : " (no distortion model)") << "\n"
        << "  raw: " << d.tip_raw_mm.transpose() << " mm; " << d.needle_votes << " votes, " << d.footprint_a_scans
        << " footprint A-scans, " << d.edge_distance_mm << " mm from the edge; " << d.timings.total_s << " s\n";
  Emit(j, human.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddDetectCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<DetectArgs>();
  CLI::App* cmd = app.add_subcommand(
      "detect", "Find the needle tip (or, with --ball, the reference ball's centre) in one OCT volume.");
  cmd->add_option("VOLUME", args->volume, "OCT volume (NRRD, uint8)")->required()->check(CLI::ExistingFile);
  cmd->add_option("--distortion", args->distortion, "Fan model FILE to correct the result")->check(CLI::ExistingFile);
  cmd->add_flag("--ball", args->options.ball, "Locate the 0.5 mm steel reference ball instead");
  cli::AddDetectorOptions(cmd, "--method", &args->options, &args->method, &args->insertion_direction);
  cmd->add_option("--overlay", args->overlay, "Write the B-scan at the tip with the needle ellipses (PNG)");
  cmd->add_option("--ply", args->ply, "Write the clusters coloured by votes (PLY)");
  OnRun(cmd, &args->json, exit_code, [args] { return Run(*args); });
}

}  // namespace octcal::cli
