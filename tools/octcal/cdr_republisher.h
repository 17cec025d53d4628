#pragma once

/// @file
/// Republishes recorded CDR bytes on their topic as they are (`octcal replay`): the bytes go
/// into the writer's buffer (for volumes, its shared pool) with one memcpy, instead of being
/// deserialised into a sample that Fast DDS then serialises again — for a 64 MiB volume that
/// saves a copy into a payload, a zero-filled vector, the deserialisation and the serialisation.

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "services/dds/node.h"
#include "services/dds/topics.h"

namespace octcal::cli {

class CdrRepublisher {
 public:
  /// Throws std::runtime_error when `topic` is not one of octcal's or an entity cannot be made.
  CdrRepublisher(dds::Node& node, const std::string& topic);
  ~CdrRepublisher();
  CdrRepublisher(const CdrRepublisher&) = delete;
  CdrRepublisher& operator=(const CdrRepublisher&) = delete;

  /// Publishes the sample whose CDR is *cdr, with its source time set to the time it is
  /// written if `restamp` (*cdr is changed then). Waits first until the matched readers have
  /// acknowledged the previous sample (a KEEP_ALL history of one volume: the slowest reader
  /// paces the replay, nothing is dropped). Throws std::invalid_argument when the bytes are not a
  /// sample of the topic's type, std::runtime_error when the readers took nothing for `stall`.
  void Write(std::string* cdr, bool restamp, std::chrono::steady_clock::duration stall);
  bool WaitForReaders(std::chrono::milliseconds timeout) const;
  bool WaitForAcknowledgments(std::chrono::steady_clock::duration timeout);

 private:
  dds::Node& node_;
  dds::TopicSpec spec_;
  std::function<void(const std::string&)> check_;  // throws std::invalid_argument
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
};

/// Sets the source time of a sample's CDR: every octcal type starts with its SampleHeader, whose
/// first field is the uint64 source_time_ns, just past the 4-byte encapsulation. Throws
/// std::invalid_argument on bytes too short to hold it.
void SetSourceTime(std::string* cdr, std::uint64_t source_time_ns);

}  // namespace octcal::cli
