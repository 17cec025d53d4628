#include "services/distortion_correction/distortion_correction.h"

#include <thread>

#include <spdlog/spdlog.h>

#include "common/io/dataset.h"
#include "services/dds/conversions.h"
#include "services/dds/sample_checks.h"

namespace octcal {

bool DistortionCorrectionOptions::IsValid(std::string* error) const {
  std::string sub;
  const int sources = (model ? 1 : 0) + (identity ? 1 : 0) + (calibrate_slides > 0 ? 1 : 0);
  if (!node.IsValid(&sub)) {
  } else if (sources != 1) {
    sub = "give exactly one of a model, identity, or calibration from slides";
  } else if (model && !model->IsValid(&sub)) {
    sub = "model: " + sub;
  } else if (calibrate_slides < 0 || calibrate_slides > 100) {
    sub = "slides " + std::to_string(calibrate_slides) + " is outside [1, 100]";
  } else if (!slide.IsValid(&sub)) {
    sub = "slide calibration: " + sub;
  } else if (!model_out.empty() && calibrate_slides == 0) {
    sub = "a model file is written only in calibration mode";
  } else {
    return true;
  }
  if (error) *error = sub;
  return false;
}

DistortionCorrection::DistortionCorrection(const DistortionCorrectionOptions& options)
    : options_(dds::Validated(options, "distortion correction")),
      node_(dds::NamedNode(options.node, "octcal distortion correction", "distortion")),
      model_writer_(node_, dds::kDistortion),
      corrected_writer_(node_, dds::kTipCorrected),
      raw_reader_(node_, dds::kTipRaw, [this](std::shared_ptr<const msg::TipObservation> t) {
        if (std::string why; !dds::IsValidSample(*t, &why)) {
          spdlog::error("refused a raw tip (run {} move {}): {}", t->header().run_id(), t->header().move_id(), why);
          return;
        }
        queue_.Post([this, t] { Correct(*t); });
      }) {
  if (options_.model) {
    Publish(*options_.model, 0.0);
  } else if (options_.calibrate_slides > 0) {
    // A few slides, read once each: their pages of the pool are always given back.
    volume_reader_ = std::make_unique<dds::InPlaceVolumeReader>(node_, dds::kSlide, PageRelease::kAlways);
  }
}

void DistortionCorrection::Publish(const FanModel& model, double flatness_rms_mm) {
  model_ = model;
  msg::DistortionModel sample = dds::ToMsg(model, flatness_rms_mm, dds::MakeHeader(0, 0));
  model_writer_.Write(sample);
  spdlog::info("distortion model: x_c {} z_xc {} y_c {} z_yc {} mm", model.x_c, model.z_xc, model.y_c, model.z_yc);
  while (!pending_.empty()) {
    Correct(pending_.front());
    pending_.pop_front();
  }
}

void DistortionCorrection::Correct(msg::TipObservation tip) {
  if (!model_ && !options_.identity) {
    pending_.push_back(std::move(tip));
    return;
  }
  if (model_) {
    tip.tip_mm(dds::ToArray(model_->Correct(dds::ToEigen(tip.tip_raw_mm()))));
    tip.corrected(true);
  }
  corrected_writer_.Write(tip);
}

void DistortionCorrection::ReadVolumes() {
  while (!queue_.stopped()) {
    std::optional<dds::LoanedVolume> loan = volume_reader_->TakeNext(std::chrono::milliseconds(100));
    // Once calibrated, or not a slide: the loan goes back at once, unread.
    if (!loan || calibrated_ || !loan->fields().flat_slide()) continue;
    std::optional<std::vector<SurfacePoint>> surface = SlideSurface(*loan);
    loan.reset();
    if (surface) AddSlide(*surface);
  }
}

std::optional<std::vector<SurfacePoint>> DistortionCorrection::SlideSurface(const dds::LoanedVolume& loan) {
  try {
    const Volume slide = loan.View();  // the voxels in the acquisition's pool: no copy
    if (slide_geometry_ && !(slide.geometry() == *slide_geometry_)) {
      throw std::invalid_argument("its sizes or spacings differ from the first slide's");
    }
    std::vector<SurfacePoint> surface = FindSlideSurface(slide, slides_, options_.slide);
    if (!loan.StillValid()) throw std::invalid_argument("the acquisition overwrote it while it was read");
    slide_geometry_ = slide.geometry();
    return surface;
  } catch (const std::invalid_argument& e) {
    spdlog::error("slide volume refused: {}", e.what());
    return std::nullopt;
  }
}

void DistortionCorrection::AddSlide(const std::vector<SurfacePoint>& surface) {
  slide_points_.insert(slide_points_.end(), surface.begin(), surface.end());
  ++slides_;
  spdlog::info("slide {} of {}: its surface in {} A-scans", slides_, options_.calibrate_slides, surface.size());
  if (slides_ < options_.calibrate_slides) return;
  const SlideCalibrationSummary s =
      CalibrateFromSlideSurfaces(*slide_geometry_, slides_, slide_points_, options_.slide);
  slide_points_ = {};
  slide_geometry_.reset();
  slides_ = 0;
  if (!s.ok()) {
    spdlog::error("distortion calibration failed: {}; waiting for {} more slides", s.message,
                  options_.calibrate_slides);
    return;
  }
  if (!options_.model_out.empty()) {
    nlohmann::json j = ToJson(s.model);
    j["flatness_rms_mm"] = s.flatness_rms_after_mm;
    j["flatness_rms_before_mm"] = s.flatness_rms_before_mm;
    WriteJsonFile(j, options_.model_out);
  }
  calibrated_ = true;
  queue_.Post([this, model = s.model, flatness = s.flatness_rms_after_mm] { Publish(model, flatness); });
}

int DistortionCorrection::Run() {
  std::thread volumes;
  if (volume_reader_) volumes = std::thread([this] { ReadVolumes(); });
  queue_.Run();
  if (volumes.joinable()) volumes.join();
  return 0;
}

void DistortionCorrection::Stop() { queue_.Stop(); }

}  // namespace octcal
