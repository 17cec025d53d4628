// Data-sharing files of killed processes: marked while their endpoint lives, removed once their
// owner is gone, and nothing else touched.

#include "services/dds/data_sharing_files.h"

#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>

#include "services/dds/node.h"
#include "services/dds/topic_types.h"
#include "tests/domains.h"

namespace octcal::dds {
namespace {

namespace fs = std::filesystem;

void Touch(const fs::path& file) { std::ofstream(file) << "pool"; }

class DataSharingFilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("octcal_data_sharing_files_test_" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(DataSharingFilesTest, RemovesTheFilesOfADeadOwnerOnly) {
  const fs::path dead = dir_ / "fast_datasharing_01.0f.00.00.00.00.00.01.00.00.00.00_0.0.1.3";
  const fs::path alive = dir_ / "fast_datasharing_01.0f.00.00.00.00.00.02.00.00.00.00_0.0.1.3";
  const fs::path unmarked = dir_ / "fast_datasharing_01.0f.00.00.00.00.00.03.00.00.00.00_0.0.1.3";
  for (const fs::path& f : {dead, alive, unmarked}) Touch(f);
  // The dead owner: a child that marks its file and ends without removing the marker (killed).
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    auto* owner = new DataSharingFileOwner(dead);  // never destroyed, as in a killed process
    ::_exit(owner->owns() ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "the child could not mark its file";
  ASSERT_TRUE(fs::exists(dead.string() + ".octcal-owner"));

  DataSharingFileOwner live(alive);
  ASSERT_TRUE(live.owns());
  EXPECT_EQ(RemoveDeadDataSharingFiles(dir_), 1);
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_FALSE(fs::exists(dead.string() + ".octcal-owner"));
  EXPECT_TRUE(fs::exists(alive)) << "a live owner's file was removed";
  EXPECT_TRUE(fs::exists(alive.string() + ".octcal-owner"));
  EXPECT_TRUE(fs::exists(unmarked)) << "a file without a marker (another program's) was removed";
  EXPECT_EQ(RemoveDeadDataSharingFiles(dir_), 0);
}

TEST_F(DataSharingFilesTest, AFileThatDoesNotExistIsNotMarked) {
  DataSharingFileOwner owner(dir_ / "fast_datasharing_none");
  EXPECT_FALSE(owner.owns());
  EXPECT_TRUE(fs::is_empty(dir_));
}

// The name is Fast DDS's: a volume writer (data sharing on) has its pool file there, marked while
// the writer lives; both go with the writer.
TEST_F(DataSharingFilesTest, AVolumeWritersPoolIsMarkedWhileItLives) {
  NodeOptions options;
  options.domain_id = testing::domains::kDataSharingFiles;
  options.security_role = "acquisition";  // DDS Security: the one role that writes volumes
  Node node(options);
  fs::path pool;
  {
    Writer<OctVolumeTypeSupport> writer(node, kVolume);
    pool = DataSharingFile(writer.guid());
    EXPECT_TRUE(fs::exists(pool)) << pool;
    EXPECT_TRUE(fs::exists(pool.string() + ".octcal-owner"));
  }
  EXPECT_FALSE(fs::exists(pool));
  EXPECT_FALSE(fs::exists(pool.string() + ".octcal-owner"));
}

}  // namespace
}  // namespace octcal::dds
