// octcal-distortion: the distortion correction service.

#include "common/io/dataset.h"
#include "services/distortion_correction/distortion_correction.h"

int main(int argc, char** argv) {
  octcal::DistortionCorrectionOptions o;
  std::string model_file;
  CLI::App app(
      "Distortion correction: corrects raw tip observations with the fan model, which it publishes "
      "(durable); in calibration mode it estimates the model from flat-slide volumes first.",
      "octcal-distortion");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--model", model_file, "Fan model FILE (distortion-calibrate output or a dataset.json)")
      ->check(CLI::ExistingFile);
  app.add_flag("--identity", o.identity, "No model: pass observations through uncorrected");
  app.add_option("--calibrate-slides", o.calibrate_slides, "Calibration mode: estimate the model from N slide volumes");
  app.add_option("--model-out", o.model_out, "Calibration mode: write the estimated model here");
  return octcal::dds::ServiceMain<octcal::DistortionCorrection>(app, argc, argv, [&] {
    if (!model_file.empty()) o.model = octcal::ReadFanModel(model_file);
    return std::make_unique<octcal::DistortionCorrection>(o);
  });
}
