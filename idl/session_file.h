#pragma once

/// @file
/// Session recordings (design.md §3): a Protobuf container (idl/session.proto) of DDS samples as
/// CDR bytes with their topic, type and times — length-delimited Record messages, one Start
/// first. Written by the recorder service, read by `octcal replay`.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>

#include <google/protobuf/io/zero_copy_stream_impl.h>

#include "session.pb.h"

namespace octcal {

inline constexpr const char* kSessionFormat = "octcal session 1";

class SessionWriter {
 public:
  /// Creates (truncates) `file`. Throws std::runtime_error naming it when it cannot.
  SessionWriter(const std::filesystem::path& file, int domain_id);
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  /// Thread-safe. Throws std::runtime_error when the disk refuses it.
  void Append(const std::string& topic, const std::string& type, std::uint64_t receive_time_ns,
              std::uint64_t source_time_ns, const std::string& cdr);
  /// Writes what is buffered to the file.
  void Flush();
  std::uint64_t samples() const { return samples_; }

 private:
  std::filesystem::path file_;
  int fd_ = -1;
  std::mutex mutex_;
  std::unique_ptr<google::protobuf::io::FileOutputStream> stream_;
  std::uint64_t samples_ = 0;
};

class SessionReader {
 public:
  /// Throws std::runtime_error naming the file when it cannot be opened or is not a session.
  explicit SessionReader(const std::filesystem::path& file);
  ~SessionReader();
  SessionReader(const SessionReader&) = delete;
  SessionReader& operator=(const SessionReader&) = delete;

  const session::Start& start() const { return start_; }
  /// The next sample; false at the end. Throws std::runtime_error on a truncated or corrupt record.
  bool Next(session::Sample* sample);

 private:
  std::filesystem::path file_;
  int fd_ = -1;
  std::unique_ptr<google::protobuf::io::FileInputStream> stream_;
  session::Start start_;
  std::uint64_t read_ = 0;
};

}  // namespace octcal
