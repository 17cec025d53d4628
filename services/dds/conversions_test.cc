// The volume's type support and its conversions: what Fast DDS needs for data sharing, and the
// refusal of a volume larger than the type carries.

#include "services/dds/conversions.h"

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

}  // namespace
}  // namespace octcal
