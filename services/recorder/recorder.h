#pragma once

/// @file
/// The recorder service: writes every sample of octcal's topics (or a chosen few) to a session
/// file as it arrives, with its topic, type and times (session_file.h). Samples are written on
/// the listener threads, so a slow disk holds the writers back through the reliable protocol
/// rather than samples piling up in memory (and so does compression, on the same threads).
///
/// Subscribes: every octcal topic (volumes too, unless told not to).

#include <memory>
#include <string>
#include <vector>

#include "idl/session_file.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"

namespace octcal {

struct RecorderOptions {
  dds::NodeOptions node;
  std::string out;                  ///< Session file.
  std::vector<std::string> topics;  ///< Empty = all.
  bool volumes = true;              ///< Record octcal/oct/volume (64 MiB each at full size).
  /// zstd level of samples ≥ 4 KiB (volumes), 0 = none: docs/streaming.md measures the levels.
  int zstd_level = 1;

  bool IsValid(std::string* error) const;
};

class Recorder {
 public:
  explicit Recorder(const RecorderOptions& options);
  ~Recorder();
  int Run();
  void Stop();

 private:
  RecorderOptions options_;
  dds::WorkQueue queue_;
  SessionWriter writer_;
  dds::Node node_;
  std::vector<std::shared_ptr<void>> readers_;
};

}  // namespace octcal
