// The transform estimation's state file on arbitrary content, read as the service reads it at
// start (ReadJsonFile, then CalibrationRuns::Restore, which re-solves): the restored updates, or
// an InputError (not JSON) or std::invalid_argument naming what is wrong; nothing else.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

#include "common/estimation/calibration_runs.h"
#include "common/io/dataset.h"
#include "common/io/input_error.h"
#include "fuzz/memory_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static octcal::fuzz::MemoryFile file("state");
  const std::filesystem::path& path = file.Hold(data, size);
  try {
    const nlohmann::json state = octcal::ReadJsonFile(path);
    octcal::CalibrationRuns runs{octcal::CalibrationRunsOptions()};
    runs.Restore(state);
    runs.State().dump();
  } catch (const octcal::InputError&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
