#include "idl/session_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <limits>
#include <stdexcept>

#include <google/protobuf/io/coded_stream.h>
#include <google/protobuf/util/delimited_message_util.h>
#include <zstd.h>

namespace octcal {
namespace {

// Buffers of 1 MiB: a 64 MiB volume in 64 system calls rather than 8192 of protobuf's default.
constexpr int kFileBlockBytes = 1 << 20;

}  // namespace

bool SessionWriterOptions::IsValid(std::string* error) const {
  std::string e;
  if (zstd_level < 0 || zstd_level > ZSTD_maxCLevel()) {
    e = "zstd level " + std::to_string(zstd_level) + " is not 0 (none) to " + std::to_string(ZSTD_maxCLevel());
  } else if (compress_from_bytes == 0) {
    e = "compress_from_bytes must be positive";
  } else {
    return true;
  }
  if (error) *error = e;
  return false;
}

// One zstd context, reused for every sample (ZSTD_compress would allocate one each time).
struct SessionWriter::Compressor {
  Compressor() : context(ZSTD_createCCtx()) {
    if (!context) throw std::runtime_error("zstd: cannot create a compression context");
  }
  ~Compressor() { ZSTD_freeCCtx(context); }
  ZSTD_CCtx* context;
  std::string packed;
};

void FileDescriptor::Reset(int fd) {
  if (fd_ >= 0) ::close(fd_);
  fd_ = fd;
}

SessionWriter::SessionWriter(const std::filesystem::path& file, const SessionWriterOptions& options)
    : file_(file), options_(options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(file.string() + ": " + error);
  if (options.zstd_level > 0) compressor_ = std::make_unique<Compressor>();
  fd_.Reset(::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644));
  if (fd_.get() < 0) throw std::runtime_error(file.string() + ": cannot create the session file");
  stream_ = std::make_unique<google::protobuf::io::FileOutputStream>(fd_.get(), kFileBlockBytes);
  session::Record record;
  session::Start* start = record.mutable_start();
  start->set_format(kSessionFormat);
  start->set_start_time_ns(static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count()));
  start->set_domain_id(options.domain_id);
  start->set_idl("octcal.idl");
  start->set_zstd_level(options.zstd_level);
  if (!google::protobuf::util::SerializeDelimitedToZeroCopyStream(record, stream_.get())) {
    throw std::runtime_error(file.string() + ": cannot write");
  }
}

SessionWriter::~SessionWriter() = default;  // stream_ flushes, then fd_ closes

void SessionWriter::Append(const std::string& topic, const std::string& type, std::uint64_t receive_time_ns,
                           std::uint64_t source_time_ns, const std::string& cdr) {
  session::Record record;
  session::Sample* s = record.mutable_sample();
  s->set_topic(topic);
  s->set_type(type);
  s->set_receive_time_ns(receive_time_ns);
  s->set_source_time_ns(source_time_ns);
  std::lock_guard<std::mutex> lock(mutex_);
  bool packed = false;
  if (compressor_ && cdr.size() >= options_.compress_from_bytes) {
    std::string& out = compressor_->packed;
    out.resize(ZSTD_compressBound(cdr.size()));
    // Each frame carries its content checksum, so that a corrupt frame is refused, not decoded.
    ZSTD_CCtx_setParameter(compressor_->context, ZSTD_c_compressionLevel, options_.zstd_level);
    ZSTD_CCtx_setParameter(compressor_->context, ZSTD_c_checksumFlag, 1);
    const std::size_t n = ZSTD_compress2(compressor_->context, out.data(), out.size(), cdr.data(), cdr.size());
    if (ZSTD_isError(n)) throw std::runtime_error(file_.string() + ": zstd: " + ZSTD_getErrorName(n));
    if (n < cdr.size()) {  // incompressible bytes are stored as they are
      out.resize(n);
      s->set_cdr_zstd(out);
      packed = true;
    }
  }
  if (!packed) s->set_cdr(cdr);
  if (!google::protobuf::util::SerializeDelimitedToZeroCopyStream(record, stream_.get())) {
    throw std::runtime_error(file_.string() + ": cannot write (disk full?)");
  }
  ++samples_;
  cdr_bytes_ += cdr.size();
  stored_bytes_ += packed ? s->cdr_zstd().size() : cdr.size();
}

void SessionWriter::Flush() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!stream_->Flush()) throw std::runtime_error(file_.string() + ": cannot write (disk full?)");
}

std::uint64_t SessionWriter::samples() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return samples_;
}
std::uint64_t SessionWriter::cdr_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return cdr_bytes_;
}
std::uint64_t SessionWriter::stored_bytes() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stored_bytes_;
}

SessionReader::SessionReader(const std::filesystem::path& file) : file_(file) {
  fd_.Reset(::open(file.c_str(), O_RDONLY));
  if (fd_.get() < 0) throw std::runtime_error(file.string() + ": cannot open the session file");
  struct stat st {};
  if (::fstat(fd_.get(), &st) != 0) {
    throw std::runtime_error(file.string() + ": cannot stat the session file");
  }
  file_bytes_ = static_cast<std::uint64_t>(st.st_size);
  stream_ = std::make_unique<google::protobuf::io::FileInputStream>(fd_.get(), kFileBlockBytes);
  session::Record record;
  bool read = false;
  try {
    read = ReadRecord(&record);
  } catch (const std::runtime_error&) {
    read = false;
  }
  if (!read || !record.has_start()) {
    throw std::runtime_error(file.string() + ": not an octcal session recording (no \"" + kSessionFormat +
                             "\" start record)");
  }
  const std::string& format = record.start().format();
  if (format != kSessionFormat && format != kSessionFormat1) {
    throw std::runtime_error(file.string() + ": a session of format \"" + format + "\", this octcal reads \"" +
                             kSessionFormat + "\" and \"" + kSessionFormat1 + "\"");
  }
  start_ = record.start();
}

SessionReader::~SessionReader() = default;

std::string SessionReader::Where() const {
  return file_.string() + ": record " + std::to_string(records_) + " (at byte " + std::to_string(record_offset_) + ")";
}

// As google::protobuf::util::ParseDelimitedFromCodedStream, but telling a truncated record (the
// file ends inside it) from a corrupt one.
bool SessionReader::ReadRecord(session::Record* record) {
  record_offset_ = static_cast<std::uint64_t>(stream_->ByteCount());
  ++records_;
  google::protobuf::io::CodedInputStream coded(stream_.get());
  std::uint32_t size = 0;
  if (!coded.ReadVarint32(&size)) {
    if (record_offset_ == file_bytes_) {
      --records_;
      return false;  // a clean end
    }
    throw std::runtime_error(Where() + ": truncated or corrupt length");
  }
  const std::uint64_t end = record_offset_ + static_cast<std::uint64_t>(coded.CurrentPosition()) + size;
  if (size > kMaxSessionSampleBytes + 4096) {
    throw std::runtime_error(Where() + ": corrupt length (" + std::to_string(size) + " bytes)");
  }
  if (end > file_bytes_) {
    throw std::runtime_error(Where() + ": truncated (" + std::to_string(size) + " bytes, the file ends " +
                             std::to_string(end - file_bytes_) + " bytes short)");
  }
  const auto limit = coded.PushLimit(static_cast<int>(size));
  if (!record->ParseFromCodedStream(&coded) || !coded.ConsumedEntireMessage()) {
    throw std::runtime_error(Where() + ": corrupt (does not parse as a Record)");
  }
  coded.PopLimit(limit);
  return true;
}

bool SessionReader::Next(session::Sample* sample) {
  session::Record record;
  if (!ReadRecord(&record)) return false;
  if (!record.has_sample()) throw std::runtime_error(Where() + ": not a sample");
  *sample = std::move(*record.mutable_sample());
  if (sample->payload_case() == session::Sample::kCdrZstd) {
    const std::string& packed = sample->cdr_zstd();
    const unsigned long long size = ZSTD_getFrameContentSize(packed.data(), packed.size());
    if (size == ZSTD_CONTENTSIZE_ERROR || size == ZSTD_CONTENTSIZE_UNKNOWN || size > kMaxSessionSampleBytes) {
      throw std::runtime_error(Where() + ": corrupt zstd frame (" + sample->topic() + ")");
    }
    std::string cdr(static_cast<std::size_t>(size), '\0');
    const std::size_t n = ZSTD_decompress(cdr.data(), cdr.size(), packed.data(), packed.size());
    if (ZSTD_isError(n) || n != cdr.size()) {
      throw std::runtime_error(Where() + ": corrupt zstd frame (" + sample->topic() +
                               "): " + (ZSTD_isError(n) ? ZSTD_getErrorName(n) : "short"));
    }
    sample->set_cdr(std::move(cdr));  // replaces cdr_zstd (one of)
  }
  return true;
}

}  // namespace octcal
