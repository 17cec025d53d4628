// octcal-estimation: the transform estimation service.

#include "services/options/enum_option.h"
#include "services/transform_estimation/transform_estimation.h"

int main(int argc, char** argv) {
  octcal::TransformEstimationOptions o;
  CLI::App app(
      "Transform estimation: pairs corrected tips with robot states, re-estimates robot←OCT after every "
      "pair, publishes the calibration (durable) and, after it, the calibration's health.",
      "octcal-estimation");
  octcal::dds::AddNodeOptions(app, &o.node);
  octcal::cli::AddEnumOption(&app, "--method", &o.runs.registration.method, octcal::kRegistrationMethodNames,
                             "Default registration: svdt, qt, qkt or robust");
  octcal::cli::AddEnumOption(&app, "--scale", &o.runs.registration.scale, octcal::kScaleModelNames,
                             "Default scale model: rigid, similarity or per-axis");
  app.add_option("--min-pairs", o.runs.min_pairs, "Pairs before the first online estimate")->capture_default_str();
  app.add_option("--state", o.state_file, "Persist the observations here and restore them on restart");
  app.add_option("--health-threshold", o.runs.health_threshold_mm,
                 "Alarm when the tracked calibration's predicted error at the working point exceeds this (mm; the "
                 "running error before the tracker has its start pairs)")
      ->capture_default_str();
  app.add_option("--health-window", o.runs.health_window, "Pairs in the running error")->capture_default_str();
  return octcal::dds::ServiceMain<octcal::TransformEstimation>(
      app, argc, argv, [&] { return std::make_unique<octcal::TransformEstimation>(o); });
}
