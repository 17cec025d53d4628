// octcal distortion-calibrate: the fan model from flat-slide volumes (paper §III-A).

#include <memory>
#include <sstream>

#include "common/distortion/slide_calibration.h"
#include "common/io/dataset.h"
#include "common/io/nrrd.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

struct DistortionArgs {
  std::vector<std::string> volumes;
  std::string out;
  SlideCalibrationOptions options;
  double x_c = std::nan("");
  double y_c = std::nan("");
  bool json = false;
};

nlohmann::json ModelJson(const FanModel& m) { return ToJson(m); }

int Run(DistortionArgs& a) {
  if (std::isfinite(a.x_c)) a.options.x_c_gauge_mm = a.x_c;
  if (std::isfinite(a.y_c)) a.options.y_c_gauge_mm = a.y_c;
  std::vector<Volume> volumes;
  for (const std::string& file : a.volumes) volumes.push_back(ReadNrrd(file));
  std::vector<const Volume*> pointers;
  for (const Volume& v : volumes) pointers.push_back(&v);
  const SlideCalibrationSummary s = CalibrateFromSlides(pointers, a.options);
  if (!s.ok()) return Fail(s.message, a.json);

  nlohmann::json result = ModelJson(s.model);
  result["status"] = "ok";
  result["z_xc_stderr_mm"] = s.z_xc_stderr_mm;
  result["z_yc_stderr_mm"] = s.z_yc_stderr_mm;
  result["flatness_rms_mm"] = s.flatness_rms_after_mm;
  result["flatness_rms_before_mm"] = s.flatness_rms_before_mm;
  result["points_used"] = s.points_used;
  result["points_rejected"] = s.points_rejected;
  result["gauge"] =
      "x_c and y_c are not observable from slides of unknown tilt; they are held at the gauge "
      "values given (default: the field's centre). Their error is a near-rigid motion that the "
      "hand-eye transform absorbs.";
  nlohmann::json planes = nlohmann::json::array();
  for (const Eigen::Vector3d& p : s.planes) planes.push_back({p.x(), p.y(), p.z()});
  result["planes_abc"] = planes;
  result["paper_recipe"] = ModelJson(s.paper_recipe);
  result["volumes"] = a.volumes;
  if (!a.out.empty()) WriteJsonFile(result, a.out);

  std::ostringstream human;
  human << "fan model from " << a.volumes.size() << " slide volume(s), " << s.points_used << " surface points ("
        << s.points_rejected << " rejected)\n"
        << "  x_c  = " << s.model.x_c << " mm (gauge)\n"
        << "  z_xc = " << s.model.z_xc << " ± " << s.z_xc_stderr_mm << " mm\n"
        << "  y_c  = " << s.model.y_c << " mm (gauge)\n"
        << "  z_yc = " << s.model.z_yc << " ± " << s.z_yc_stderr_mm << " mm\n"
        << "  flatness RMS: " << 1000.0 * s.flatness_rms_before_mm << " µm raw → " << 1000.0 * s.flatness_rms_after_mm
        << " µm corrected\n"
        << "  paper's recipe (circle per B-scan): x_c = " << s.paper_recipe.x_c << ", z_xc = " << s.paper_recipe.z_xc
        << ", y_c = " << s.paper_recipe.y_c << ", z_yc = " << s.paper_recipe.z_yc << " mm\n";
  if (!a.out.empty()) human << "  written to " << a.out << "\n";
  Emit(result, human.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddDistortionCalibrateCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<DistortionArgs>();
  CLI::App* cmd =
      app.add_subcommand("distortion-calibrate",
                         "Estimate the fan-distortion model (x_c, z_xc, y_c, z_yc) from volumes of a flat glass "
                         "slide, by a joint least-squares fit over all A-scans (and the paper's circle recipe).");
  cmd->add_option("VOLUME", args->volumes, "Slide volumes (NRRD), ideally at several tilts")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", args->out, "Write the result (a distortion FILE) here");
  cmd->add_option("--threshold", args->options.threshold_grey, "Surface threshold, grey levels (0 = automatic)")
      ->capture_default_str();
  cmd->add_option("--x-c", args->x_c, "Gauge value of x_c, mm (default: field centre)");
  cmd->add_option("--y-c", args->y_c, "Gauge value of y_c, mm (default: field centre)");
  cmd->add_option("--skip-top", args->options.skip_top_samples,
                  "Depth samples to ignore at the top of each A-scan (artefacts)")
      ->capture_default_str();
  OnRun(cmd, &args->json, exit_code, [args] { return Run(*args); });
}

}  // namespace octcal::cli
