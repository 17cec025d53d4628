// Session files: samples come back as written (plain or compressed), format 1 files still read,
// and truncated or corrupt files fail with one line naming the file and the record.

#include "idl/session_file.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <google/protobuf/util/delimited_message_util.h>
#include <gtest/gtest.h>

namespace octcal {
namespace {

namespace fs = std::filesystem;

class SessionFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("octcal_session_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // A volume-like sample: mostly zero (a scanner's zeroed background) with a noisy band.
  static std::string VolumeLike(std::size_t bytes, unsigned seed) {
    std::string s(bytes, '\0');
    std::mt19937 random(seed);
    for (std::size_t k = bytes / 3; k < bytes / 2; ++k) s[k] = static_cast<char>(random() & 0xff);
    return s;
  }
  // Writes robot-state-sized and volume-sized samples; returns them in order.
  std::vector<std::string> WriteSession(const fs::path& file, int zstd_level) {
    std::vector<std::string> cdr{"small sample", VolumeLike(1 << 20, 1), "another small one", VolumeLike(3 << 19, 2)};
    SessionWriterOptions options;
    options.domain_id = 7;
    options.zstd_level = zstd_level;
    SessionWriter writer(file, options);
    for (std::size_t k = 0; k < cdr.size(); ++k) {
      writer.Append(k % 2 ? "octcal/oct/volume" : "octcal/robot/state", "T", 100 + k, 200 + k, cdr[k]);
    }
    EXPECT_EQ(writer.samples(), cdr.size());
    return cdr;
  }
  static std::string ErrorOf(const fs::path& file) {
    try {
      SessionReader reader(file);
      session::Sample s;
      while (reader.Next(&s)) {
      }
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  }

  fs::path dir_;
};

TEST_F(SessionFileTest, SamplesComeBackAsWrittenPlainOrCompressed) {
  for (const int level : {0, 1, 3}) {
    const fs::path file = dir_ / ("level" + std::to_string(level) + ".pb");
    const std::vector<std::string> cdr = WriteSession(file, level);
    SessionReader reader(file);
    EXPECT_EQ(reader.start().format(), kSessionFormat);
    EXPECT_EQ(reader.start().domain_id(), 7);
    EXPECT_EQ(reader.start().zstd_level(), level);
    session::Sample s;
    for (std::size_t k = 0; k < cdr.size(); ++k) {
      ASSERT_TRUE(reader.Next(&s)) << "level " << level << " sample " << k;
      EXPECT_EQ(s.cdr(), cdr[k]) << "level " << level << " sample " << k;
      EXPECT_EQ(s.receive_time_ns(), 100 + k);
      EXPECT_EQ(s.source_time_ns(), 200 + k);
      EXPECT_EQ(s.payload_case(), session::Sample::kCdr);
    }
    EXPECT_FALSE(reader.Next(&s));
    EXPECT_EQ(reader.records(), cdr.size() + 1);
  }
  // Compression does shrink the volume-like samples (a third of each is noise, the rest zeros).
  EXPECT_LT(fs::file_size(dir_ / "level1.pb"), fs::file_size(dir_ / "level0.pb") / 2);
}

TEST_F(SessionFileTest, ReadsFormatOneFiles) {
  // What the recorder wrote before format 2: the same records, without zstd_level or cdr_zstd.
  const fs::path file = dir_ / "v1.pb";
  {
    std::ofstream out(file, std::ios::binary);
    session::Record start;
    start.mutable_start()->set_format(kSessionFormat1);
    ASSERT_TRUE(google::protobuf::util::SerializeDelimitedToOstream(start, &out));
    session::Record sample;
    sample.mutable_sample()->set_topic("octcal/robot/state");
    sample.mutable_sample()->set_cdr("bytes");
    ASSERT_TRUE(google::protobuf::util::SerializeDelimitedToOstream(sample, &out));
  }
  SessionReader reader(file);
  session::Sample s;
  ASSERT_TRUE(reader.Next(&s));
  EXPECT_EQ(s.cdr(), "bytes");
  EXPECT_FALSE(reader.Next(&s));
}

TEST_F(SessionFileTest, RefusesOtherFilesAndFormats) {
  const fs::path text = dir_ / "notes.txt";
  std::ofstream(text) << "not a session\n";
  EXPECT_EQ(ErrorOf(text), text.string() + ": not an octcal session recording (no \"octcal session 2\" start record)");
  const fs::path future = dir_ / "v3.pb";
  {
    std::ofstream out(future, std::ios::binary);
    session::Record start;
    start.mutable_start()->set_format("octcal session 3");
    ASSERT_TRUE(google::protobuf::util::SerializeDelimitedToOstream(start, &out));
  }
  EXPECT_NE(ErrorOf(future).find("a session of format \"octcal session 3\""), std::string::npos) << ErrorOf(future);
  EXPECT_EQ(ErrorOf(dir_ / "missing.pb"), (dir_ / "missing.pb").string() + ": cannot open the session file");
}

// Open descriptors of this process.
std::size_t OpenDescriptors() {
  std::size_t n = 0;
  for ([[maybe_unused]] const auto& entry : fs::directory_iterator("/proc/self/fd")) ++n;
  return n;
}

TEST_F(SessionFileTest, ARefusedFileLeavesNoDescriptorOpen) {
  const fs::path text = dir_ / "notes.txt";
  std::ofstream(text) << "not a session\n";
  const std::size_t before = OpenDescriptors();
  // One leaked descriptor per refused file ended fuzz/session_fuzzer ("Too many open files").
  for (int k = 0; k < 50; ++k) EXPECT_FALSE(ErrorOf(text).empty());
  EXPECT_EQ(OpenDescriptors(), before);
}

TEST_F(SessionFileTest, TruncatedFilesNameTheRecord) {
  for (const int level : {0, 3}) {
    const fs::path file = dir_ / "whole.pb";
    WriteSession(file, level);
    const auto size = fs::file_size(file);
    // Cut inside the last record (a volume-like one): record 5, the Start being record 1.
    fs::resize_file(file, size - 1000);
    const std::string error = ErrorOf(file);
    EXPECT_EQ(error.rfind(file.string() + ": record 5 (at byte ", 0), 0) << error;
    EXPECT_NE(error.find("truncated"), std::string::npos) << error;
    EXPECT_EQ(error.find('\n'), std::string::npos) << error;
  }
}

TEST_F(SessionFileTest, CorruptRecordsNameTheRecord) {
  const fs::path file = dir_ / "corrupt.pb";
  WriteSession(file, 3);
  // Overwrite bytes a third into the file: inside the second sample (record 3, about 175 kB of
  // the file's 435 kB compressed), whose zstd frame then no longer decodes.
  std::string bytes;
  {
    std::ifstream in(file, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const std::size_t middle = bytes.size() / 3;
  for (std::size_t k = middle; k < middle + 64; ++k) bytes[k] = static_cast<char>(0xff);
  {
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out << bytes;
  }
  const std::string error = ErrorOf(file);
  EXPECT_EQ(error.rfind(file.string() + ": record 3 (at byte ", 0), 0) << error;
  EXPECT_TRUE(error.find("corrupt") != std::string::npos) << error;
}

TEST_F(SessionFileTest, InvalidOptionsAreRefused) {
  SessionWriterOptions options;
  options.zstd_level = 40;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("zstd level 40"), std::string::npos) << error;
  EXPECT_THROW(SessionWriter(dir_ / "x.pb", options), std::invalid_argument);
}

}  // namespace
}  // namespace octcal
