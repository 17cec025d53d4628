// The volume's type support and its conversions: what Fast DDS needs for data sharing, and the
// refusal of a volume larger than the type carries.

#include "services/dds/conversions.h"

#include <cstring>
#include <string>

#include <gtest/gtest.h>

#include "services/dds/topic_types.h"

namespace octcal {
namespace {

// Fast DDS shares a writer's pool only with a bounded type, and sizes each pool slot by the
// type's largest serialised sample: it must hold the largest volume the conversions accept.
TEST(VolumeTypeSupportTest, IsBoundedAndHoldsTheLargestVolume) {
  dds::OctVolumeTypeSupport type;
  EXPECT_TRUE(type.is_bounded());
  EXPECT_GE(type.m_typeSize, dds::kMaxVolumeBytes);
  EXPECT_LT(type.m_typeSize, dds::kMaxVolumeBytes + 4096);  // the bound, plus the header fields
}

TEST(VolumeTypeSupportTest, AFullSizeVolumeRoundTripsThroughItsSample) {
  VolumeGeometry g;
  g.nx = 512;
  g.ny = 128;
  g.nz = 1024;
  g.dx_mm = g.dy_mm = g.dz_mm = 0.005;
  std::vector<std::uint8_t> bytes(std::size_t{512} * 128 * 1024);
  for (std::size_t n = 0; n < bytes.size(); n += 4099) bytes[n] = static_cast<std::uint8_t>(n);
  const std::vector<std::uint8_t> expected = bytes;
  msg::OctVolume sample = dds::ToMsg(Volume(VoxelType::kUint8, g, std::move(bytes)), dds::MakeHeader(1, 2, 3), false);
  const std::string wire = dds::Serialize<dds::OctVolumeTypeSupport>(sample);
  const msg::OctVolume back = dds::Deserialize<dds::OctVolumeTypeSupport>(wire);
  EXPECT_EQ(back.nx(), 512);
  EXPECT_EQ(back.header().move_id(), 2u);
  EXPECT_EQ(back.data(), expected);
}

TEST(VolumeTypeSupportTest, AVolumeLargerThanTheTypeCarriesIsRefusedByName) {
  VolumeGeometry g;
  g.nx = 512;
  g.ny = 128;
  g.nz = 1025;  // float32: 4 · 512 · 128 · 1025 bytes, 512 KiB over the bound
  g.dx_mm = g.dy_mm = g.dz_mm = 0.005;
  Volume volume(VoxelType::kFloat32, g);
  try {
    dds::ToMsg(std::move(volume), dds::MakeHeader(1, 2, 3), false);
    FAIL() << "an oversize volume was converted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("larger than an OctVolume carries"), std::string::npos) << e.what();
  }
  EXPECT_GT(volume.byte_size(), dds::kMaxVolumeBytes);  // it keeps its voxels
}

// Payloads that fastcdr refuses with an exception other than NotEnoughMemoryException (a boolean
// byte of 2, an unknown encapsulation): the generated type support lets the exception out, which
// inside Fast DDS's reader ends the process (found by fuzz/estimation_sample_fuzzer). Checked, as
// every service registers its types, refuses them.
TEST(CheckedTypeSupportTest, RefusesMalformedPayloadsInsteadOfThrowing) {
  msg::RobotState state;
  state.has_rotation(true);
  std::string bad_bool = dds::Serialize<msg::RobotStatePubSubType>(state);
  // has_rotation: past the 4-byte encapsulation, the 24-byte header (u64, three u32, padded to
  // 8 for the doubles) and the three doubles of the position.
  ASSERT_EQ(bad_bool.at(4 + 24 + 24), 1);
  bad_bool[4 + 24 + 24] = 2;
  std::string bad_encapsulation = dds::Serialize<msg::RobotStatePubSubType>(state);
  bad_encapsulation[1] = 0x7f;
  for (const std::string& bytes : {bad_bool, bad_encapsulation}) {
    eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(bytes.size()));
    std::memcpy(payload.data, bytes.data(), bytes.size());
    payload.length = static_cast<std::uint32_t>(bytes.size());
    msg::RobotState out;
    msg::RobotStatePubSubType generated;
    EXPECT_THROW(generated.deserialize(&payload, &out), eprosima::fastcdr::exception::Exception);
    dds::Checked<msg::RobotStatePubSubType> checked;
    EXPECT_FALSE(checked.deserialize(&payload, &out));
    EXPECT_THROW(dds::Deserialize<msg::RobotStatePubSubType>(bytes), std::runtime_error);
  }
}

// A peer may send any bytes as a message; nlohmann::json refuses to dump a string that is not
// UTF-8, which ended `octcal echo` (found by fuzz/estimation_sample_fuzzer): such bytes become
// U+FFFD.
TEST(SampleJsonTest, AMessageThatIsNotUtf8IsShownWithReplacementCharacters) {
  msg::TipObservation tip;
  tip.message("\xff\xfe not UTF-8");
  std::string text;
  ASSERT_NO_THROW(text = dds::ToJson(tip).dump());
  EXPECT_NE(text.find("\xEF\xBF\xBD"), std::string::npos) << text;
  EXPECT_NE(text.find(" not UTF-8"), std::string::npos) << text;
}

}  // namespace
}  // namespace octcal
