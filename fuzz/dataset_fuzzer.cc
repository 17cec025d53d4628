// The dataset reader (common/io/dataset.h) on an arbitrary dataset.json in a folder that holds
// three small frame volumes: a Dataset whose frames all name existing files, or an InputError.
// The same file is read as a distortion FILE (ReadFanModel), and every frame volume inside the
// folder as a NRRD header, as `octcal calibrate` would next.

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "common/io/dataset.h"
#include "common/io/input_error.h"
#include "common/io/nrrd.h"

namespace {

namespace fs = std::filesystem;

// A folder of this process with frame_000.nrrd … frame_002.nrrd (4 × 3 × 2 uint8 voxels).
const fs::path& Folder() {
  static const fs::path folder = [] {
    const fs::path f = fs::temp_directory_path() / ("octcal-dataset-fuzzer-" + std::to_string(getpid()));
    fs::create_directories(f);
    octcal::VolumeGeometry g;
    g.nz = 4;
    g.nx = 3;
    g.ny = 2;
    g.dz_mm = g.dx_mm = g.dy_mm = 0.01;
    for (int i = 0; i < 3; ++i) {
      octcal::WriteNrrd(octcal::Volume(octcal::VoxelType::kUint8, g), f / ("frame_00" + std::to_string(i) + ".nrrd"),
                        i == 0 ? octcal::NrrdEncoding::kRaw : octcal::NrrdEncoding::kGzip);
    }
    std::atexit([] { fs::remove_all(Folder()); });
    return f;
  }();
  return folder;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const fs::path& folder = Folder();
  const fs::path json = folder / "dataset.json";
  {
    std::ofstream out(json, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const octcal::Dataset dataset = octcal::ReadDataset(folder);
    if (dataset.frames.empty()) std::abort();  // documented: an empty "frames" is refused
    for (std::size_t f = 0; f < dataset.frames.size(); ++f) {
      const octcal::DatasetFrame& frame = dataset.frames[f];
      if (frame.robot_position_mm.has_value() == frame.robot_pose.has_value()) std::abort();  // exactly one
      const fs::path volume = fs::weakly_canonical(dataset.VolumePath(f));
      // Only the folder's own files: a frame may name any path, the fuzzer reads no others.
      if (volume.parent_path() == fs::canonical(folder)) {
        try {
          octcal::ReadNrrdHeader(volume);
        } catch (const octcal::InputError&) {
        }
      }
    }
  } catch (const octcal::InputError&) {
  }
  try {
    octcal::ReadFanModel(json);
  } catch (const octcal::InputError&) {
  }
  return 0;
}
