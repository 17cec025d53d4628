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
inline constexpr TopicSpec kAcquisitionRequest{"octcal/acquisition/request", "octcal::msg::AcquisitionRequest",
                                               "octcal_events"};
inline constexpr TopicSpec kAcquisitionStatus{"octcal/acquisition/status", "octcal::msg::AcquisitionStatus",
                                              "octcal_events"};
inline constexpr TopicSpec kSimRobotMotion{"octcal/sim/robot_motion", "octcal::msg::SimRobotMotion",
                                           "octcal_stream"};
inline constexpr TopicSpec kVolume{"octcal/oct/volume", "octcal::msg::OctVolume", "octcal_volumes"};
inline constexpr TopicSpec kDistortion{"octcal/oct/distortion", "octcal::msg::DistortionModel", "octcal_durable"};
inline constexpr TopicSpec kTipRaw{"octcal/tip/raw", "octcal::msg::TipObservation", "octcal_stream"};
inline constexpr TopicSpec kTipCorrected{"octcal/tip/corrected", "octcal::msg::TipObservation", "octcal_stream"};
inline constexpr TopicSpec kControl{"octcal/calibration/control", "octcal::msg::CalibrationControl",
                                    "octcal_durable"};
inline constexpr TopicSpec kCalibration{"octcal/calibration/result", "octcal::msg::HandEyeCalibration",
                                        "octcal_durable"};
inline constexpr TopicSpec kProgress{"octcal/calibration/progress", "octcal::msg::CalibrationProgress",
                                     "octcal_stream"};
inline constexpr TopicSpec kHealth{"octcal/calibration/health", "octcal::msg::CalibrationHealth",
                                   "octcal_durable"};

inline constexpr std::array<TopicSpec, 12> kAllTopics{kRobotState,  kAcquisitionRequest, kAcquisitionStatus,
                                                      kSimRobotMotion, kVolume,        kDistortion,
                                                      kTipRaw,      kTipCorrected,      kControl,
                                                      kCalibration, kProgress,          kHealth};

}  // namespace octcal::dds
