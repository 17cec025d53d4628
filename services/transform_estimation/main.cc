// octcal-estimation: the transform estimation service.

#include "services/transform_estimation/transform_estimation.h"

int main(int argc, char** argv) {
  octcal::TransformEstimationOptions o;
  std::string method = "robust", scale = "rigid";
  CLI::App app("Transform estimation: pairs corrected tips with robot states, re-estimates robot←OCT after every "
               "pair, publishes the calibration (durable) and, after it, the calibration's health.",
               "octcal-estimation");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--method", method, "Default registration: svdt, qt, qkt or robust")
      ->check(CLI::IsMember({"svdt", "qt", "qkt", "robust"}))
      ->capture_default_str();
  app.add_option("--scale", scale, "Default scale model: rigid, similarity or per-axis")
      ->check(CLI::IsMember({"rigid", "similarity", "per-axis"}))
      ->capture_default_str();
  app.add_option("--min-pairs", o.min_pairs, "Pairs before the first online estimate")->capture_default_str();
  app.add_option("--state", o.state_file, "Persist the observations here and restore them on restart");
  app.add_option("--health-threshold", o.health_threshold_mm, "Alarm above this running error (mm)")
      ->capture_default_str();
  app.add_option("--health-window", o.health_window, "Pairs in the running error")->capture_default_str();
  app.parse_complete_callback([&] {
    o.registration.method = *octcal::ParseRegistrationMethod(method);
    o.registration.scale = *octcal::ParseScaleModel(scale);
  });
  return octcal::dds::ServiceMain<octcal::TransformEstimation>(
      app, argc, argv, [&] { return std::make_unique<octcal::TransformEstimation>(o); });
}
