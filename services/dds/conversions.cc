#include "services/dds/conversions.h"
#include "services/dds/topic_types.h"

#include <chrono>
#include <cstring>
#include <stdexcept>

namespace octcal::dds {

std::uint64_t NowNs() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
}

std::uint32_t NewRunId() { return static_cast<std::uint32_t>((NowNs() / 1'000'000) % 4'000'000'000ULL + 1); }

double SecondsBetween(std::uint64_t from_ns, std::uint64_t to_ns) {
  return 1e-9 * static_cast<double>(static_cast<std::int64_t>(to_ns) - static_cast<std::int64_t>(from_ns));
}

msg::SampleHeader MakeHeader(std::uint32_t run_id, std::uint32_t move_id, std::uint32_t acquisition_id) {
  msg::SampleHeader h;
  h.source_time_ns(NowNs());
  h.run_id(run_id);
  h.move_id(move_id);
  h.acquisition_id(acquisition_id);
  return h;
}

Eigen::Vector3d ToEigen(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
std::array<double, 3> ToArray(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

namespace {

VoxelType FromMsg(msg::VoxelType t) {
  switch (t) {
    case msg::VOXEL_UINT8:
      return VoxelType::kUint8;
    case msg::VOXEL_UINT16:
      return VoxelType::kUint16;
    case msg::VOXEL_FLOAT32:
      return VoxelType::kFloat32;
  }
  throw std::invalid_argument("OctVolume.voxel_type " + std::to_string(static_cast<int>(t)) + " is unknown");
}

msg::VoxelType ToMsg(VoxelType t) {
  switch (t) {
    case VoxelType::kUint8:
      return msg::VOXEL_UINT8;
    case VoxelType::kUint16:
      return msg::VOXEL_UINT16;
    case VoxelType::kFloat32:
      return msg::VOXEL_FLOAT32;
  }
  return msg::VOXEL_UINT8;
}

nlohmann::json Array(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

}  // namespace

namespace {
VolumeGeometry GeometryOf(const msg::OctVolume& s) {
  VolumeGeometry g;
  g.nx = s.nx();
  g.ny = s.ny();
  g.nz = s.nz();
  g.dx_mm = s.dx_mm();
  g.dy_mm = s.dy_mm();
  g.dz_mm = s.dz_mm();
  std::string error;
  if (!g.IsValid(&error)) throw std::invalid_argument("OctVolume: " + error);
  return g;
}
}  // namespace

Volume FromMsg(const msg::OctVolume& s) {
  std::vector<std::uint8_t> copy = s.data();
  return Volume(FromMsg(s.voxel_type()), GeometryOf(s), std::move(copy));
}

Volume TakeVoxels(msg::OctVolume* s) {
  // The constructor checks the size before it takes the bytes: on a throw *s keeps them.
  return Volume(FromMsg(s->voxel_type()), GeometryOf(*s), std::move(s->data()));
}

Volume ViewOf(const msg::OctVolume& fields, const std::uint8_t* voxels, std::size_t voxel_bytes) {
  return Volume::View(FromMsg(fields.voxel_type()), GeometryOf(fields), voxels, voxel_bytes);
}

namespace {

void RequireFitsOctVolume(const Volume& v) {
  if (v.byte_size() > kMaxVolumeBytes) {
    throw std::invalid_argument("volume of " + std::to_string(v.byte_size()) +
                                " bytes is larger than an OctVolume carries (" + std::to_string(kMaxVolumeBytes) +
                                " bytes, 256 MiB)");
  }
}

}  // namespace

msg::OctVolume ToMsg(const Volume& v, const msg::SampleHeader& header, bool flat_slide) {
  RequireFitsOctVolume(v);  // before the copy
  return ToMsg(Volume(v), header, flat_slide);
}

msg::OctVolume ToMsg(Volume&& v, const msg::SampleHeader& header, bool flat_slide) {
  RequireFitsOctVolume(v);
  msg::OctVolume s;
  s.header(header);
  const VolumeGeometry& g = v.geometry();
  s.nx(static_cast<std::uint16_t>(g.nx));
  s.ny(static_cast<std::uint16_t>(g.ny));
  s.nz(static_cast<std::uint16_t>(g.nz));
  s.dx_mm(g.dx_mm);
  s.dy_mm(g.dy_mm);
  s.dz_mm(g.dz_mm);
  s.voxel_type(ToMsg(v.type()));
  s.flat_slide(flat_slide);
  s.data() = v.ReleaseBytes();
  return s;
}

// The IDL's TipStatus lists DetectionStatus's values in the same order.
static_assert(static_cast<int>(DetectionStatus::kOk) == msg::TIP_OK);
static_assert(static_cast<int>(DetectionStatus::kNoNeedle) == msg::TIP_NO_NEEDLE);
static_assert(static_cast<int>(DetectionStatus::kTwoNeedles) == msg::TIP_TWO_NEEDLES);
static_assert(static_cast<int>(DetectionStatus::kTouchesTissue) == msg::TIP_TOUCHES_TISSUE);
static_assert(static_cast<int>(DetectionStatus::kTipOutOfView) == msg::TIP_OUT_OF_VIEW);
static_assert(static_cast<int>(DetectionStatus::kTipAmbiguous) == msg::TIP_AMBIGUOUS);
static_assert(static_cast<int>(DetectionStatus::kTooSteep) == msg::TIP_TOO_STEEP);
static_assert(static_cast<int>(DetectionStatus::kNoBall) == msg::TIP_NO_BALL);
static_assert(static_cast<int>(DetectionStatus::kBadVolume) == msg::TIP_BAD_VOLUME);
static_assert(static_cast<int>(DetectionStatus::kVolumeOverwritten) == msg::TIP_VOLUME_OVERWRITTEN);
static_assert(static_cast<int>(DetectionStatus::kTipNotAtNeedleEnd) == msg::TIP_NOT_AT_NEEDLE_END);
static_assert(static_cast<int>(DetectionStatus::kTipImplausible) == msg::TIP_IMPLAUSIBLE);
static_assert(kDetectionStatusNames.size() == msg::TIP_IMPLAUSIBLE + 1);

msg::TipStatus ToMsg(DetectionStatus status) { return static_cast<msg::TipStatus>(static_cast<int>(status)); }

std::optional<DetectionStatus> FromMsg(msg::TipStatus status) {
  const auto value = static_cast<std::uint32_t>(status);
  if (value >= kDetectionStatusNames.size()) return std::nullopt;
  return static_cast<DetectionStatus>(value);
}

namespace {

// A status name for JSON: the DetectionStatus's, or the raw value a bad sample carries.
std::string TipStatusName(msg::TipStatus status) {
  const std::optional<DetectionStatus> known = dds::FromMsg(status);
  return known ? ToString(*known) : "unknown value " + std::to_string(static_cast<std::uint32_t>(status));
}

// The name of an IDL enum's value, or the raw value a bad sample carries.
template <typename Enum, std::size_t N>
std::string NameOrValue(const EnumNames<Enum, N>& table, Enum value) {
  for (const auto& entry : table) {
    if (entry.value == value) return std::string(entry.name);
  }
  return "unknown value " + std::to_string(static_cast<std::uint32_t>(value));
}

}  // namespace

FanModel FromMsg(const msg::DistortionModel& s) {
  FanModel m;
  m.x_c = s.x_c();
  m.z_xc = s.z_xc();
  m.y_c = s.y_c();
  m.z_yc = s.z_yc();
  std::string error;
  if (!m.IsValid(&error)) throw std::invalid_argument("DistortionModel: " + error);
  return m;
}

msg::DistortionModel ToMsg(const FanModel& m, double flatness_rms_mm, const msg::SampleHeader& header) {
  msg::DistortionModel s;
  s.header(header);
  s.x_c(m.x_c);
  s.z_xc(m.z_xc);
  s.y_c(m.y_c);
  s.z_yc(m.z_yc);
  s.flatness_rms_mm(flatness_rms_mm);
  return s;
}

Eigen::Matrix4d MatrixOf(const msg::HandEyeCalibration& c) {
  Eigen::Matrix4d M;
  for (int row = 0; row < 4; ++row)
    for (int col = 0; col < 4; ++col) M(row, col) = c.matrix()[static_cast<std::size_t>(4 * row + col)];
  return M;
}

namespace {

// A sample's string as JSON text: a peer may send any bytes, and nlohmann::json refuses to dump a
// string that is not UTF-8 (type_error 316, which ended `octcal echo`: found by
// fuzz/estimation_sample_fuzzer), so invalid bytes become U+FFFD here, by nlohmann's own check.
std::string Text(const std::string& bytes) {
  return nlohmann::json::parse(nlohmann::json(bytes).dump(-1, ' ', false, nlohmann::json::error_handler_t::replace))
      .get<std::string>();
}

}  // namespace

nlohmann::json ToJson(const msg::SampleHeader& s) {
  return {{"source_time_ns", s.source_time_ns()},
          {"run_id", s.run_id()},
          {"move_id", s.move_id()},
          {"acquisition_id", s.acquisition_id()}};
}
nlohmann::json ToJson(const msg::RobotState& s) {
  nlohmann::json j{{"header", ToJson(s.header())},     {"position_mm", Array(s.position_mm())},
                   {"has_rotation", s.has_rotation()}, {"settled", s.settled()},
                   {"move_count", s.move_count()},     {"watch_run", s.watch_run()}};
  if (s.has_rotation()) j["quaternion_wxyz"] = s.quaternion_wxyz();
  return j;
}
nlohmann::json ToJson(const msg::AcquisitionRequest& s) {
  return {{"header", ToJson(s.header())}, {"flat_slide", s.flat_slide()}};
}
nlohmann::json ToJson(const msg::RunStatus& s) {
  return {{"header", ToJson(s.header())},
          {"state", NameOrValue(kRunStateNames, s.state())},
          {"move_count", s.move_count()},
          {"message", Text(s.message().to_string())}};
}
nlohmann::json ToJson(const msg::AcquisitionStatus& s) {
  return {{"header", ToJson(s.header())},
          {"outcome", NameOrValue(kAcquisitionOutcomeNames, s.outcome())},
          {"message", Text(s.message().to_string())}};
}
nlohmann::json ToJson(const msg::SimRobotMotion& s) {
  return {{"header", ToJson(s.header())}, {"offset_mm", Array(s.offset_mm())}, {"frame_index", s.frame_index()}};
}
nlohmann::json ToJson(const msg::OctVolume& s) {
  return {{"header", ToJson(s.header())},
          {"sizes", {s.nx(), s.ny(), s.nz()}},
          {"spacings_mm", {s.dx_mm(), s.dy_mm(), s.dz_mm()}},
          {"voxel_type", static_cast<int>(s.voxel_type())},
          {"flat_slide", s.flat_slide()},
          {"bytes", s.data().size()}};
}
nlohmann::json ToJson(const msg::TipObservation& s) {
  return {{"header", ToJson(s.header())},
          {"status", TipStatusName(s.status())},
          {"message", Text(s.message().to_string())},
          {"corrected", s.corrected()},
          {"fitted_with_model", s.fitted_with_model()},
          {"tip_mm", Array(s.tip_mm())},
          {"tip_raw_mm", Array(s.tip_raw_mm())},
          {"ball", s.ball()},
          {"needle_votes", s.needle_votes()},
          {"footprint_a_scans", s.footprint_a_scans()},
          {"edge_distance_mm", s.edge_distance_mm()},
          {"detection_time_s", s.detection_time_s()},
          {"volume_time_ns", s.volume_time_ns()}};
}
nlohmann::json ToJson(const msg::DistortionModel& s) {
  return {{"header", ToJson(s.header())},
          {"x_c", s.x_c()},
          {"z_xc", s.z_xc()},
          {"y_c", s.y_c()},
          {"z_yc", s.z_yc()},
          {"flatness_rms_mm", s.flatness_rms_mm()}};
}
nlohmann::json ToJson(const msg::CalibrationControl& s) {
  return {{"header", ToJson(s.header())},
          {"command", NameOrValue(kControlCommandNames, s.command())},
          {"method", Text(s.method().to_string())},
          {"scale_model", Text(s.scale_model().to_string())},
          {"trajectory", Text(s.trajectory().to_string())}};
}
nlohmann::json ToJson(const msg::HandEyeCalibration& s) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    rows.push_back({s.matrix()[4 * r], s.matrix()[4 * r + 1], s.matrix()[4 * r + 2], s.matrix()[4 * r + 3]});
  }
  const auto& q = s.quaternion_wxyz();
  const Eigen::Matrix3d R = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
  nlohmann::json rotation = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rotation.push_back({R(r, 0), R(r, 1), R(r, 2)});
  nlohmann::json j{{"header", ToJson(s.header())},
                   {"complete", s.complete()},
                   {"tracked", s.tracked()},
                   {"rotation", rotation},
                   {"method", Text(s.method().to_string())},
                   {"matrix", rows},
                   {"quaternion_wxyz", s.quaternion_wxyz()},
                   {"translation_mm", Array(s.translation_mm())},
                   {"scale", Array(s.scale())},
                   {"frames_used", s.frames_used()},
                   {"mean_residual_mm", s.mean_residual_mm()},
                   {"leave_one_out_mean_mm", s.leave_one_out_mean_mm()},
                   {"predicted_tre_mm", s.predicted_tre_mm()},
                   {"rotation_bound90_deg", s.rotation_bound90_deg()}};
  if (s.has_tool_offset()) j["tool_offset_mm"] = Array(s.tool_offset_mm());
  return j;
}
nlohmann::json ToJson(const msg::CalibrationProgress& s) {
  return {{"header", ToJson(s.header())},
          {"pairs", s.pairs()},
          {"observations", s.observations()},
          {"pairs_expected", s.pairs_expected()},
          {"mean_residual_mm", s.mean_residual_mm()},
          {"message", Text(s.message().to_string())}};
}
nlohmann::json ToJson(const msg::CalibrationHealth& s) {
  return {{"header", ToJson(s.header())},
          {"last_error_mm", s.last_error_mm()},
          {"running_error_mm", s.running_error_mm()},
          {"window", s.window()},
          {"threshold_mm", s.threshold_mm()},
          {"alarm", s.alarm()},
          {"tracking", NameOrValue(kTrackingStatusNames, s.tracking())},
          {"prequential_error_mm",
           s.prequential_error_mm() < 0 ? nlohmann::json(nullptr) : nlohmann::json(s.prequential_error_mm())},
          {"predicted_error_mm", s.predicted_error_mm()},
          {"drift_rate_mm_per_h", Array(s.drift_rate_mm_per_h())},
          {"drift_rate_sigma_mm_per_h", s.drift_rate_sigma_mm_per_h()},
          {"message", Text(s.message().to_string())}};
}

}  // namespace octcal::dds
