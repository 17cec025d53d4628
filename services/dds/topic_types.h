#pragma once

/// @file
/// From a topic's name to its generated type, once for every tool that handles topics
/// generically (echo, recorder, replay): VisitTopic calls `f(TypeTag<PubSub>{}, spec)` with the
/// topic's …PubSubType.

#include <cstddef>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <string>

#include <fastcdr/exceptions/Exception.h>

#include "octcalPubSubTypes.h"
#include "services/dds/topics.h"

namespace octcal::dds {

/// The most voxel bytes an OctVolume carries: the bound of its `data` in idl/octcal.idl (a
/// full-size float32 volume).
inline constexpr std::size_t kMaxVolumeBytes = std::size_t{256} << 20;

/// A generated type support whose deserialize refuses every malformed payload instead of
/// throwing: the generated code catches only NotEnoughMemoryException, and any other fastcdr
/// exception (an unknown encapsulation, a boolean byte other than 0 or 1) would leave it inside
/// Fast DDS's reader and end the process: one bad sample from any peer (found by
/// fuzz/estimation_sample_fuzzer, docs/fuzzing.md). Every reader and writer registers its type
/// through this (Node::TopicFor's callers in node.h).
template <typename Generated>
class Checked : public Generated {
 public:
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    try {
      return Generated::deserialize(payload, data);
    } catch (const eprosima::fastcdr::exception::Exception&) {
      return false;
    }
  }
};

/// OctVolume's type support; use it instead of the generated one. `data` is bounded, so the type
/// is, and Fast DDS then delivers volumes between the processes of one host by data sharing
/// (the reader's history points into the writer's shared pool: no copies through a transport).
/// Debian's fastddsgen 2.3 (IDL parser 1.4) reports every type with a sequence as unbounded, a
/// regression fixed upstream in eProsima/IDL-Parser#62, so the bound is restated here.
class OctVolumeTypeSupport : public Checked<msg::OctVolumePubSubType> {
 public:
  bool is_bounded() const override { return true; }
};

template <typename PubSub>
struct TypeTag {
  using type = PubSub;
};

/// Calls f with the topic's type tag and spec; returns false (without calling f) for a name that
/// is not one of octcal's topics.
template <typename F>
bool VisitTopic(const std::string& name, F&& f) {
  using namespace octcal::msg;
  if (name == kRobotState.name)
    f(TypeTag<RobotStatePubSubType>{}, kRobotState);
  else if (name == kRunStatus.name)
    f(TypeTag<RunStatusPubSubType>{}, kRunStatus);
  else if (name == kAcquisitionRequest.name)
    f(TypeTag<AcquisitionRequestPubSubType>{}, kAcquisitionRequest);
  else if (name == kAcquisitionStatus.name)
    f(TypeTag<AcquisitionStatusPubSubType>{}, kAcquisitionStatus);
  else if (name == kSimRobotMotion.name)
    f(TypeTag<SimRobotMotionPubSubType>{}, kSimRobotMotion);
  else if (name == kVolume.name)
    f(TypeTag<OctVolumeTypeSupport>{}, kVolume);
  else if (name == kSlide.name)
    f(TypeTag<OctVolumeTypeSupport>{}, kSlide);
  else if (name == kDistortion.name)
    f(TypeTag<DistortionModelPubSubType>{}, kDistortion);
  else if (name == kTipRaw.name)
    f(TypeTag<TipObservationPubSubType>{}, kTipRaw);
  else if (name == kTipCorrected.name)
    f(TypeTag<TipObservationPubSubType>{}, kTipCorrected);
  else if (name == kControl.name)
    f(TypeTag<CalibrationControlPubSubType>{}, kControl);
  else if (name == kCalibration.name)
    f(TypeTag<HandEyeCalibrationPubSubType>{}, kCalibration);
  else if (name == kProgress.name)
    f(TypeTag<CalibrationProgressPubSubType>{}, kProgress);
  else if (name == kHealth.name)
    f(TypeTag<CalibrationHealthPubSubType>{}, kHealth);
  else
    return false;
  return true;
}

/// "a, b, c" of every topic name, for messages.
std::string TopicNames();

/// CDR bytes of a sample, and back (as on the wire). Throw std::runtime_error on failure.
template <typename PubSub>
std::string Serialize(const typename PubSub::type& sample) {
  PubSub type;
  auto* data = const_cast<typename PubSub::type*>(&sample);
  eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(data)());
  if (!type.serialize(data, &payload)) throw std::runtime_error(std::string(type.getName()) + ": cannot serialize");
  return std::string(reinterpret_cast<const char*>(payload.data), payload.length);
}
template <typename PubSub>
typename PubSub::type Deserialize(const std::string& bytes) {
  Checked<PubSub> type;
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(bytes.size()));
  std::memcpy(payload.data, bytes.data(), bytes.size());
  payload.length = static_cast<std::uint32_t>(bytes.size());
  typename PubSub::type sample;
  if (!type.deserialize(&payload, &sample))
    throw std::runtime_error(std::string(type.getName()) + ": cannot deserialize");
  return sample;
}

}  // namespace octcal::dds
