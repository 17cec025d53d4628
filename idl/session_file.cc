#include "idl/session_file.h"

#include <fcntl.h>
#include <unistd.h>

#include <stdexcept>

#include <google/protobuf/util/delimited_message_util.h>

namespace octcal {

SessionWriter::SessionWriter(const std::filesystem::path& file, int domain_id) : file_(file) {
  fd_ = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd_ < 0) throw std::runtime_error(file.string() + ": cannot create the session file");
  stream_ = std::make_unique<google::protobuf::io::FileOutputStream>(fd_);
  session::Record record;
  session::Start* start = record.mutable_start();
  start->set_format(kSessionFormat);
  start->set_start_time_ns(static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count()));
  start->set_domain_id(domain_id);
  start->set_idl("octcal.idl");
  if (!google::protobuf::util::SerializeDelimitedToZeroCopyStream(record, stream_.get())) {
    throw std::runtime_error(file.string() + ": cannot write");
  }
}

SessionWriter::~SessionWriter() {
  stream_.reset();  // flushes
  if (fd_ >= 0) ::close(fd_);
}

void SessionWriter::Append(const std::string& topic, const std::string& type, std::uint64_t receive_time_ns,
                           std::uint64_t source_time_ns, const std::string& cdr) {
  session::Record record;
  session::Sample* s = record.mutable_sample();
  s->set_topic(topic);
  s->set_type(type);
  s->set_receive_time_ns(receive_time_ns);
  s->set_source_time_ns(source_time_ns);
  s->set_cdr(cdr);
  std::lock_guard<std::mutex> lock(mutex_);
  if (!google::protobuf::util::SerializeDelimitedToZeroCopyStream(record, stream_.get())) {
    throw std::runtime_error(file_.string() + ": cannot write (disk full?)");
  }
  ++samples_;
}

void SessionWriter::Flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!stream_->Flush()) throw std::runtime_error(file_.string() + ": cannot write (disk full?)");
}

SessionReader::SessionReader(const std::filesystem::path& file) : file_(file) {
  fd_ = ::open(file.c_str(), O_RDONLY);
  if (fd_ < 0) throw std::runtime_error(file.string() + ": cannot open the session file");
  stream_ = std::make_unique<google::protobuf::io::FileInputStream>(fd_);
  session::Record record;
  bool clean_eof = false;
  if (!google::protobuf::util::ParseDelimitedFromZeroCopyStream(&record, stream_.get(), &clean_eof) ||
      !record.has_start() || record.start().format() != kSessionFormat) {
    throw std::runtime_error(file.string() + ": not an octcal session recording (no \"" + kSessionFormat +
                             "\" start record)");
  }
  start_ = record.start();
}

SessionReader::~SessionReader() {
  stream_.reset();
  if (fd_ >= 0) ::close(fd_);
}

bool SessionReader::Next(session::Sample* sample) {
  session::Record record;
  bool clean_eof = false;
  if (!google::protobuf::util::ParseDelimitedFromZeroCopyStream(&record, stream_.get(), &clean_eof)) {
    if (clean_eof) return false;
    throw std::runtime_error(file_.string() + ": record " + std::to_string(read_ + 1) + " is truncated or corrupt");
  }
  if (!record.has_sample()) {
    throw std::runtime_error(file_.string() + ": record " + std::to_string(read_ + 1) + " is not a sample");
  }
  *sample = std::move(*record.mutable_sample());
  ++read_;
  return true;
}

}  // namespace octcal
