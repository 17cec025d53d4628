#pragma once

/// @file
/// The distortion correction service. Correction works on points (design.md §4): every raw tip
/// observation is mapped through the fan model, exactly and cheaply, and republished as
/// corrected; volumes travel raw. The model comes from a file, or — in calibration mode — is
/// estimated from flat-slide volumes (paper §III-A); either way it is published reliable and
/// transient-local, so a late joiner gets it at once.
///
/// Observations that arrive before any model are held (nothing is lost) and corrected when it
/// comes; with `identity` they pass through uncorrected (a scanner without a model).
///
/// In calibration mode a thread of its own reads each slide volume in place in the acquisition's
/// pool and keeps only its surface (a few MiB, not the volume). Slides come on a topic of their
/// own (octcal/oct/slide), so that this service and the tip detection are each the only
/// data-sharing reader of their writer: with both on one topic the tiny pipeline stalled in 1 of
/// 28 runs (Fast DDS 2.9, docs/faults.md). Once the model is made it keeps taking slides and
/// returning them at once (it never holds the acquisition back).
///
/// Subscribes: octcal/tip/raw; octcal/oct/slide (calibration mode only).
/// Publishes: octcal/tip/corrected, octcal/oct/distortion.

#include <atomic>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/distortion/fan_model.h"
#include "common/distortion/slide_calibration.h"
#include "octcalPubSubTypes.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"
#include "services/dds/topic_types.h"

namespace octcal {

struct DistortionCorrectionOptions {
  dds::NodeOptions node;
  std::optional<FanModel> model;  ///< Publish and use this model.
  bool identity = false;          ///< No model: pass observations through uncorrected.
  int calibrate_slides = 0;       ///< Calibration mode: estimate the model from this many slides.
  SlideCalibrationOptions slide;
  std::string model_out;  ///< Calibration mode: also write the model JSON here.

  bool IsValid(std::string* error) const;
};

class DistortionCorrection {
 public:
  explicit DistortionCorrection(const DistortionCorrectionOptions& options);
  int Run();
  void Stop();

 private:
  void Publish(const FanModel& model, double flatness_rms_mm);
  void Correct(msg::TipObservation tip);
  /// The volume thread: slides until the model is made, then every volume returned at once.
  void ReadVolumes();
  /// The slide's surface, or nullopt (logged) when the volume is refused.
  std::optional<std::vector<SurfacePoint>> SlideSurface(const dds::LoanedVolume& loan);
  /// Adds a slide's surface; the model once there are enough.
  void AddSlide(const std::vector<SurfacePoint>& surface);

  DistortionCorrectionOptions options_;
  dds::WorkQueue queue_;
  std::optional<FanModel> model_;
  std::deque<msg::TipObservation> pending_;
  std::atomic<bool> calibrated_{false};
  // The volume thread's:
  std::optional<VolumeGeometry> slide_geometry_;  ///< The first slide's; every slide must match it.
  std::vector<SurfacePoint> slide_points_;        ///< The surfaces of the slides so far.
  int slides_ = 0;

  dds::Node node_;
  dds::Writer<msg::DistortionModelPubSubType> model_writer_;
  dds::Writer<msg::TipObservationPubSubType> corrected_writer_;
  dds::Reader<msg::TipObservationPubSubType> raw_reader_;
  std::unique_ptr<dds::InPlaceVolumeReader> volume_reader_;  ///< Calibration mode.
};

}  // namespace octcal
