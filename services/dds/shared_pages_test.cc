// Shared pages given back after a read: this process's resident set drops, the bytes stay in
// the shared file (and the writer's later bytes are what the next read sees); private memory
// and ranges outside one shared mapping are never touched.

#include "services/dds/shared_pages.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstring>
#include <stdexcept>
#include <vector>

#include <gtest/gtest.h>

namespace octcal {
namespace {

// A file in /dev/shm (where Fast DDS puts its pools) mapped twice, as a writer's pool is:
// read-write by the writer, read-only by the reader.
class SharedFile {
 public:
  explicit SharedFile(std::size_t bytes) : bytes_(bytes) {
    name_ = "/octcal_shared_pages_test_" + std::to_string(getpid());
    const int fd = shm_open(name_.c_str(), O_CREAT | O_EXCL | O_RDWR, 0600);
    if (fd < 0) throw std::runtime_error("shm_open " + name_ + ": " + std::strerror(errno));
    if (ftruncate(fd, static_cast<off_t>(bytes)) != 0) throw std::runtime_error("ftruncate " + name_);
    writer_ = static_cast<std::uint8_t*>(mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0));
    reader_ = static_cast<const std::uint8_t*>(mmap(nullptr, bytes, PROT_READ, MAP_SHARED, fd, 0));
    close(fd);
    if (writer_ == MAP_FAILED || reader_ == MAP_FAILED) throw std::runtime_error("mmap " + name_);
  }
  ~SharedFile() {
    munmap(writer_, bytes_);
    munmap(const_cast<std::uint8_t*>(reader_), bytes_);
    shm_unlink(name_.c_str());
  }
  void Write(std::uint8_t seed) {
    for (std::size_t n = 0; n < bytes_; ++n) writer_[n] = static_cast<std::uint8_t>(n * 7 + seed);
  }
  // Reads every byte through the reader's mapping (mapping it in) and checks it.
  bool ReadsBack(std::uint8_t seed) const {
    bool same = true;
    for (std::size_t n = 0; n < bytes_; ++n) same &= reader_[n] == static_cast<std::uint8_t>(n * 7 + seed);
    return same;
  }
  std::size_t ReaderResident() const { return ResidencyOf(*MappingOf(reader_)).resident_bytes; }
  const std::uint8_t* reader() const { return reader_; }
  const std::string& name() const { return name_; }

 private:
  std::size_t bytes_;
  std::string name_;
  std::uint8_t* writer_ = nullptr;
  const std::uint8_t* reader_ = nullptr;
};

constexpr std::size_t kBytes = std::size_t{16} << 20;

bool HugePages(const void* p) { return ResidencyOf(*MappingOf(p)).huge_page_bytes > 0; }

TEST(SharedPagesTest, FindsTheMappingThatHoldsAnAddress) {
  SharedFile file(kBytes);
  const std::optional<MappedRegion> shared = MappingOf(file.reader() + 12345);
  ASSERT_TRUE(shared.has_value());
  EXPECT_TRUE(shared->shared);
  EXPECT_NE(shared->path.find(file.name().substr(1)), std::string::npos) << shared->path;
  EXPECT_TRUE(shared->Holds(file.reader(), kBytes));
  EXPECT_FALSE(shared->Holds(file.reader(), kBytes + 1));

  std::vector<std::uint8_t> heap(kBytes, 1);
  const std::optional<MappedRegion> private_memory = MappingOf(heap.data());
  ASSERT_TRUE(private_memory.has_value());
  EXPECT_FALSE(private_memory->shared);
  EXPECT_FALSE(MappingOf(reinterpret_cast<const void*>(std::uintptr_t{4096})).has_value());
}

TEST(SharedPagesTest, AlwaysGivesBackEveryPageARangeTouchesAndKeepsTheBytes) {
  SharedFile file(kBytes);
  file.Write(3);
  ASSERT_TRUE(file.ReadsBack(3));
  ASSERT_EQ(file.ReaderResident(), kBytes);
  const std::size_t page = HugePages(file.reader()) ? std::size_t{2} << 20 : 4096;

  SharedPageReleaser releaser(PageRelease::kAlways);
  // 4 KiB from byte 100 touch two 4 KiB pages, or one huge page: those go, whole.
  const std::size_t part = releaser.Release(file.reader() + 100, 4096);
  EXPECT_EQ(part, page == 4096 ? 2 * page : page);
  EXPECT_EQ(file.ReaderResident(), kBytes - part);
  // A range that starts and ends inside pages: its end pages go too, up to the mapping's ends.
  EXPECT_EQ(releaser.Release(file.reader() + 100, kBytes - 200), kBytes);
  EXPECT_EQ(file.ReaderResident(), 0u);

  // The pages are the file's: this process reads the same bytes again, and what the writer
  // wrote since.
  EXPECT_TRUE(file.ReadsBack(3));
  file.Write(5);
  EXPECT_TRUE(file.ReadsBack(5));
}

TEST(SharedPagesTest, NeverKeepsThePagesAndAutoGivesThemBackWhereMappingThemAgainIsCheap) {
  SharedFile file(kBytes);
  file.Write(1);
  // Nothing of the reader's mapping is mapped in yet: auto has nothing to give back and
  // nothing to judge the mapping from, so it judges at the next release.
  SharedPageReleaser generous(PageRelease::kAuto, /*remap_budget_ns_per_page=*/1e9);
  ASSERT_EQ(file.ReaderResident(), 0u);
  EXPECT_EQ(generous.Release(file.reader(), kBytes), 0u);
  ASSERT_TRUE(file.ReadsBack(1));
  const std::size_t resident = file.ReaderResident();

  SharedPageReleaser never(PageRelease::kNever);
  EXPECT_EQ(never.Release(file.reader(), kBytes), 0u);
  EXPECT_EQ(file.ReaderResident(), resident);

  // On 4 KiB pages (a default /dev/shm) auto measures what mapping a page again costs, which
  // is more than nothing and less than a second, so a budget of 0 keeps the pages and one of
  // 1 s gives them back. On huge pages (deploy/tune-host.sh) both give them back. Which pages
  // this machine has decides the check; the measuring leaves every page mapped in.
  const bool huge = HugePages(file.reader());
  SharedPageReleaser stingy(PageRelease::kAuto, /*remap_budget_ns_per_page=*/0.0);
  const std::size_t kept = stingy.Release(file.reader(), kBytes);
  if (huge) {
    EXPECT_EQ(kept, kBytes);
    EXPECT_EQ(file.ReaderResident(), 0u);
  } else {
    EXPECT_EQ(kept, 0u);
    EXPECT_EQ(file.ReaderResident(), resident);
    // The judgement stands: the next volume is kept too.
    EXPECT_EQ(stingy.Release(file.reader(), kBytes), 0u);
  }
  ASSERT_TRUE(file.ReadsBack(1));
  EXPECT_EQ(generous.Release(file.reader(), kBytes), kBytes);
  EXPECT_EQ(file.ReaderResident(), 0u);
  EXPECT_TRUE(file.ReadsBack(1));
}

TEST(SharedPagesTest, NeverTouchesPrivateMemoryOrARangeBeyondItsMapping) {
  SharedPageReleaser releaser(PageRelease::kAlways);
  // MADV_DONTNEED on private memory would zero it.
  std::vector<std::uint8_t> heap(kBytes);
  for (std::size_t n = 0; n < heap.size(); ++n) heap[n] = static_cast<std::uint8_t>(n * 13 + 1);
  EXPECT_EQ(releaser.Release(heap.data(), heap.size()), 0u);
  void* anonymous = mmap(nullptr, kBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
  ASSERT_NE(anonymous, MAP_FAILED);
  std::memset(anonymous, 0x5a, kBytes);
  EXPECT_EQ(releaser.Release(anonymous, kBytes), 0u);
  bool intact = true;
  for (std::size_t n = 0; n < heap.size(); ++n) intact &= heap[n] == static_cast<std::uint8_t>(n * 13 + 1);
  for (std::size_t n = 0; n < kBytes; ++n) intact &= static_cast<const std::uint8_t*>(anonymous)[n] == 0x5a;
  EXPECT_TRUE(intact);
  munmap(anonymous, kBytes);

  SharedFile file(kBytes);
  file.Write(2);
  ASSERT_TRUE(file.ReadsBack(2));
  const std::size_t resident = file.ReaderResident();
  EXPECT_EQ(releaser.Release(file.reader() + kBytes / 2, kBytes), 0u) << "a range past the mapping's end";
  EXPECT_EQ(releaser.Release(nullptr, kBytes), 0u);
  EXPECT_EQ(file.ReaderResident(), resident);
}

TEST(SharedPagesTest, ParsesPoliciesByName) {
  for (PageRelease p : {PageRelease::kAuto, PageRelease::kAlways, PageRelease::kNever}) {
    EXPECT_EQ(Parse(kPageReleaseNames, ToString(p)), p);
  }
  EXPECT_EQ(Parse(kPageReleaseNames, "sometimes"), std::nullopt);
}

}  // namespace
}  // namespace octcal
