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
/// Subscribes: octcal/acquisition/request, octcal/sim/robot_motion (simulated OCT only).
/// Publishes: octcal/oct/volume, octcal/acquisition/status.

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
  /// subscriber, before the request fails with a status.
  double motion_wait_s = 10.0;
  double subscriber_wait_s = 30.0;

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

  AcquisitionOptions options_;
  std::optional<Dataset> dataset_;
  std::optional<SimulatedWorld> world_;
  dds::WorkQueue queue_;
  std::map<MoveKey, msg::SimRobotMotion> motions_;
  std::set<MoveKey> serving_;
  std::map<MoveKey, msg::AcquisitionStatus> served_ok_;  ///< The latest run's.

  dds::Node node_;
  dds::Writer<dds::OctVolumeTypeSupport> volume_writer_;
  dds::Writer<msg::AcquisitionStatusPubSubType> status_writer_;
  dds::Reader<msg::SimRobotMotionPubSubType> motion_reader_;
  dds::Reader<msg::AcquisitionRequestPubSubType> request_reader_;
};

}  // namespace octcal
