// Recorded CDR republished as it is: readers receive the samples that were recorded (volumes
// through the shared pool, read in place), the source time set when asked, and bytes that are
// not a sample of the topic are refused before anything is written.

#include "tools/octcal/cdr_republisher.h"

#include <thread>

#include <gtest/gtest.h>

#include "services/dds/in_place_volume.h"
#include "services/dds/topic_types.h"
#include "tests/domains.h"

namespace octcal::cli {
namespace {

using namespace std::chrono_literals;

class CdrRepublisherTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { dds::DeliverBetweenParticipantsAsBetweenProcesses(); }
  // A participant with the identity of `role` (DDS Security: only the acquisition writes volumes,
  // only the robot robot states, the tip detection reads volumes).
  static dds::NodeOptions Options(int domain_id, const std::string& role) {
    dds::NodeOptions o;
    o.domain_id = domain_id;
    o.security_role = role;
    return o;
  }
  static msg::OctVolume Volume(std::uint32_t move) {
    msg::OctVolume v;
    v.header().source_time_ns(1000 + move);
    v.header().move_id(move);
    v.nx(64);
    v.ny(16);
    v.nz(128);
    v.dx_mm(0.01);
    v.dy_mm(0.02);
    v.dz_mm(0.005);
    v.voxel_type(msg::VOXEL_UINT8);
    v.data().resize(64 * 16 * 128);
    for (std::size_t k = 0; k < v.data().size(); ++k) v.data()[k] = static_cast<std::uint8_t>((k * 7 + move) & 0xff);
    return v;
  }
};

TEST_F(CdrRepublisherTest, SetSourceTimeWritesTheHeadersFirstField) {
  msg::RobotState state;
  state.header().source_time_ns(5);
  state.header().move_id(9);
  std::string cdr = dds::Serialize<msg::RobotStatePubSubType>(state);
  SetSourceTime(&cdr, 0x0123456789abcdefULL);
  const msg::RobotState back = dds::Deserialize<msg::RobotStatePubSubType>(cdr);
  EXPECT_EQ(back.header().source_time_ns(), 0x0123456789abcdefULL);
  EXPECT_EQ(back.header().move_id(), 9u);
  std::string short_bytes = "abc";
  EXPECT_THROW(SetSourceTime(&short_bytes, 1), std::invalid_argument);
}

TEST_F(CdrRepublisherTest, VolumesArriveAsRecordedAndRestamped) {
  dds::Node writer_node(Options(testing::domains::kCdrRepublisher, "acquisition")),
      reader_node(Options(testing::domains::kCdrRepublisher, "tip-detection"));
  CdrRepublisher writer(writer_node, std::string(dds::kVolume.name));
  dds::InPlaceVolumeReader reader(reader_node, dds::kVolume);
  ASSERT_TRUE(writer.WaitForReaders(10s));
  while (reader.matched_writers() < 1) std::this_thread::sleep_for(10ms);
  for (std::uint32_t move = 1; move <= 3; ++move) {
    const msg::OctVolume sent = Volume(move);
    std::string cdr = dds::Serialize<dds::OctVolumeTypeSupport>(sent);
    const bool restamp = move == 2;
    writer.Write(&cdr, restamp, 10s);
    std::optional<dds::LoanedVolume> got = reader.TakeNext(10s);
    ASSERT_TRUE(got.has_value()) << "volume " << move;
    EXPECT_EQ(got->fields().header().move_id(), move);
    if (restamp) {
      EXPECT_GT(got->fields().header().source_time_ns(), 1'000'000'000'000'000'000ULL) << "now, in ns since 1970";
    } else {
      EXPECT_EQ(got->fields().header().source_time_ns(), 1000 + move);
    }
    const octcal::Volume view = got->View();
    ASSERT_EQ(view.byte_size(), sent.data().size());
    EXPECT_TRUE(std::equal(sent.data().begin(), sent.data().end(), view.bytes())) << "volume " << move;
  }
}

TEST_F(CdrRepublisherTest, RefusesBytesThatAreNotASampleOfTheTopic) {
  dds::Node node(Options(testing::domains::kCdrRepublisher + 1, "acquisition")),
      robot(Options(testing::domains::kCdrRepublisher + 1, "robot"));
  CdrRepublisher volumes(node, std::string(dds::kVolume.name));
  std::string cdr = dds::Serialize<dds::OctVolumeTypeSupport>(Volume(1));
  cdr.resize(cdr.size() - 100);  // fewer voxels than announced
  EXPECT_THROW(volumes.Write(&cdr, false, 1s), std::invalid_argument);
  CdrRepublisher states(robot, std::string(dds::kRobotState.name));
  std::string garbage("\x00\x01\x00\x00\x01", 5);  // an encapsulation, then one byte of a header
  EXPECT_THROW(states.Write(&garbage, false, 1s), std::invalid_argument);
  EXPECT_THROW(CdrRepublisher(node, "octcal/no/such/topic"), std::runtime_error);
}

}  // namespace
}  // namespace octcal::cli
