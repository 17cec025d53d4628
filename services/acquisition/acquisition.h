#pragma once

/// @file
/// The volume acquisition service: answers every acquisition request with a raw OCT volume and
/// a status. The OCT: the simulated one (renders the simulated world where the simulated robot
/// says it physically is), or a recorded dataset's volumes (move k = frame k).
///
/// Requests are served once: the robot sends a request again until it hears its status (see
/// robot_controller.h), so a repeat of a request being served is dropped, and a repeat of one
/// served "ok" gets the same status again without a second volume. A failed request is served
/// again when asked again (that is the robot's retry).
///
/// Flat-slide volumes go on their own topic (octcal/oct/slide, the distortion service's), the
/// trajectory's on octcal/oct/volume (the tip detection's): one in-place reader per writer
/// (services/dds/topics.h). A write still refused after `subscriber_wait_s` (a reader that
/// stalled or died) is a watchdog's business: it is logged, the request fails with that reason
/// on the status topic (the robot asks again), and the writer is made anew, so that the next
/// request is not held by the stalled reader's state in the old one.
///
/// Subscribes: octcal/acquisition/request, octcal/sim/robot_motion (simulated OCT only).
/// Publishes: octcal/oct/volume, octcal/oct/slide, octcal/acquisition/status.

#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>

#include "common/io/dataset.h"
#include "octcalPubSubTypes.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"
#include "services/dds/topic_types.h"
#include "services/options/world_options.h"

namespace octcal {

struct AcquisitionOptions {
  dds::NodeOptions node;
  std::string dataset;  ///< Replay this dataset's volumes; empty = the simulated OCT.
  cli::WorldArgs world;
  double slide_tilt_deg = 1.0;  ///< Simulated flat slides: tilt bound about both lateral axes.
  /// How long a request waits for the simulated robot's motion, and a volume for its first
  /// subscriber or for its write to be accepted, before the request fails with a status.
  double motion_wait_s = 10.0;
  double subscriber_wait_s = 30.0;
  /// Readers a volume topic's first volume waits for (up to `subscriber_wait_s`), e.g. 2 when a
  /// recorder reads beside the tip detection: its reader may match a moment after the detection's,
  /// and a VOLATILE writer would send it nothing before. Once a writer had that many, a volume
  /// needs one reader (a recorder that left does not hold the run up); with fewer than this many
  /// but at least one when the wait ends, the volume is written and the shortfall logged.
  int volume_readers = 1;

  bool IsValid(std::string* error) const;
};

class Acquisition {
 public:
  /// Throws std::invalid_argument (options) or std::runtime_error (DDS, dataset).
  explicit Acquisition(const AcquisitionOptions& options);
  int Run();
  void Stop();

 private:
  using MoveKey = std::pair<std::uint32_t, std::uint32_t>;  ///< (run, move)
  static MoveKey KeyOf(const msg::AcquisitionRequest& request);

  /// A request as it arrives: served, unless it repeats one being served or served "ok".
  void OnRequest(const msg::AcquisitionRequest& request, std::chrono::steady_clock::time_point received);
  void Serve(const msg::AcquisitionRequest& request, std::chrono::steady_clock::time_point received);
  /// The volume for a request, or the reason there is none.
  std::optional<Volume> Take(const msg::AcquisitionRequest& request, std::string* status);
  using VolumeWriter = dds::Writer<dds::OctVolumeTypeSupport>;
  /// Writes `sample` to `*writer` within the subscriber wait; false (logged) when it was refused
  /// all that time, and then `*writer` is a new writer of the same topic.
  bool WriteOrRenew(std::unique_ptr<VolumeWriter>* writer, const dds::TopicSpec& spec, msg::OctVolume& sample);
  /// Waits for the readers `writer` must have before a volume (see `volume_readers`); false when
  /// not even one matched within the subscriber wait.
  bool WaitForVolumeReaders(const VolumeWriter& writer, const dds::TopicSpec& spec);

  AcquisitionOptions options_;
  std::optional<Dataset> dataset_;
  std::optional<SimulatedWorld> world_;
  dds::WorkQueue queue_;
  std::map<MoveKey, msg::SimRobotMotion> motions_;
  std::set<MoveKey> serving_;
  std::map<MoveKey, msg::AcquisitionStatus> served_ok_;  ///< The latest run's.

  dds::Node node_;
  std::unique_ptr<VolumeWriter> volume_writer_;    ///< octcal/oct/volume
  std::unique_ptr<VolumeWriter> slide_writer_;     ///< octcal/oct/slide
  std::set<const VolumeWriter*> had_all_readers_;  ///< Writers that once matched `volume_readers`.
  dds::Writer<msg::AcquisitionStatusPubSubType> status_writer_;
  dds::Reader<msg::SimRobotMotionPubSubType> motion_reader_;
  dds::Reader<msg::AcquisitionRequestPubSubType> request_reader_;
};

}  // namespace octcal
