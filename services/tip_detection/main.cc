// octcal-tip-detection: the tip detection service.

#include <string>

#include "services/options/detector_options.h"
#include "services/options/enum_option.h"
#include "services/tip_detection/tip_detection.h"

int main(int argc, char** argv) {
  octcal::TipDetectionOptions o;
  std::string method = "axis", direction;
  CLI::App app(
      "Tip detection: finds the needle tip (or the reference ball) in every OCT volume and publishes it "
      "raw, with its status and quality.",
      "octcal-tip-detection");
  octcal::dds::AddNodeOptions(app, &o.node);
  octcal::cli::AddDetectorOptions(&app, "--detector", &o.detector, &method, &direction);
  app.add_flag("--ball", o.detector.ball, "Locate the reference ball's centre instead of the needle tip");
  app.add_option("--threads", o.detector.threads, "Threads per volume (the per-B-scan steps)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--model-wait", o.model_wait_s,
                 "Seconds from the start that the detection waits for a distortion model before it takes a "
                 "volume (after that it takes volumes without one)")
      ->capture_default_str();
  octcal::cli::AddEnumOption(&app, "--release-volume-pages", &o.volume_page_release, octcal::kPageReleaseNames,
                             "Give back each volume's pages in the acquisition's shared pool once read: auto (where "
                             "mapping them again is cheap: huge pages, deploy/tune-host.sh, or 4 KiB pages measured "
                             "cheap), always, never");
  app.add_flag("--latest", o.latest,
               "Live mode for 4D-OCT: keep only the newest volume, skipping those the detection cannot keep up "
               "with (tracking latency stays bounded; volumes are lost). Calibration runs keep the lossless default");
  app.parse_complete_callback([&] { octcal::cli::ApplyDetectorOptions(&o.detector, method, direction); });
  return octcal::dds::ServiceMain<octcal::TipDetection>(app, argc, argv,
                                                        [&] { return std::make_unique<octcal::TipDetection>(o); });
}
