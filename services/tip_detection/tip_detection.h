#pragma once

/// @file
/// The tip detection service (the heavy one; it may run on another workstation): takes raw OCT
/// volumes one at a time, as fast as it can detect (the volumes' KEEP_ALL profile of bounded
/// depth makes the acquisition wait for it rather than anything piling up), and publishes the
/// raw needle tip, or the ball centre, with its status and quality figures. It reads each
/// volume where Fast DDS holds it (services/dds/in_place_volume.h): on one host in the
/// acquisition's shared pool, without a copy, giving its pages back after it where that is
/// cheap (`volume_page_release`).
///
/// The axis method fits the bevel in the corrected frame (where the needle is straight), so
/// when a distortion model has been published the detector uses it and reports the raw point
/// of that fit (`fitted_with_model`); the distortion correction service then maps it back
/// exactly. Without a model it fits in raw coordinates.
///
/// Live mode (`latest`, for 4D-OCT, docs/streaming.md): the volume reader keeps only the newest
/// volume (profile "octcal_volumes_latest"), so when the OCT outruns the detection the volumes
/// in between are skipped and a tip is never more than about one detection behind. The writer
/// is not held then, so each volume is copied out of the shared pool at once (into a buffer
/// reused from volume to volume) and its slot checked after the copy: a volume overwritten while
/// it was copied is published as TIP_VOLUME_OVERWRITTEN, never detected on. Calibration runs
/// keep the lossless default.
///
/// Subscribes: octcal/oct/volume, octcal/oct/distortion. Publishes: octcal/tip/raw.

#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "common/detection/needle_detector.h"
#include "octcalPubSubTypes.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"
#include "services/dds/topic_types.h"

namespace octcal {

struct TipDetectionOptions {
  dds::NodeOptions node;
  NeedleDetectorOptions detector;
  /// A volume that arrives before any distortion model waits this long for one (the model is
  /// durable: a running distortion service delivers it at once).
  double model_wait_s = 5.0;
  /// Whether each volume's pages in the acquisition's shared pool are given back once it has
  /// been read (services/dds/shared_pages.h): the default does so where mapping them again is
  /// cheap (huge pages; 4 KiB pages measured at most 250 ns a page), holding one volume's pages
  /// instead of the pool's four.
  PageRelease volume_page_release = PageRelease::kAuto;
  /// Live mode (see the file comment): the newest volume only, copied out of the pool.
  bool latest = false;

  bool IsValid(std::string* error) const;
};

class TipDetection {
 public:
  explicit TipDetection(const TipDetectionOptions& options);
  int Run();
  void Stop();

 private:
  /// Lossless mode: detects on the volume where it lies.
  void Detect(const dds::LoanedVolume& loan);
  /// Live mode: copies the volume out, gives the loan back, then detects on the copy.
  void DetectLatest(std::optional<dds::LoanedVolume> loan);
  /// The distortion model, waiting for a first one up to model_wait_s after the start.
  std::optional<FanModel> WaitForModel() const;
  std::optional<FanModel> Model() const;
  NeedleDetection DetectOn(const Volume& volume, const std::optional<FanModel>& model);
  void Publish(const msg::SampleHeader& h, const NeedleDetection& detection, bool with_model);

  TipDetectionOptions options_;
  NeedleDetector detector_;  ///< Used on the volume reader's thread only.
  std::atomic<bool> stop_{false};
  mutable std::mutex model_mutex_;
  std::optional<FanModel> model_;
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::vector<std::uint8_t> copy_buffer_;         ///< Live mode: the copied voxels, reused (no page faults).
  std::optional<msg::SampleHeader> last_header_;  ///< Live mode: the last volume taken (to count skips).

  dds::Node node_;
  dds::Writer<msg::TipObservationPubSubType> tip_writer_;
  dds::Reader<msg::DistortionModelPubSubType> model_reader_;
  dds::InPlaceVolumeReader volume_reader_;
};

}  // namespace octcal
