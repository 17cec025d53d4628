// Writes the fuzzers' seed corpora: small valid inputs of every kind each reader takes, made with
// octcal's own writers (so they follow the formats as written), plus crops of the real OCT data
// when /work/shared/data is there. Usage: make_seeds OUT_DIR [SHARED_DATA_DIR]; writes
// OUT_DIR/<fuzzer>/*.

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "common/estimation/calibration_runs.h"
#include "common/io/dataset.h"
#include "common/io/nrrd.h"
#include "idl/session_file.h"
#include "services/dds/conversions.h"
#include "services/dds/estimation_conversions.h"
#include "services/dds/topic_types.h"

namespace {

namespace fs = std::filesystem;
using namespace octcal;

void WriteFile(const fs::path& file, const std::string& bytes) {
  fs::create_directories(file.parent_path());
  std::ofstream out(file, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error(file.string() + ": cannot write");
}

std::string ReadFile(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

Volume Speckle(VoxelType type, int nz, int nx, int ny) {
  VolumeGeometry g;
  g.nz = nz;
  g.nx = nx;
  g.ny = ny;
  g.dz_mm = 0.0025;
  g.dx_mm = 0.01;
  g.dy_mm = 0.02;
  Volume v(type, g);
  for (std::size_t i = 0; i < v.byte_size(); ++i) v.bytes()[i] = static_cast<std::uint8_t>((i * 2654435761u) >> 13);
  return v;
}

// A crop (at most 8 × 6 × 4 voxels from the middle) of a real volume.
Volume Crop(const Volume& full) {
  const VolumeGeometry& f = full.geometry();
  VolumeGeometry g = f;
  g.nz = std::min(f.nz, 8);
  g.nx = std::min(f.nx, 6);
  g.ny = std::min(f.ny, 4);
  Volume crop(full.type(), g);
  const std::size_t bpv = BytesPerVoxel(full.type());
  for (int y = 0; y < g.ny; ++y) {
    for (int x = 0; x < g.nx; ++x) {
      const std::size_t from =
          ((static_cast<std::size_t>(y + (f.ny - g.ny) / 2) * f.nx + (x + (f.nx - g.nx) / 2)) * f.nz +
           (f.nz - g.nz) / 2) *
          bpv;
      const std::size_t to = ((static_cast<std::size_t>(y) * g.nx + x) * g.nz) * bpv;
      std::copy(full.bytes() + from, full.bytes() + from + g.nz * bpv, crop.bytes() + to);
    }
  }
  return crop;
}

void NrrdSeeds(const fs::path& out, const fs::path& shared) {
  WriteNrrd(Speckle(VoxelType::kUint8, 6, 4, 3), out / "uint8_raw.nrrd", NrrdEncoding::kRaw);
  WriteNrrd(Speckle(VoxelType::kUint8, 6, 4, 3), out / "uint8_gzip.nrrd", NrrdEncoding::kGzip);
  WriteNrrd(Speckle(VoxelType::kUint16, 5, 3, 2), out / "uint16_gzip.nrrd", NrrdEncoding::kGzip);
  WriteNrrd(Speckle(VoxelType::kFloat32, 4, 3, 2), out / "float_raw.nrrd", NrrdEncoding::kRaw);
  // Another axis order and header spellings Teem reads.
  std::string permuted =
      "NRRD0004\ntype: unsigned char\ndimension: 3\nsizes: 3 4 2\nspacings: 0.01 0.005 0.02\n"
      "labels: \"x\" \"z\" \"y\"\nendian: little\nencoding: raw\n\n";
  permuted += std::string(24, '\x7f');
  WriteFile(out / "labels_xzy.nrrd", permuted);
  const fs::path real = shared / "hexapod-needle-oct" / "frame_000.nrrd";
  if (fs::exists(real)) WriteNrrd(Crop(ReadNrrd(real)), out / "real_crop_gzip.nrrd", NrrdEncoding::kGzip);
}

void DatasetSeeds(const fs::path& out, const fs::path& shared) {
  const fs::path tmp = fs::temp_directory_path() / ("octcal-seeds-" + std::to_string(getpid()));
  Dataset d;
  d.oct.distortion = FanModel{};
  d.oct.distortion->x_c = 2.5;
  d.oct.distortion->z_xc = 60.0;
  d.oct.distortion->y_c = 2.5;
  d.oct.distortion->z_yc = 58.0;
  d.oct.insertion_direction = "+y";
  DatasetFrame a;
  a.volume = "frame_000.nrrd";
  a.robot_position_mm = Eigen::Vector3d(1.0, -2.5, 30.25);
  DatasetFrame b;
  b.volume = "frame_001.nrrd";
  b.robot_position_mm = Eigen::Vector3d(1.5, -2.0, 30.0);
  b.extra["note"] = "settled";
  d.frames = {a, b};
  WriteDataset(d, tmp);
  WriteFile(out / "positions.json", ReadFile(tmp / "dataset.json"));
  DatasetFrame c;
  c.volume = "frame_002.nrrd";
  c.robot_pose = RobotPose{Eigen::Vector3d(3, 4, 5), Eigen::Quaterniond(0.9, 0.1, -0.3, 0.2).normalized()};
  d.frames = {c};
  d.oct.distortion.reset();
  WriteDataset(d, tmp);
  WriteFile(out / "poses.json", ReadFile(tmp / "dataset.json"));
  fs::remove_all(tmp);
  // The real dataset's own file, its frames cut to the three the fuzzer's folder holds.
  const fs::path real = shared / "hexapod-needle-oct" / "dataset.json";
  if (fs::exists(real)) {
    nlohmann::json j = ReadJsonFile(real);
    if (j.contains("frames") && j["frames"].is_array() && j["frames"].size() > 3) {
      j["frames"].erase(j["frames"].begin() + 3, j["frames"].end());
    }
    WriteFile(out / "real.json", j.dump(1));
  }
}

struct Samples {
  std::vector<std::string> volumes, tips, robots, controls, calibrations, distortions;
};

Samples MakeSamples() {
  Samples s;
  for (VoxelType t : {VoxelType::kUint8, VoxelType::kUint16, VoxelType::kFloat32}) {
    s.volumes.push_back(dds::Serialize<dds::OctVolumeTypeSupport>(
        dds::ToMsg(Speckle(t, 5, 3, 2), dds::MakeHeader(7, 2, 11), t == VoxelType::kUint16)));
  }
  msg::TipObservation tip;
  tip.header(dds::MakeHeader(7, 2, 11));
  tip.status(msg::TIP_OK);
  tip.message("tip found");
  tip.corrected(true);
  tip.tip_mm({1.25, 2.5, 0.75});
  tip.tip_raw_mm({1.2, 2.4, 0.8});
  tip.needle_votes(42);
  s.tips.push_back(dds::Serialize<msg::TipObservationPubSubType>(tip));
  tip.status(msg::TIP_TOUCHES_TISSUE);
  tip.message("needle touches tissue");
  s.tips.push_back(dds::Serialize<msg::TipObservationPubSubType>(tip));
  msg::RobotState robot;
  robot.header(dds::MakeHeader(7, 2));
  robot.position_mm({10.0, -3.0, 41.0});
  robot.move_count(31);
  robot.settled(true);
  s.robots.push_back(dds::Serialize<msg::RobotStatePubSubType>(robot));
  robot.has_rotation(true);
  robot.quaternion_wxyz({1.0, 0.0, 0.0, 0.0});
  robot.watch_run(true);
  s.robots.push_back(dds::Serialize<msg::RobotStatePubSubType>(robot));
  msg::CalibrationControl control;
  control.header(dds::MakeHeader(7, 0));
  control.command(msg::CONTROL_START);
  control.method("svdt");
  control.scale_model("similarity");
  control.trajectory("1");
  s.controls.push_back(dds::Serialize<msg::CalibrationControlPubSubType>(control));
  control.command(msg::CONTROL_WATCH);
  control.method("");
  control.scale_model("");
  s.controls.push_back(dds::Serialize<msg::CalibrationControlPubSubType>(control));
  FanModel m;
  m.x_c = 2.5;
  m.z_xc = 60.0;
  m.y_c = 2.5;
  m.z_yc = 58.0;
  s.distortions.push_back(dds::Serialize<msg::DistortionModelPubSubType>(dds::ToMsg(m, 0.002, dds::MakeHeader(7, 0))));
  return s;
}

// A complete calibration run and an active one, as the estimator's state file holds them.
CalibrationRuns Runs(std::uint32_t active_moves) {
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d T(12.0, -3.5, 40.0);
  CalibrationRuns runs{CalibrationRunsOptions()};
  auto feed = [&](std::uint32_t run, std::uint32_t moves, std::uint32_t fed) {
    runs.OnCommand(RunCommand{run, false, RegistrationMethod::kSvdt, std::nullopt});
    for (std::uint32_t move = 0; move < fed; ++move) {
      const Eigen::Vector3d p_O(1.5 + 0.02 * (move % 11), 1.5 + 0.02 * ((move / 3) % 7),
                                1.0 + 0.015 * ((move / 7) % 5));
      RobotReport r;
      r.run_id = run;
      r.move_id = move;
      r.position_mm = R * p_O + T;
      r.move_count = moves;
      runs.OnRobot(r);
      TipReport t;
      t.run_id = run;
      t.move_id = move;
      t.status = move == 5 ? DetectionStatus::kTouchesTissue : DetectionStatus::kOk;
      t.p_Tip_O_mm = p_O;
      runs.OnTip(t);
    }
  };
  feed(1, 12, 12);
  if (active_moves > 0) feed(2, 12, active_moves);
  return runs;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::cerr << "usage: make_seeds OUT_DIR [SHARED_DATA_DIR]\n";
    return 2;
  }
  const fs::path out = argv[1];
  const fs::path shared = argc == 3 ? fs::path(argv[2]) : fs::path();
  try {
    for (const char* fuzzer : {"nrrd_fuzzer", "dataset_fuzzer", "session_fuzzer", "state_fuzzer",
                               "volume_sample_fuzzer", "estimation_sample_fuzzer"}) {
      fs::create_directories(out / fuzzer);
    }
    NrrdSeeds(out / "nrrd_fuzzer", shared);
    DatasetSeeds(out / "dataset_fuzzer", shared);

    const Samples s = MakeSamples();
    for (std::size_t i = 0; i < s.volumes.size(); ++i) {
      WriteFile(out / "volume_sample_fuzzer" / ("volume_" + std::to_string(i)), s.volumes[i]);
    }
    auto selected = [&](char selector, const std::vector<std::string>& samples, const std::string& name) {
      for (std::size_t i = 0; i < samples.size(); ++i) {
        WriteFile(out / "estimation_sample_fuzzer" / (name + "_" + std::to_string(i)),
                  std::string(1, selector) + samples[i]);
      }
    };
    selected(0, s.tips, "tip");
    selected(1, s.robots, "robot");
    selected(2, s.controls, "control");
    const CalibrationRuns complete = Runs(0);
    const std::vector<std::string> calibration = {
        dds::Serialize<msg::HandEyeCalibrationPubSubType>(dds::ToMsg(*complete.complete()))};
    selected(3, calibration, "calibration");
    selected(4, s.distortions, "distortion");

    WriteFile(out / "state_fuzzer" / "complete.json", complete.State().dump());
    WriteFile(out / "state_fuzzer" / "complete_and_active.json", Runs(8).State().dump(1));

    const fs::path session_dir = out / "session_fuzzer";
    for (int level : {0, 3}) {
      SessionWriterOptions o;
      o.zstd_level = level;
      o.compress_from_bytes = 64;
      const fs::path file = session_dir / (level == 0 ? "plain.session" : "zstd.session");
      SessionWriter w(file, o);
      w.Append("octcal/robot/state", "octcal::msg::RobotState", 1001, 1000, s.robots[0]);
      w.Append("octcal/oct/volume", "octcal::msg::OctVolume", 2002, 2000, s.volumes[0]);
      w.Append("octcal/tip/corrected", "octcal::msg::TipObservation", 3003, 3000, s.tips[0]);
      w.Flush();
    }
  } catch (const std::exception& e) {
    std::cerr << "make_seeds: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
