#include "common/volume/volume.h"

#include <gtest/gtest.h>

namespace octcal {
namespace {

VolumeGeometry Small() { return VolumeGeometry{4, 3, 5, 0.01, 0.02, 0.003}; }

TEST(VolumeTest, LayoutIsDepthFastest) {
  Volume v(VoxelType::kUint16, Small());
  EXPECT_EQ(v.byte_size(), 4u * 3u * 5u * 2u);
  EXPECT_EQ(v.Offset(0, 0, 1), 1u);
  EXPECT_EQ(v.Offset(1, 0, 0), 5u);
  EXPECT_EQ(v.Offset(0, 1, 0), 20u);
  v.data<std::uint16_t>()[v.Offset(2, 1, 3)] = 777;
  EXPECT_EQ(v.ValueAt(2, 1, 3), 777.0);
}

TEST(VolumeTest, BScanSharesMemoryWithAScanPerRow) {
  Volume v(VoxelType::kUint8, Small());
  cv::Mat b = v.BScan(2);
  ASSERT_EQ(b.rows, 4);
  ASSERT_EQ(b.cols, 5);
  b.at<std::uint8_t>(3, 4) = 9;  // A-scan i = 3, depth k = 4
  EXPECT_EQ(v.ValueAt(3, 2, 4), 9.0);
  EXPECT_THROW(v.BScan(3), std::out_of_range);
  EXPECT_THROW(v.BScan(-1), std::out_of_range);
}

// Adopting a buffer keeps its memory (no copy), a wrong size is refused before anything moves,
// and the bytes can be handed back.
TEST(VolumeTest, AdoptsAndReleasesABufferWithoutCopying) {
  std::vector<std::uint8_t> bytes(4 * 3 * 5, 3);
  const std::uint8_t* memory = bytes.data();
  std::vector<std::uint8_t> wrong(7, 1);
  EXPECT_THROW(Volume(VoxelType::kUint8, Small(), std::move(wrong)), std::invalid_argument);
  EXPECT_EQ(wrong.size(), 7u);  // still the caller's
  Volume v(VoxelType::kUint8, Small(), std::move(bytes));
  EXPECT_EQ(v.bytes(), memory);
  EXPECT_EQ(v.ValueAt(3, 2, 4), 3.0);
  const std::vector<std::uint8_t> back = v.ReleaseBytes();
  EXPECT_EQ(back.data(), memory);
  EXPECT_TRUE(v.empty());
}

// A view reads the caller's voxels in place and refuses to write them; copying it copies the
// voxels into a volume of its own.
TEST(VolumeTest, ViewReadsVoxelsInPlaceAndCopiesOwn) {
  std::vector<std::uint8_t> bytes(4 * 3 * 5 * 2, 0);
  reinterpret_cast<std::uint16_t*>(bytes.data())[(1 * 4 + 2) * 5 + 3] = 513;
  EXPECT_THROW(Volume::View(VoxelType::kUint16, Small(), bytes.data(), bytes.size() - 2), std::invalid_argument);
  EXPECT_THROW(Volume::View(VoxelType::kUint16, Small(), nullptr, bytes.size()), std::invalid_argument);
  const Volume view = Volume::View(VoxelType::kUint16, Small(), bytes.data(), bytes.size());
  EXPECT_TRUE(view.is_view());
  EXPECT_EQ(view.bytes(), bytes.data());
  EXPECT_EQ(view.byte_size(), bytes.size());
  EXPECT_EQ(view.ValueAt(2, 1, 3), 513.0);
  EXPECT_EQ(view.BScan(1).at<std::uint16_t>(2, 3), 513);
  EXPECT_EQ(view.data<std::uint16_t>(), reinterpret_cast<const std::uint16_t*>(bytes.data()));

  Volume copy = view;
  EXPECT_FALSE(copy.is_view());
  EXPECT_NE(copy.bytes(), bytes.data());
  copy.data<std::uint16_t>()[0] = 7;  // its own voxels
  EXPECT_EQ(bytes[0], 0);
  EXPECT_EQ(copy.ValueAt(2, 1, 3), 513.0);

  Volume writable_view = Volume::View(VoxelType::kUint8, Small(), bytes.data(), 4 * 3 * 5);
  EXPECT_THROW(writable_view.bytes(), std::logic_error);
  EXPECT_THROW(writable_view.data<std::uint8_t>(), std::logic_error);
  EXPECT_THROW(writable_view.BScan(0), std::logic_error);
  EXPECT_THROW(writable_view.ReleaseBytes(), std::logic_error);
}

TEST(VolumeTest, TypedAccessChecksType) {
  Volume v(VoxelType::kFloat32, Small());
  EXPECT_NO_THROW(v.data<float>());
  EXPECT_THROW(v.data<std::uint8_t>(), std::logic_error);
}

TEST(VolumeTest, RejectsInvalidGeometryBeforeAllocating) {
  VolumeGeometry g = Small();
  g.nx = 1000000;
  std::string error;
  EXPECT_FALSE(g.IsValid(&error));
  EXPECT_NE(error.find("Nx"), std::string::npos);
  EXPECT_THROW(Volume(VoxelType::kUint8, g), std::invalid_argument);

  g = Small();
  g.nx = g.ny = g.nz = 16000;  // each axis fine, total 4e12 voxels is not
  EXPECT_FALSE(g.IsValid(&error));
  EXPECT_NE(error.find("voxels"), std::string::npos);

  g = Small();
  g.dy_mm = std::nan("");
  EXPECT_FALSE(g.IsValid(&error));
  EXPECT_NE(error.find("dy"), std::string::npos);
  g.dy_mm = -0.1;
  EXPECT_FALSE(g.IsValid(&error));
  g = Small();
  g.nz = 0;
  EXPECT_FALSE(g.IsValid(&error));
}

TEST(VolumeTest, ToUint8MapsRangeLinearly) {
  Volume v(VoxelType::kFloat32, Small());
  v.data<float>()[0] = 0.5f;
  v.data<float>()[1] = 2.0f;
  v.data<float>()[2] = -1.0f;
  const Volume u = v.ToUint8(0.0, 1.0);
  EXPECT_NEAR(u.ValueAt(0, 0, 0), 128.0, 1.0);
  EXPECT_EQ(u.ValueAt(0, 0, 1), 255.0);
  EXPECT_EQ(u.ValueAt(0, 0, 2), 0.0);
}

}  // namespace
}  // namespace octcal
