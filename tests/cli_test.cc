// End-to-end tests of the `octcal` command line: real processes, real files.

#include <cstdio>
#include <algorithm>
#include <cstdlib>
#include <sys/wait.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/io/dataset.h"
#include "common/io/nrrd.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;

struct CommandResult {
  int exit_code = -1;
  std::string out, err;
};

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           (std::string("octcal_cli_test_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CommandResult Octcal(const std::string& args) {
    const std::string out = (dir_ / "stdout.txt").string(), err = (dir_ / "stderr.txt").string();
    const std::string command = std::string(OCTCAL_BINARY) + " " + args + " >" + out + " 2>" + err;
    const int status = std::system(command.c_str());
    CommandResult r;
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    r.out = Slurp(out);
    r.err = Slurp(err);
    return r;
  }
  static std::string Slurp(const std::string& file) {
    std::ifstream in(file);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  fs::path dir_;
};

TEST_F(CliTest, SimulateWritesADatasetAndItsTruthOutsideIt) {
  const fs::path ds = dir_ / "run";
  const CommandResult r = Octcal("simulate " + ds.string() + " --size tiny --trajectory 2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("status"), "ok");
  EXPECT_EQ(j.at("frames"), 31);
  const Dataset d = ReadDataset(ds);
  ASSERT_EQ(d.frames.size(), 31u);
  ASSERT_TRUE(d.oct.distortion);
  EXPECT_DOUBLE_EQ(d.oct.distortion->z_xc, 151.563);
  EXPECT_EQ(ReadNrrd(d.VolumePath(30)).geometry().nx, 128);
  EXPECT_FALSE(fs::exists(ds / "run.truth.json"));
  const nlohmann::json truth = nlohmann::json::parse(Slurp((dir_ / "run.truth.json").string()));
  EXPECT_EQ(truth.at("frames").size(), 31u);
  EXPECT_EQ(truth.at("X_RO").at("matrix").size(), 4u);
}

TEST_F(CliTest, SimulateWithPosesAndBallAndPreview) {
  const fs::path ds = dir_ / "poses";
  const CommandResult r = Octcal("simulate " + ds.string() +
                       " --size tiny --trajectory random --frames 4 --poses --ball --preview "
                       "--dataset-distortion none");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const Dataset d = ReadDataset(ds);
  EXPECT_TRUE(d.HasPoses());
  EXPECT_FALSE(d.oct.distortion);
  EXPECT_TRUE(fs::exists(ds / "preview_enface.png"));
  const nlohmann::json truth = nlohmann::json::parse(Slurp((dir_ / "poses.truth.json").string()));
  EXPECT_TRUE(truth.at("frames").at(0).contains("p_Ball_O_mm"));
}

TEST_F(CliTest, DistortionCalibrateRecoversTheSimulatedScanner) {
  std::ofstream(dir_ / "scanner.json") << R"({"x_c": 1.4, "z_xc": 120.0, "y_c": 1.2, "z_yc": 380.0})";
  const fs::path slides = dir_ / "slides";
  ASSERT_EQ(Octcal("simulate " + slides.string() + " --scene slide --frames 2 --size small "
                   "--scanner-distortion " + (dir_ / "scanner.json").string()).exit_code, 0);
  const CommandResult r = Octcal("distortion-calibrate " + (slides / "slide_000.nrrd").string() + " " +
                       (slides / "slide_001.nrrd").string() + " --json --out " +
                       (dir_ / "model.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("status"), "ok");
  // Small volumes (5 µm depth samples): pivot distances within 5 % as for full size.
  EXPECT_NEAR(j.at("z_xc").get<double>(), 120.0, 6.0);
  EXPECT_NEAR(j.at("z_yc").get<double>(), 380.0, 19.0);
  EXPECT_LT(j.at("flatness_rms_mm").get<double>(), 0.001);
  EXPECT_DOUBLE_EQ(ReadFanModel(dir_ / "model.json").z_xc, j.at("z_xc").get<double>());
}

TEST_F(CliTest, FailuresExitNonZeroWithOneLineOnStderr) {
  CommandResult r = Octcal("distortion-calibrate " + (dir_ / "missing.nrrd").string());
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("missing.nrrd"), std::string::npos) << r.err;

  std::ofstream(dir_ / "bad.nrrd") << "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\n"
                                      "spacings: 0.1 0.1 0.1\nencoding: raw\n\nabc";
  r = Octcal("distortion-calibrate " + (dir_ / "bad.nrrd").string() + " --json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("raw data has 3 bytes"), std::string::npos) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_NE(j.at("status").get<std::string>().find("bad.nrrd"), std::string::npos);

  r = Octcal("simulate");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("OUT_DIR is required"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace octcal
