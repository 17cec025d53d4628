// A reader that survives its writer (issue #22): a volume writer, a process of its own, leaves
// (exits as a replay that ends does, deleting its writer, or is killed with SIGKILL) at each
// point of a volume's life in the reader — written but not yet taken, taken and not yet read,
// half read, read but not yet returned. The reader never crashes, every byte it reads is the
// volume's own, and it then takes the next writer's volumes. Before the reader read through its
// own copy of the writer's pool, the exit cases died with SIGSEGV (Fast DDS unmaps the pool of a
// writer that leaves).

#include <signal.h>

#include <chrono>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <utility>

#include <gtest/gtest.h>

#include "services/dds/in_place_volume.h"
#include "tests/domains.h"
#include "tests/process.h"
#include "tests/volume_pattern.h"

namespace octcal {
namespace {

using namespace std::chrono_literals;
using testing::FirstWrongVoxel;
using testing::Process;

enum class Leave { kExit, kKill };
enum class When { kInHistory, kTakenUnread, kHalfRead, kReadNotReturned };

const char* Name(Leave l) { return l == Leave::kExit ? "Exit" : "Kill"; }
const char* Name(When w) {
  switch (w) {
    case When::kInHistory:
      return "InHistory";
    case When::kTakenUnread:
      return "TakenUnread";
    case When::kHalfRead:
      return "HalfRead";
    case When::kReadNotReturned:
      return "ReadNotReturned";
  }
  return "?";
}

// Waits until the writer's stdout says it wrote `move`.
bool WaitForWrite(const Process& writer, std::uint32_t move, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  const std::string line = "wrote " + std::to_string(move) + "\n";
  while (writer.Stdout().find(line) == std::string::npos) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

// The voxels of a view (the non-const Volume::bytes refuses a view).
const std::uint8_t* Voxels(const Volume& v) { return v.bytes(); }

constexpr std::size_t kBytes = std::size_t{testing::kPatternNx} * testing::kPatternNy * testing::kPatternNz;

class WriterLeavesTest : public ::testing::TestWithParam<std::tuple<Leave, When>> {};

TEST_P(WriterLeavesTest, TheReaderSurvivesAndTakesTheNextWriter) {
  const auto [leave, when] = GetParam();
  const int domain = testing::domains::kWriterLeaves + 4 * static_cast<int>(leave) + static_cast<int>(when);
  const std::string log = ::testing::TempDir() + "writer_exit_" + Name(leave) + Name(when);
  dds::NodeOptions options;
  options.domain_id = domain;
  options.security_role = "tip-detection";  // DDS Security: a reader of volumes, as the helper is their writer
  dds::Node node(options);
  dds::InPlaceVolumeReader reader(node, dds::kVolume);
  const std::string domain_arg = std::to_string(domain);

  std::optional<Process> writer;
  writer.emplace(std::vector<std::string>{OCTCAL_VOLUME_WRITER_HELPER, domain_arg, "0", "1"}, log + "_first");
  ASSERT_TRUE(WaitForWrite(*writer, 0, 30s)) << writer->Stderr();
  std::optional<dds::LoanedVolume> loan;
  std::optional<Volume> view;
  if (when != When::kInHistory) {
    if (std::optional<dds::LoanedVolume> taken = reader.TakeNext(10s)) loan.emplace(std::move(*taken));
    ASSERT_TRUE(loan) << "volume 0 never came";
    ASSERT_EQ(loan->fields().header().move_id(), 0u);
  }
  if (when == When::kHalfRead || when == When::kReadNotReturned) {
    view = loan->View();
    const std::size_t end = when == When::kHalfRead ? kBytes / 2 : kBytes;
    ASSERT_EQ(FirstWrongVoxel(Voxels(*view), 0, 0, end), end);
  }

  if (leave == Leave::kExit) {
    writer->Signal(SIGTERM);
    ASSERT_EQ(writer->WaitFor(10s), std::optional<int>(0)) << writer->Stderr();
    // Once the reader has unmatched the writer, Fast DDS has let go of its pool.
    const auto deadline = std::chrono::steady_clock::now() + 10s;
    while (reader.matched_writers() > 0 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(10ms);
    ASSERT_EQ(reader.matched_writers(), 0) << "the writer that exited is still matched";
  } else {
    writer->Signal(SIGKILL);
    ASSERT_EQ(writer->WaitFor(10s), std::optional<int>(128 + SIGKILL));
  }

  switch (when) {
    case When::kInHistory: {
      // The volume may be gone with its writer; if it is still there it must be whole, or refused.
      // "Written" is the writer's word: the reader may match the writer, and see the volume, a
      // second or more after it (the writer's side of a match comes first), so wait for it
      // long enough that it cannot come after the next writer's (once 1 s was too short).
      if (std::optional<dds::LoanedVolume> taken = reader.TakeNext(5s)) loan.emplace(std::move(*taken));
      if (loan) {
        try {
          view = loan->View();
          EXPECT_EQ(FirstWrongVoxel(Voxels(*view), 0, 0, kBytes), kBytes);
        } catch (const std::invalid_argument& e) {
          SUCCEED() << "refused: " << e.what();
        }
      }
      break;
    }
    case When::kTakenUnread:
      view = loan->View();
      EXPECT_EQ(FirstWrongVoxel(Voxels(*view), 0, 0, kBytes), kBytes) << "volume 0 changed under the reader";
      EXPECT_TRUE(loan->StillValid());
      break;
    case When::kHalfRead:
      EXPECT_EQ(FirstWrongVoxel(Voxels(*view), 0, kBytes / 2, kBytes), kBytes) << "volume 0 changed under the reader";
      EXPECT_TRUE(loan->StillValid());
      break;
    case When::kReadNotReturned:
      break;
  }
  view.reset();
  loan.reset();  // the loan returned after its writer left
  writer.reset();

  // The next writer: its volumes come, whole.
  Process next({OCTCAL_VOLUME_WRITER_HELPER, domain_arg, "100", "2"}, log + "_next");
  for (std::uint32_t move = 100; move < 102; ++move) {
    std::optional<dds::LoanedVolume> v = reader.TakeNext(30s);
    ASSERT_TRUE(v) << "volume " << move << " of the next writer never came; " << next.Stderr();
    ASSERT_EQ(v->fields().header().move_id(), move);
    const Volume next_view = v->View();
    EXPECT_EQ(FirstWrongVoxel(Voxels(next_view), move, 0, kBytes), kBytes);
    EXPECT_TRUE(v->StillValid());
  }
  next.Signal(SIGTERM);
  EXPECT_EQ(next.WaitFor(10s), std::optional<int>(0));
}

INSTANTIATE_TEST_SUITE_P(EveryPoint, WriterLeavesTest,
                         ::testing::Combine(::testing::Values(Leave::kExit, Leave::kKill),
                                            ::testing::Values(When::kInHistory, When::kTakenUnread, When::kHalfRead,
                                                              When::kReadNotReturned)),
                         [](const ::testing::TestParamInfo<std::tuple<Leave, When>>& info) {
                           return std::string(Name(std::get<0>(info.param))) +
                                  std::string(Name(std::get<1>(info.param)));
                         });

}  // namespace
}  // namespace octcal
