#include "common/io/dataset.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "common/io/input_error.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;

class DatasetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           (std::string("octcal_dataset_test_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ofstream(dir_ / "a.nrrd") << "x";
    std::ofstream(dir_ / "b.nrrd") << "x";
  }
  void TearDown() override { fs::remove_all(dir_); }

  void WriteJson(const std::string& text) { std::ofstream(dir_ / "dataset.json") << text; }

  void ExpectRefused(const std::string& what) {
    try {
      ReadDataset(dir_);
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  }

  fs::path dir_;
};

TEST_F(DatasetTest, RoundTripsBothFrameForms) {
  Dataset d;
  d.oct.distortion = FanModel::Paper();
  d.oct.insertion_direction = "-y";
  d.oct.needle_diameter_mm = 0.31;
  DatasetFrame a;
  a.volume = "a.nrrd";
  a.robot_position_mm = Eigen::Vector3d(1, 2, 3);
  a.extra["note"] = "kept";
  DatasetFrame b;
  b.volume = "b.nrrd";
  b.robot_pose =
      RobotPose{Eigen::Vector3d(4, 5, 6), Eigen::Quaterniond(Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitZ()))};
  d.frames = {a, b};
  WriteDataset(d, dir_);

  const Dataset r = ReadDataset(dir_);
  ASSERT_TRUE(r.oct.distortion);
  EXPECT_DOUBLE_EQ(r.oct.distortion->z_yc, 428.541);
  EXPECT_EQ(r.oct.insertion_direction.value(), "-y");
  ASSERT_EQ(r.frames.size(), 2u);
  EXPECT_EQ(r.frames[0].robot_position_mm.value(), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(r.frames[0].extra.at("note"), "kept");
  ASSERT_TRUE(r.frames[1].robot_pose);
  EXPECT_TRUE(r.frames[1].robot_pose->rotation.isApprox(b.robot_pose->rotation, 1e-15));
  EXPECT_FALSE(r.HasPoses());
  EXPECT_EQ(r.VolumePath(1), dir_ / "b.nrrd");
}

TEST_F(DatasetTest, DistortionIsOptionalAndExtraKeysAreIgnored) {
  WriteJson(R"({"oct": {"vendor": "x"}, "whatever": 1,
               "frames": [{"volume": "a.nrrd", "robot_position_mm": [0, 0, 0], "t": 3}]})");
  const Dataset r = ReadDataset(dir_);
  EXPECT_FALSE(r.oct.distortion);
  EXPECT_FALSE(r.oct.insertion_direction);
}

TEST_F(DatasetTest, RefusesMissingFolderAndFile) {
  try {
    ReadDataset(dir_ / "nope");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("is not a folder"), std::string::npos);
  }
  ExpectRefused("has no dataset.json");
}

TEST_F(DatasetTest, RefusesInvalidJson) {
  WriteJson("{ frames: ");
  ExpectRefused("is not valid JSON");
}

// A number beyond double is not a parse error to nlohmann::json but an out_of_range, which used
// to escape as that (found by fuzz/dataset_fuzzer and fuzz/state_fuzzer).
TEST_F(DatasetTest, RefusesANumberBeyondDoubleAsInvalidJson) {
  WriteJson(R"({"frames": [{"volume": "a.nrrd", "robot_position_mm": [12.9E9739976, 0, 0]}]})");
  ExpectRefused("is not valid JSON");
}

TEST_F(DatasetTest, RefusesMissingVolumeFile) {
  WriteJson(R"({"frames": [{"volume": "missing.nrrd", "robot_position_mm": [0, 0, 0]}]})");
  ExpectRefused("frames[0]: volume file");
}

TEST_F(DatasetTest, RefusesMalformedFrames) {
  WriteJson(R"({"frames": [{"volume": "a.nrrd", "robot_position_mm": [0, 0]}]})");
  ExpectRefused("\"robot_position_mm\" must be an array of 3 numbers");
  WriteJson(R"({"frames": [{"volume": "a.nrrd"}]})");
  ExpectRefused("needs exactly one of");
  WriteJson(R"({"frames": [{"robot_position_mm": [0, 0, 0]}]})");
  ExpectRefused("missing string \"volume\"");
  WriteJson(R"({"frames": [{"volume": "a.nrrd",
      "robot_pose": {"position_mm": [0, 0, 0], "quaternion_wxyz": [2, 0, 0, 0]}}]})");
  ExpectRefused("not a unit quaternion");
  WriteJson(R"({"frames": []})");
  ExpectRefused("\"frames\" is empty");
  WriteJson(R"({"oct": {}})");
  ExpectRefused("missing array \"frames\"");
}

TEST_F(DatasetTest, RefusesBadOctSection) {
  WriteJson(R"({"oct": {"distortion": {"x_c": 1, "z_xc": 100, "y_c": 1}},
               "frames": [{"volume": "a.nrrd", "robot_position_mm": [0, 0, 0]}]})");
  ExpectRefused("oct.distortion: missing \"z_yc\"");
  WriteJson(R"({"oct": {"insertion_direction": "up"},
               "frames": [{"volume": "a.nrrd", "robot_position_mm": [0, 0, 0]}]})");
  ExpectRefused("insertion_direction");
}

TEST_F(DatasetTest, ReadsDistortionFileInBothForms) {
  std::ofstream(dir_ / "d.json") << R"({"x_c": 1.5, "z_xc": 150, "y_c": 1.0, "z_yc": 400,
                                        "flatness_rms_mm": 0.001})";
  EXPECT_DOUBLE_EQ(ReadFanModel(dir_ / "d.json").z_xc, 150.0);
  std::ofstream(dir_ / "ds.json") << R"({"oct": {"distortion": {"x_c": 1.5, "z_xc": 150,
                                        "y_c": 1.0, "z_yc": 401}}})";
  EXPECT_DOUBLE_EQ(ReadFanModel(dir_ / "ds.json").z_yc, 401.0);
}

TEST(DatasetRealDataTest, ReadsTheHexapodDataset) {
  const fs::path folder = fs::path(OCTCAL_SHARED_DATA_DIR) / "hexapod-needle-oct";
  if (!fs::exists(folder)) GTEST_SKIP() << "real data not found at " << folder;
  const Dataset d = ReadDataset(folder);
  EXPECT_EQ(d.frames.size(), 400u);
  EXPECT_TRUE(d.HasPoses());
  EXPECT_FALSE(d.oct.distortion);
  EXPECT_TRUE(d.frames[1].extra.contains("hexapod_uvw_deg"));
}

}  // namespace
}  // namespace octcal
