// The session file reader (idl/session_file.h) on arbitrary file content, read record by record
// to the end as `octcal replay` does: samples come back with their CDR plain (at most
// kMaxSessionSampleBytes), or a std::runtime_error naming the file and the record.

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

#include "fuzz/memory_file.h"
#include "idl/session_file.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static octcal::fuzz::MemoryFile file("session");
  const std::filesystem::path& path = file.Hold(data, size);
  try {
    octcal::SessionReader reader(path);
    octcal::session::Sample sample;
    std::uint64_t samples = 0;
    while (reader.Next(&sample)) {
      ++samples;
      if (sample.has_cdr_zstd() || sample.cdr().size() > octcal::kMaxSessionSampleBytes) std::abort();
      if (reader.records() != samples + 1) std::abort();  // the Start, then one record per sample
    }
  } catch (const std::runtime_error&) {
  }
  return 0;
}
