// octcal-tip-detection: the tip detection service.

#include "services/tip_detection/tip_detection.h"

int main(int argc, char** argv) {
  octcal::TipDetectionOptions o;
  std::string method = "axis", direction;
  CLI::App app("Tip detection: finds the needle tip (or the reference ball) in every OCT volume and publishes it "
               "raw, with its status and quality.",
               "octcal-tip-detection");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--detector", method, "axis (octcal's), end (centroid of the needle's last --end-window mm) or paper (first-slice centroid)")
      ->check(CLI::IsMember({"axis", "end", "paper"}))
      ->capture_default_str();
  app.add_option("--threads", o.detector.threads, "Threads per volume (the per-B-scan steps)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--end-window", o.detector.end_window_mm, "Tip method end: length of needle averaged, mm")
      ->capture_default_str();
  app.add_flag("--ball", o.detector.ball, "Locate the reference ball's centre instead of the needle tip");
  app.add_option("--insertion-direction", direction, "+x, -x, +y or -y (required by the paper method)")
      ->check(CLI::IsMember({"+x", "-x", "+y", "-y"}));
  app.add_option("--needle-diameter", o.detector.needle_diameter_mm, "Needle diameter (mm)")->capture_default_str();
  app.add_option("--clustering", o.detector.clustering, "grid (connected components, fast) or pcl (the paper's PCL)")
      ->transform(CLI::CheckedTransformer(std::map<std::string, octcal::Clustering>{
          {"grid", octcal::Clustering::kGrid}, {"pcl", octcal::Clustering::kPcl}}))
      ->default_str("grid");
  app.add_option("--model-wait", o.model_wait_s, "Seconds a first volume waits for a distortion model")
      ->capture_default_str();
  app.parse_complete_callback([&] {
    o.detector.method = *octcal::ParseTipMethod(method);
    if (!direction.empty()) o.detector.insertion_direction = octcal::ParseInsertionDirection(direction);
  });
  return octcal::dds::ServiceMain<octcal::TipDetection>(app, argc, argv,
                                                        [&] { return std::make_unique<octcal::TipDetection>(o); });
}
