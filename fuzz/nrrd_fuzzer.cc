// The NRRD reader (common/io/nrrd.h) on arbitrary file content: a volume comes back whose bytes
// are the ones its geometry needs, or an InputError naming the file; nothing else.

#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "common/io/input_error.h"
#include "common/io/nrrd.h"
#include "fuzz/memory_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static octcal::fuzz::MemoryFile file("nrrd");
  const std::filesystem::path& path = file.Hold(data, size);
  try {
    const octcal::NrrdHeader header = octcal::ReadNrrdHeader(path);
    const octcal::Volume volume = octcal::ReadNrrd(path);
    if (volume.type() != header.type ||
        volume.byte_size() != header.geometry.voxel_count() * octcal::BytesPerVoxel(header.type)) {
      std::abort();  // the data read does not match the header checked
    }
  } catch (const octcal::InputError&) {
  }
  return 0;
}
