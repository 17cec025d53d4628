// A hostile DDS peer's tips, robot states, controls, calibrations and distortion models: the
// first byte picks the type, the rest is the sample's serialized payload (CDR with its
// encapsulation), deserialised by the generated type support, then checked and converted as
// the services do (dds::FromMsg of estimation_conversions.h and conversions.h,
// dds::IsValidSample of sample_checks.h) and shown as `octcal echo` shows it (dds::ToJson).
// What a conversion accepts must be finite and within its documented bounds.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>

#include "services/dds/conversions.h"
#include "services/dds/estimation_conversions.h"
#include "services/dds/sample_checks.h"
#include "services/dds/topic_types.h"

namespace {

template <typename PubSub>
bool Deserialize(const std::uint8_t* data, std::size_t size, typename PubSub::type* sample) {
  octcal::dds::Checked<PubSub> type;  // as every service registers it (node.h)
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(size));
  if (size > 0) std::memcpy(payload.data, data, size);
  payload.length = static_cast<std::uint32_t>(size);
  return type.deserialize(&payload, sample);
}

void Tip(const std::uint8_t* data, std::size_t size) {
  octcal::msg::TipObservation tip;
  if (!Deserialize<octcal::msg::TipObservationPubSubType>(data, size, &tip)) return;
  std::string why;
  octcal::dds::IsValidSample(tip, &why);
  const std::optional<octcal::TipReport> report = octcal::dds::FromMsg(tip, &why);
  if (report) {
    if (report->run_id == 0) std::abort();
    if (report->status == octcal::DetectionStatus::kOk && !report->p_Tip_O_mm.allFinite()) std::abort();
  } else if (why.empty()) {
    std::abort();  // a refusal names its reason
  }
  octcal::dds::ToJson(tip).dump();
}

void Robot(const std::uint8_t* data, std::size_t size) {
  octcal::msg::RobotState state;
  if (!Deserialize<octcal::msg::RobotStatePubSubType>(data, size, &state)) return;
  std::string why;
  const std::optional<octcal::RobotReport> report = octcal::dds::FromMsg(state, &why);
  if (report) {
    if (report->run_id == 0 || !report->position_mm.allFinite()) std::abort();
    if (report->move_count == 0 || report->move_count > octcal::dds::kMaxRunMoves) std::abort();
    if (report->move_id >= report->move_count) std::abort();
    if (report->q_flange && std::abs(report->q_flange->norm() - 1.0) > 1e-6) std::abort();
  } else if (why.empty()) {
    std::abort();
  }
  octcal::dds::ToJson(state).dump();
}

void Control(const std::uint8_t* data, std::size_t size) {
  octcal::msg::CalibrationControl control;
  if (!Deserialize<octcal::msg::CalibrationControlPubSubType>(data, size, &control)) return;
  std::string why;
  const std::optional<octcal::RunCommand> command = octcal::dds::FromMsg(control, &why);
  if (command && command->run_id == 0) std::abort();
  octcal::dds::ToJson(control).dump();
}

void Calibration(const std::uint8_t* data, std::size_t size) {
  octcal::msg::HandEyeCalibration calibration;
  if (!Deserialize<octcal::msg::HandEyeCalibrationPubSubType>(data, size, &calibration)) return;
  std::string why;
  if (octcal::dds::IsValidSample(calibration, &why)) {
    if (!octcal::dds::MatrixOf(calibration).allFinite()) std::abort();
  } else if (why.empty()) {
    std::abort();
  }
  octcal::dds::ToJson(calibration).dump();
}

void Distortion(const std::uint8_t* data, std::size_t size) {
  octcal::msg::DistortionModel model;
  if (!Deserialize<octcal::msg::DistortionModelPubSubType>(data, size, &model)) return;
  try {
    octcal::dds::FromMsg(model);
  } catch (const std::invalid_argument&) {
  }
  octcal::dds::ToJson(model).dump();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  switch (data[0] % 5) {
    case 0:
      Tip(data + 1, size - 1);
      break;
    case 1:
      Robot(data + 1, size - 1);
      break;
    case 2:
      Control(data + 1, size - 1);
      break;
    case 3:
      Calibration(data + 1, size - 1);
      break;
    default:
      Distortion(data + 1, size - 1);
      break;
  }
  return 0;
}
