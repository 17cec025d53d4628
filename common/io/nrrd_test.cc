#include "common/io/nrrd.h"

#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "common/io/input_error.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;

class NrrdTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("octcal_nrrd_test_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Writes a NRRD file by hand: the header lines, a blank line, then `data`.
  fs::path WriteRaw(const std::string& name, const std::string& header_fields, const std::string& data) {
    const fs::path file = dir_ / name;
    std::ofstream out(file, std::ios::binary);
    out << "NRRD0004\n" << header_fields << "\n" << data;
    return file;
  }

  // Expects ReadNrrd to throw an InputError whose message names the file and contains `what`.
  void ExpectRefused(const fs::path& file, const std::string& what) {
    try {
      ReadNrrd(file);
      ADD_FAILURE() << "no error for " << file;
    } catch (const InputError& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(file.string()), std::string::npos) << message;
      EXPECT_NE(message.find(what), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << "one line: " << message;
    }
  }

  fs::path dir_;
};

Volume RandomVolume(VoxelType type, const VolumeGeometry& g) {
  Volume v(type, g);
  std::mt19937 rng(7);
  for (std::size_t b = 0; b < v.byte_size(); ++b) v.bytes()[b] = static_cast<std::uint8_t>(rng());
  if (type == VoxelType::kFloat32) {  // random bytes may spell NaNs, which never compare equal
    float* f = v.data<float>();
    for (std::size_t n = 0; n < v.voxel_count(); ++n) f[n] = static_cast<float>(n % 1000) * 0.5f;
  }
  return v;
}

TEST_F(NrrdTest, RoundTripsEveryTypeAndEncoding) {
  const VolumeGeometry g{6, 4, 9, 0.0059, 0.0242, 0.00254};
  for (VoxelType type : {VoxelType::kUint8, VoxelType::kUint16, VoxelType::kFloat32}) {
    for (NrrdEncoding enc : {NrrdEncoding::kRaw, NrrdEncoding::kGzip}) {
      const Volume v = RandomVolume(type, g);
      const fs::path file = dir_ / "v.nrrd";
      WriteNrrd(v, file, enc);
      const Volume back = ReadNrrd(file);
      EXPECT_EQ(back.type(), type);
      EXPECT_EQ(back.geometry(), g);
      ASSERT_EQ(back.byte_size(), v.byte_size());
      EXPECT_EQ(0, std::memcmp(back.bytes(), v.bytes(), v.byte_size())) << ToString(type);
      const NrrdHeader header = ReadNrrdHeader(file);
      EXPECT_EQ(header.geometry, g);
    }
  }
}

TEST_F(NrrdTest, LabelsGiveTheAxisOrder) {
  // 2 (x) × 3 (y) × 4 (z) stored y fastest, then z, then x: value = 100x + 10y + z.
  std::string data;
  for (int x = 0; x < 2; ++x)
    for (int z = 0; z < 4; ++z)
      for (int y = 0; y < 3; ++y) data.push_back(static_cast<char>(100 * x + 10 * y + z));
  const fs::path file = WriteRaw("perm.nrrd",
                                 "type: uint8\ndimension: 3\nsizes: 3 4 2\n"
                                 "spacings: 0.2 0.3 0.1\nlabels: \"y\" \"z\" \"x\"\n"
                                 "encoding: raw\n",
                                 data);
  const Volume v = ReadNrrd(file);
  EXPECT_EQ(v.geometry().nx, 2);
  EXPECT_EQ(v.geometry().ny, 3);
  EXPECT_EQ(v.geometry().nz, 4);
  EXPECT_DOUBLE_EQ(v.geometry().dx_mm, 0.1);
  EXPECT_DOUBLE_EQ(v.geometry().dy_mm, 0.2);
  EXPECT_DOUBLE_EQ(v.geometry().dz_mm, 0.3);
  for (int x = 0; x < 2; ++x)
    for (int y = 0; y < 3; ++y)
      for (int z = 0; z < 4; ++z) EXPECT_EQ(v.ValueAt(x, y, z), 100 * x + 10 * y + z);
}

TEST_F(NrrdTest, WithoutLabelsTheOrderIsZxy) {
  const fs::path file = WriteRaw("nolabels.nrrd",
                                 "type: uchar\ndimension: 3\nsizes: 2 1 1\n"
                                 "spacings: 0.1 0.1 0.1\nencoding: raw\n",
                                 std::string("\x01\x02", 2));
  const Volume v = ReadNrrd(file);
  EXPECT_EQ(v.geometry().nz, 2);
  EXPECT_EQ(v.ValueAt(0, 0, 1), 2.0);
}

const char* kGoodFields = "dimension: 3\nsizes: 2 2 2\nspacings: 0.1 0.1 0.1\nencoding: raw\n";

TEST_F(NrrdTest, RefusesMissingFile) { ExpectRefused(dir_ / "absent.nrrd", "no such file"); }

TEST_F(NrrdTest, RefusesNonNrrd) {
  const fs::path file = dir_ / "text.nrrd";
  std::ofstream(file) << "hello\n";
  ExpectRefused(file, "NRRD");
}

TEST_F(NrrdTest, RefusesTruncatedData) {
  ExpectRefused(WriteRaw("short.nrrd", std::string("type: uint8\n") + kGoodFields, std::string(5, 'a')),
                "raw data has 5 bytes but sizes and type need 8");
}

TEST_F(NrrdTest, RefusesTooMuchData) {
  ExpectRefused(WriteRaw("long.nrrd", std::string("type: uint8\n") + kGoodFields, std::string(12, 'a')),
                "raw data has 12 bytes but sizes and type need 8");
}

TEST_F(NrrdTest, RefusesTruncatedGzip) {
  Volume v = RandomVolume(VoxelType::kUint8, {8, 8, 64, 0.1, 0.1, 0.01});
  const fs::path file = dir_ / "gz.nrrd";
  WriteNrrd(v, file, NrrdEncoding::kGzip);
  fs::resize_file(file, fs::file_size(file) - 40);
  ExpectRefused(file, "gzip data");
}

TEST_F(NrrdTest, RefusesUnsupportedType) {
  ExpectRefused(
      WriteRaw("double.nrrd", std::string("type: double\nendian: little\n") + kGoodFields, std::string(64, 'a')),
      "unsupported type \"double\"");
}

TEST_F(NrrdTest, RefusesWrongDimension) {
  ExpectRefused(WriteRaw("2d.nrrd",
                         "type: uint8\ndimension: 2\nsizes: 2 2\nspacings: 0.1 0.1\n"
                         "encoding: raw\n",
                         std::string(4, 'a')),
                "dimension is 2, expected 3");
}

TEST_F(NrrdTest, RefusesMissingFields) {
  ExpectRefused(WriteRaw("nosizes.nrrd", "type: uint8\ndimension: 3\nencoding: raw\n", "abcd"),
                "cannot read NRRD header");
  ExpectRefused(
      WriteRaw("nospacing.nrrd", "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n", std::string(8, 'a')),
      "spacing of axis z is missing or NaN");
}

TEST_F(NrrdTest, RefusesBadSpacings) {
  ExpectRefused(WriteRaw("neg.nrrd",
                         "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.1 -0.1 0.1\n"
                         "encoding: raw\n",
                         std::string(8, 'a')),
                "spacing of axis x is -0.1");
  ExpectRefused(WriteRaw("zero.nrrd",
                         "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.1 0.1 0\n"
                         "encoding: raw\n",
                         std::string(8, 'a')),
                "axis 2 spacing (0) invalid");
  ExpectRefused(WriteRaw("nan.nrrd",
                         "type: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.1 nan 0.1\n"
                         "encoding: raw\n",
                         std::string(8, 'a')),
                "spacing of axis x is missing or NaN");
}

TEST_F(NrrdTest, RefusesAbsurdSizesBeforeAllocating) {
  // 10^6 samples per axis would be 10^18 bytes: refused from the header alone.
  ExpectRefused(WriteRaw("huge.nrrd",
                         "type: uint8\ndimension: 3\nsizes: 1000000 1000000 1000000\n"
                         "spacings: 0.1 0.1 0.1\nencoding: raw\n",
                         "abc"),
                "size of axis z is 1000000");
}

TEST_F(NrrdTest, RefusesBadLabels) {
  ExpectRefused(WriteRaw("lab.nrrd", std::string("type: uint8\n") + kGoodFields + "labels: \"z\" \"x\" \"q\"\n",
                         std::string(8, 'a')),
                "label \"q\"");
  ExpectRefused(WriteRaw("dup.nrrd", std::string("type: uint8\n") + kGoodFields + "labels: \"z\" \"x\" \"x\"\n",
                         std::string(8, 'a')),
                "appears twice");
}

TEST_F(NrrdTest, RefusesUnsupportedEncoding) {
  ExpectRefused(WriteRaw("ascii.nrrd",
                         "type: uint8\ndimension: 3\nsizes: 2 1 1\nspacings: 0.1 0.1 0.1\n"
                         "encoding: ascii\n",
                         "1 2\n"),
                "unsupported encoding");
}

TEST(NrrdRealDataTest, ReadsTheHexapodFixture) {
  const fs::path file = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct/frame_000.nrrd";
  if (!fs::exists(file)) GTEST_SKIP() << "real data not found at " << file;
  const Volume v = ReadNrrd(file);
  EXPECT_EQ(v.type(), VoxelType::kUint8);
  EXPECT_EQ(v.geometry().nz, 512);
  EXPECT_EQ(v.geometry().nx, 64);
  EXPECT_EQ(v.geometry().ny, 64);
  EXPECT_NEAR(v.geometry().dz_mm, 3.0 / 512, 1e-12);
  double sum = 0.0;
  for (std::size_t n = 0; n < v.voxel_count(); ++n) sum += v.bytes()[n];
  EXPECT_GT(sum, 0.0);  // the needle is in there
}

}  // namespace
}  // namespace octcal
