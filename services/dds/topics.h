#pragma once

/// @file
/// octcal's topics (design.md §4): stable names, their IDL types and the QoS profile of
/// deploy/fastdds_profiles.xml that each is written and read with.

#include <array>
#include <string_view>

namespace octcal::dds {

struct TopicSpec {
  std::string_view name;
  std::string_view type;     ///< IDL type, octcal::msg::…
  std::string_view profile;  ///< Writer and reader profile in the XML.
};

inline constexpr TopicSpec kRobotState{"octcal/robot/state", "octcal::msg::RobotState", "octcal_stream"};
inline constexpr TopicSpec kRunStatus{"octcal/robot/run", "octcal::msg::RunStatus", "octcal_durable"};
inline constexpr TopicSpec kAcquisitionRequest{"octcal/acquisition/request", "octcal::msg::AcquisitionRequest",
                                               "octcal_events"};
inline constexpr TopicSpec kAcquisitionStatus{"octcal/acquisition/status", "octcal::msg::AcquisitionStatus",
                                              "octcal_events"};
inline constexpr TopicSpec kSimRobotMotion{"octcal/sim/robot_motion", "octcal::msg::SimRobotMotion", "octcal_stream"};
/// Volumes of the trajectory (the tip detection's) and flat-slide volumes (the distortion
/// service's) travel on two topics, so that each volume writer has exactly one reader that reads
/// it in place by data sharing (InPlaceVolumeReader, profile "octcal_volumes_in_place"; every
/// other reader of these topics, e.g. the recorder, copies through a transport). Fast DDS 2.9
/// couples the data-sharing readers of one writer through its pool: a second one stalled the
/// first now and then (docs/faults.md).
inline constexpr TopicSpec kVolume{"octcal/oct/volume", "octcal::msg::OctVolume", "octcal_volumes"};
inline constexpr TopicSpec kSlide{"octcal/oct/slide", "octcal::msg::OctVolume", "octcal_volumes"};
/// The reader profile of a volume topic's one in-place (data-sharing) reader.
inline constexpr std::string_view kInPlaceVolumeReaderProfile = "octcal_volumes_in_place";
/// The same reader in the tip detection's live mode (`--latest`): only the newest volume is
/// kept, the writer is never held (deploy/fastdds_profiles.xml, docs/streaming.md).
inline constexpr std::string_view kLatestVolumeReaderProfile = "octcal_volumes_latest";
inline constexpr TopicSpec kDistortion{"octcal/oct/distortion", "octcal::msg::DistortionModel", "octcal_durable"};
inline constexpr TopicSpec kTipRaw{"octcal/tip/raw", "octcal::msg::TipObservation", "octcal_stream"};
inline constexpr TopicSpec kTipCorrected{"octcal/tip/corrected", "octcal::msg::TipObservation", "octcal_stream"};
inline constexpr TopicSpec kControl{"octcal/calibration/control", "octcal::msg::CalibrationControl", "octcal_durable"};
inline constexpr TopicSpec kCalibration{"octcal/calibration/result", "octcal::msg::HandEyeCalibration",
                                        "octcal_durable"};
inline constexpr TopicSpec kProgress{"octcal/calibration/progress", "octcal::msg::CalibrationProgress",
                                     "octcal_stream"};
inline constexpr TopicSpec kHealth{"octcal/calibration/health", "octcal::msg::CalibrationHealth", "octcal_durable"};

inline constexpr std::array<TopicSpec, 14> kAllTopics{
    kRobotState, kRunStatus, kAcquisitionRequest, kAcquisitionStatus, kSimRobotMotion, kVolume,   kSlide,
    kDistortion, kTipRaw,    kTipCorrected,       kControl,           kCalibration,    kProgress, kHealth};

/// Whether `name` is a topic of volumes (large samples).
inline constexpr bool IsVolumeTopic(std::string_view name) { return name == kVolume.name || name == kSlide.name; }

}  // namespace octcal::dds
