#include "services/tip_detection/tip_detection.h"

#include <thread>

#include <spdlog/spdlog.h>

#include "services/dds/conversions.h"
#include "services/dds/detection_conversions.h"

namespace octcal {

bool TipDetectionOptions::IsValid(std::string* error) const {
  std::string sub;
  if (!node.IsValid(&sub)) {
    if (error) *error = sub;
    return false;
  }
  if (!detector.IsValid(&sub)) {
    if (error) *error = "detector: " + sub;
    return false;
  }
  if (!(model_wait_s >= 0.0 && model_wait_s <= 3600.0)) {
    if (error) *error = "model wait " + std::to_string(model_wait_s) + " s is outside [0, 3600]";
    return false;
  }
  return true;
}

TipDetection::TipDetection(const TipDetectionOptions& options)
    : options_(dds::Validated(options, "tip detection")),
      detector_(options_.detector),
      node_(dds::NamedNode(options.node, "octcal tip detection", "tip-detection")),
      tip_writer_(node_, dds::kTipRaw),
      model_reader_(node_, dds::kDistortion,
                    [this](std::shared_ptr<const msg::DistortionModel> m) {
                      try {
                        const FanModel model = dds::FromMsg(*m);
                        std::lock_guard<std::mutex> lock(model_mutex_);
                        model_ = model;
                      } catch (const std::invalid_argument& e) {
                        spdlog::error("ignoring a distortion model: {}", e.what());
                      }
                    }),
      volume_reader_(node_, dds::kVolume, options.volume_page_release,
                     options.latest ? dds::kLatestVolumeReaderProfile : dds::kInPlaceVolumeReaderProfile) {
  if (options_.latest) spdlog::info("live mode: the newest volume only (profile {})", dds::kLatestVolumeReaderProfile);
}

std::optional<FanModel> TipDetection::Model() const {
  std::lock_guard<std::mutex> lock(model_mutex_);
  return model_;
}

std::optional<FanModel> TipDetection::WaitForModel() const {
  std::optional<FanModel> model = Model();
  while (!model && !stop_ &&
         std::chrono::steady_clock::now() - started_ < std::chrono::duration<double>(options_.model_wait_s)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    model = Model();
  }
  return model;
}

NeedleDetection TipDetection::DetectOn(const Volume& volume, const std::optional<FanModel>& model) {
  if (volume.type() == VoxelType::kUint8) return detector_.Detect(volume, model);
  NeedleDetection detection;
  detection.status = DetectionStatus::kBadVolume;
  detection.message = "the detector needs uint8 volumes, this one is " + ToString(volume.type());
  return detection;
}

void TipDetection::Publish(const msg::SampleHeader& h, const NeedleDetection& detection, bool with_model) {
  msg::TipObservation tip = dds::ToMsg(detection, options_.detector.ball, with_model, h.source_time_ns(),
                                       dds::MakeHeader(h.run_id(), h.move_id(), h.acquisition_id()));
  tip_writer_.Write(tip);
  // From the volume's source time (its acquisition's end) to its tip's: transport + detection.
  const double latency_s = dds::SecondsBetween(h.source_time_ns(), tip.header().source_time_ns());
  spdlog::info("run {} move {}: {} (detection {:.3f} s, tip {:.3f} s after the volume)", h.run_id(), h.move_id(),
               ToString(detection.status), detection.timings.total_s, latency_s);
}

void TipDetection::Detect(const dds::LoanedVolume& loan) {
  const msg::OctVolume& fields = loan.fields();
  if (fields.flat_slide()) return;  // for the distortion calibration
  const std::optional<FanModel> model = WaitForModel();
  NeedleDetection detection;
  try {
    detection = DetectOn(loan.View(), model);  // the voxels where Fast DDS holds them: no copy
  } catch (const std::invalid_argument& e) {
    detection.status = DetectionStatus::kBadVolume;
    detection.message = e.what();
  }
  if (!loan.StillValid()) {
    detection = NeedleDetection{};
    detection.status = DetectionStatus::kVolumeOverwritten;
    detection.message = "the acquisition reused its shared slot while the volume was read";
  }
  Publish(fields.header(), detection, model.has_value());
}

void TipDetection::DetectLatest(std::optional<dds::LoanedVolume> loan) {
  const msg::SampleHeader h = loan->fields().header();
  if (loan->fields().flat_slide()) return;
  // Volumes of the same run skipped by the reader's KEEP_LAST history since the last one taken.
  if (last_header_ && last_header_->run_id() == h.run_id() && h.acquisition_id() > last_header_->acquisition_id() + 1) {
    spdlog::info("live mode: skipped {} volume(s) before move {}",
                 h.acquisition_id() - last_header_->acquisition_id() - 1, h.move_id());
  }
  last_header_ = h;
  NeedleDetection detection;
  std::optional<Volume> copy;
  try {
    // One memcpy into a buffer kept from volume to volume (a fresh 64 MiB allocation would fault
    // in every page again), so that the slot is held only for the copy, not the detection.
    const Volume view = loan->View();
    copy_buffer_.assign(view.bytes(), view.bytes() + view.byte_size());
    copy.emplace(view.type(), view.geometry(), std::move(copy_buffer_));
  } catch (const std::invalid_argument& e) {
    detection.status = DetectionStatus::kBadVolume;
    detection.message = e.what();
  }
  const bool whole = loan->StillValid();  // asked after the copy: the copied bytes are the volume's own
  loan.reset();
  const std::optional<FanModel> model = WaitForModel();
  if (!whole) {
    detection = NeedleDetection{};
    detection.status = DetectionStatus::kVolumeOverwritten;
    detection.message = "live mode: the acquisition reused its shared slot while the volume was copied out (dropped)";
  } else if (copy) {
    detection = DetectOn(*copy, model);
  }
  if (copy) copy_buffer_ = copy->ReleaseBytes();
  Publish(h, detection, model.has_value());
}

int TipDetection::Run() {
  int writers = 0;
  while (!stop_) {
    // The distortion model is waited for (up to --model-wait) before a volume is taken, not while
    // one is held: a lossless volume read in place for seconds had its pool slot reused by the
    // writer it held (its refused writes, retried every second, seem to fill a free slot each) and was
    // reported overwritten (live_mode_test, the blocked detection).
    WaitForModel();
    if (auto volume = volume_reader_.TakeNext(std::chrono::milliseconds(100))) {
      if (options_.latest) {
        DetectLatest(std::move(volume));
      } else {
        Detect(*volume);
      }
    }
    // A writer that leaves (a replay that ends, an acquisition killed) is no fault of ours: the
    // volume being read stays readable (in_place_volume.h), and the next writer is taken as it comes.
    if (const int now = volume_reader_.matched_writers(); now != writers) {
      spdlog::info("{} volume writer(s) matched (was {})", now, writers);
      writers = now;
    }
  }
  return 0;
}

void TipDetection::Stop() { stop_ = true; }

}  // namespace octcal
