// The acquisition serves each request once: the robot sends an unanswered request again (Fast
// DDS may lose a volatile sample to a reader that has just matched), and a repeat must get the
// same status without a second volume.

#include "services/acquisition/acquisition.h"

#include <thread>

#include <gtest/gtest.h>

#include "services/dds/conversions.h"
#include "tests/domains.h"

namespace octcal {
namespace {

TEST(AcquisitionOptionsTest, RefusesAVolumeReaderCountOutsideItsRange) {
  AcquisitionOptions options;
  std::string why;
  EXPECT_TRUE(options.IsValid(&why)) << why;
  for (int n : {0, -1, 65}) {
    options.volume_readers = n;
    EXPECT_FALSE(options.IsValid(&why)) << n;
    EXPECT_NE(why.find("volume readers"), std::string::npos) << why;
  }
}

TEST(AcquisitionTest, AnswersARepeatedRequestWithItsStatusAndNoSecondVolume) {
  dds::DeliverBetweenParticipantsAsBetweenProcesses();

  AcquisitionOptions options;
  options.node.domain_id = testing::domains::kAcquisition;
  options.world.size = "tiny";
  options.world.seed = 4;
  Acquisition acquisition(options);
  std::thread run([&] { acquisition.Run(); });

  // The robot's side and the distortion service's, each with its own identity (DDS Security: only
  // the robot may ask for volumes, only the distortion service reads the flat slides).
  dds::NodeOptions robot_options;
  robot_options.domain_id = testing::domains::kAcquisition;
  robot_options.security_role = "robot";
  dds::Node robot(robot_options);
  dds::NodeOptions distortion_options = robot_options;
  distortion_options.security_role = "distortion";
  dds::Node distortion(distortion_options);
  dds::Writer<msg::AcquisitionRequestPubSubType> requests(robot, dds::kAcquisitionRequest);
  dds::Reader<msg::AcquisitionStatusPubSubType> statuses(robot, dds::kAcquisitionStatus);
  dds::Reader<dds::OctVolumeTypeSupport> volumes(distortion, dds::kSlide);  // flat slides have a topic of their own
  ASSERT_TRUE(requests.WaitForReaders(1, std::chrono::seconds(10)));
  // The acquisition's reader may match this writer a little after this writer matched it, and a
  // request written in between is lost (eProsima/Fast-DDS#2641): what the repeats are for.
  std::this_thread::sleep_for(std::chrono::seconds(1));

  // Flat-slide requests need no robot motion.
  const auto request = [&](std::uint32_t move) {
    msg::AcquisitionRequest r;
    r.header(dds::MakeHeader(8, move, move + 1));
    r.flat_slide(true);
    requests.Write(r);
  };
  const auto status_of = [&](std::uint32_t move) -> std::string {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (std::chrono::steady_clock::now() < deadline) {
      std::shared_ptr<msg::AcquisitionStatus> s = statuses.TakeNext(std::chrono::milliseconds(200));
      if (s && s->header().move_id() == move)
        return s->outcome() == msg::ACQUISITION_OK ? "ok" : s->message().to_string();
    }
    return "no status";
  };

  request(5);
  ASSERT_EQ(status_of(5), "ok");
  std::shared_ptr<msg::OctVolume> first = volumes.TakeNext(std::chrono::seconds(10));
  ASSERT_TRUE(first);
  EXPECT_EQ(first->header().move_id(), 5u);

  request(5);  // the robot did not hear the status
  EXPECT_EQ(status_of(5), "ok");
  EXPECT_FALSE(volumes.TakeNext(std::chrono::milliseconds(500))) << "a second volume for one request";

  request(6);  // the next move is served as usual
  EXPECT_EQ(status_of(6), "ok");
  std::shared_ptr<msg::OctVolume> next = volumes.TakeNext(std::chrono::seconds(10));
  ASSERT_TRUE(next);
  EXPECT_EQ(next->header().move_id(), 6u);

  acquisition.Stop();
  run.join();
}

}  // namespace
}  // namespace octcal
