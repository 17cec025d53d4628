#pragma once

/// @file
/// Session recordings (design.md §3): a Protobuf container (idl/session.proto) of DDS samples as
/// CDR bytes with their topic, type and times — length-delimited Record messages, one Start
/// first. Written by the recorder service, read by `octcal replay`, both streaming: one record
/// in memory at a time, whatever the file's size. Large samples (volumes) may be stored
/// zstd-compressed; the reader hands every sample back as plain CDR.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>

#include <google/protobuf/io/zero_copy_stream_impl.h>

#include "session.pb.h"

namespace octcal {

/// The format written; kSessionFormat1 (no compression) is still read.
inline constexpr const char* kSessionFormat = "octcal session 2";
inline constexpr const char* kSessionFormat1 = "octcal session 1";

/// The most bytes one sample's CDR may take in a session (a full-size float32 volume is 256 MiB):
/// a record or compressed frame that claims more is corrupt.
inline constexpr std::size_t kMaxSessionSampleBytes = std::size_t{512} << 20;

/// An open file descriptor, closed with its owner: also when the owner's constructor throws
/// after opening (a refused file must not leak its descriptor: found by fuzz/session_fuzzer).
class FileDescriptor {
 public:
  FileDescriptor() = default;
  ~FileDescriptor() { Reset(-1); }
  FileDescriptor(const FileDescriptor&) = delete;
  FileDescriptor& operator=(const FileDescriptor&) = delete;
  /// Closes the one held, if any, and holds `fd` (-1: none).
  void Reset(int fd);
  int get() const { return fd_; }

 private:
  int fd_ = -1;
};

struct SessionWriterOptions {
  int domain_id = 0;
  /// zstd level for samples of at least compress_from_bytes (1–19); 0 = store all plain.
  int zstd_level = 0;
  /// Smaller samples are stored plain: compressing a 100-byte robot state saves nothing.
  std::size_t compress_from_bytes = 4096;

  bool IsValid(std::string* error) const;
};

class SessionWriter {
 public:
  /// Creates (truncates) `file`. Throws std::invalid_argument on invalid options and
  /// std::runtime_error naming the file when it cannot be written.
  SessionWriter(const std::filesystem::path& file, const SessionWriterOptions& options);
  ~SessionWriter();
  SessionWriter(const SessionWriter&) = delete;
  SessionWriter& operator=(const SessionWriter&) = delete;

  /// Thread-safe. Throws std::runtime_error when the disk refuses it.
  void Append(const std::string& topic, const std::string& type, std::uint64_t receive_time_ns,
              std::uint64_t source_time_ns, const std::string& cdr);
  /// Writes what is buffered to the file.
  void Flush();
  std::uint64_t samples() const;
  /// CDR bytes appended, and what they took in the file (compressed or not).
  std::uint64_t cdr_bytes() const;
  std::uint64_t stored_bytes() const;

 private:
  std::filesystem::path file_;
  SessionWriterOptions options_;
  FileDescriptor fd_;  // before stream_: closed after it
  mutable std::mutex mutex_;
  std::unique_ptr<google::protobuf::io::FileOutputStream> stream_;
  struct Compressor;
  std::unique_ptr<Compressor> compressor_;
  std::uint64_t samples_ = 0;
  std::uint64_t cdr_bytes_ = 0;
  std::uint64_t stored_bytes_ = 0;
};

class SessionReader {
 public:
  /// Throws std::runtime_error naming the file when it cannot be opened or is not a session
  /// (or one of a format this build does not read).
  explicit SessionReader(const std::filesystem::path& file);
  ~SessionReader();
  SessionReader(const SessionReader&) = delete;
  SessionReader& operator=(const SessionReader&) = delete;

  const session::Start& start() const { return start_; }
  /// The next sample, its CDR plain (`cdr`) whether stored compressed or not; false at the end.
  /// Throws std::runtime_error, one line naming the file, the record (1 = the Start) and its
  /// byte offset, on a truncated or corrupt record.
  bool Next(session::Sample* sample);
  /// Records read so far, the Start included (the number of the last one read).
  std::uint64_t records() const { return records_; }

 private:
  // Reads the next record; false at a clean end of file.
  bool ReadRecord(session::Record* record);
  std::string Where() const;

  std::filesystem::path file_;
  FileDescriptor fd_;  // before stream_: closed after it
  std::uint64_t file_bytes_ = 0;
  std::unique_ptr<google::protobuf::io::FileInputStream> stream_;
  session::Start start_;
  std::uint64_t records_ = 0;
  std::uint64_t record_offset_ = 0;  ///< Byte offset of the record being read.
};

}  // namespace octcal
