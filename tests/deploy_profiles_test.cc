// deploy/fastdds_profiles.xml parses with Fast DDS and gives the QoS that design.md §4 asks for.

#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <gtest/gtest.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>

#include "tests/domains.h"

namespace octcal {
namespace {

using eprosima::fastdds::dds::DomainParticipant;
using eprosima::fastdds::dds::DomainParticipantFactory;
using eprosima::fastrtps::types::ReturnCode_t;

class DeployProfilesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto* factory = DomainParticipantFactory::get_instance();
    ASSERT_EQ(factory->load_XML_profiles_file(OCTCAL_PROFILES_FILE), ReturnCode_t::RETCODE_OK);
    participant_ = factory->create_participant_with_profile(testing::domains::kDeployProfiles, "octcal_participant");
    ASSERT_NE(participant_, nullptr);
    publisher_ = participant_->create_publisher(eprosima::fastdds::dds::PUBLISHER_QOS_DEFAULT);
    subscriber_ = participant_->create_subscriber(eprosima::fastdds::dds::SUBSCRIBER_QOS_DEFAULT);
    ASSERT_NE(publisher_, nullptr);
    ASSERT_NE(subscriber_, nullptr);
  }
  void TearDown() override {
    if (participant_) {
      participant_->delete_contained_entities();
      DomainParticipantFactory::get_instance()->delete_participant(participant_);
    }
  }
  DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
};

TEST_F(DeployProfilesTest, CalibrationIsReliableAndDurableForLateJoiners) {
  eprosima::fastdds::dds::DataWriterQos w;
  eprosima::fastdds::dds::DataReaderQos r;
  ASSERT_EQ(publisher_->get_datawriter_qos_from_profile("octcal_durable", w), ReturnCode_t::RETCODE_OK);
  ASSERT_EQ(subscriber_->get_datareader_qos_from_profile("octcal_durable", r), ReturnCode_t::RETCODE_OK);
  EXPECT_EQ(w.durability().kind, eprosima::fastdds::dds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_EQ(w.reliability().kind, eprosima::fastdds::dds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(w.history().depth, 1);
  EXPECT_EQ(r.durability().kind, eprosima::fastdds::dds::TRANSIENT_LOCAL_DURABILITY_QOS);
}

// Transports: UDP alone, also between the processes of one host (volumes go by data sharing
// there). Fast DDS 2.9's shared-memory transport hands a restarted participant the port of the
// one killed before it and remakes that port while the others still write into the old one
// (eProsima/Fast-DDS#4728): whole pairs of participants then never match.
TEST_F(DeployProfilesTest, ParticipantsUseUdpAloneNeverTheSharedMemoryTransport) {
  eprosima::fastdds::dds::DomainParticipantQos qos;
  ASSERT_EQ(DomainParticipantFactory::get_instance()->get_participant_qos_from_profile("octcal_participant", qos),
            ReturnCode_t::RETCODE_OK);
  EXPECT_FALSE(qos.transport().use_builtin_transports) << "the builtin transports include shared memory";
  ASSERT_EQ(qos.transport().user_transports.size(), 1u);
  const auto udp = std::dynamic_pointer_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(
      qos.transport().user_transports.front());
  ASSERT_NE(udp, nullptr) << "the one transport is not UDPv4";
  // A full-size volume to a reader that copies it (recorder, echo) is 64 MiB of fragments.
  EXPECT_GE(udp->receiveBufferSize, 8u * 1024u * 1024u);
}

// Volumes are never dropped (KEEP_ALL, reliable) and never pile up (1 per history): a slow
// reader blocks the writer instead.
TEST_F(DeployProfilesTest, VolumesAreLosslessAndBounded) {
  eprosima::fastdds::dds::DataWriterQos w;
  eprosima::fastdds::dds::DataReaderQos r;
  ASSERT_EQ(publisher_->get_datawriter_qos_from_profile("octcal_volumes", w), ReturnCode_t::RETCODE_OK);
  ASSERT_EQ(subscriber_->get_datareader_qos_from_profile("octcal_volumes", r), ReturnCode_t::RETCODE_OK);
  EXPECT_EQ(w.publish_mode().kind, eprosima::fastdds::dds::ASYNCHRONOUS_PUBLISH_MODE);
  EXPECT_EQ(w.reliability().kind, eprosima::fastdds::dds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(w.history().kind, eprosima::fastdds::dds::KEEP_ALL_HISTORY_QOS);
  EXPECT_EQ(r.history().kind, eprosima::fastdds::dds::KEEP_ALL_HISTORY_QOS);
  EXPECT_EQ(w.resource_limits().max_samples, 1);
  EXPECT_EQ(r.resource_limits().max_samples, 1);
  // A refused write returns within a second (the writer tries again): a writer held by a reader
  // that died notices it is gone (Fast DDS 2.9 keeps refusing after the reader left).
  EXPECT_LE(w.reliability().max_blocking_time.seconds, 1);
  // On one host by data sharing, with pool slots beyond the writer's history for the volume the
  // tip detection reads in place, the one in its history and the one being written (a slot
  // reused earlier overwrites a volume while it is read: in_place_volume_test).
  eprosima::fastdds::dds::DataReaderQos in_place;
  ASSERT_EQ(subscriber_->get_datareader_qos_from_profile("octcal_volumes_in_place", in_place),
            ReturnCode_t::RETCODE_OK);
  EXPECT_EQ(w.data_sharing().kind(), eprosima::fastdds::dds::AUTO);
  EXPECT_EQ(in_place.data_sharing().kind(), eprosima::fastdds::dds::AUTO);
  EXPECT_EQ(in_place.history().kind, eprosima::fastdds::dds::KEEP_ALL_HISTORY_QOS);
  EXPECT_EQ(in_place.reliability().kind, eprosima::fastdds::dds::RELIABLE_RELIABILITY_QOS);
  EXPECT_EQ(in_place.resource_limits().max_samples, 1);
  EXPECT_GE(w.resource_limits().extra_samples, in_place.resource_limits().max_samples + 2);
  // Every other reader of a volume topic copies through a transport: one data-sharing reader per
  // writer (Fast DDS 2.9 stalls with two, docs/faults.md).
  EXPECT_EQ(r.data_sharing().kind(), eprosima::fastdds::dds::OFF);
}

// The tip detection's live mode (--latest): its in-place reader keeps only the newest volume and
// is best effort, so the writer counts every volume as delivered to it and is never held by it (a
// reliable data-sharing reader acknowledges only what the detection has taken: it would pace the
// writer as the lossless one does); a KEEP_LAST history never refuses a sample (a data-sharing
// reader that refuses can spin in Fast DDS 2.9). The lossless reader stays reliable.
TEST_F(DeployProfilesTest, LiveVolumesKeepOnlyTheNewest) {
  eprosima::fastdds::dds::DataReaderQos latest;
  ASSERT_EQ(subscriber_->get_datareader_qos_from_profile("octcal_volumes_latest", latest), ReturnCode_t::RETCODE_OK);
  EXPECT_EQ(latest.history().kind, eprosima::fastdds::dds::KEEP_LAST_HISTORY_QOS);
  EXPECT_EQ(latest.history().depth, 1);
  EXPECT_EQ(latest.resource_limits().max_samples, 1);
  EXPECT_EQ(latest.reliability().kind, eprosima::fastdds::dds::BEST_EFFORT_RELIABILITY_QOS);
  EXPECT_EQ(latest.durability().kind, eprosima::fastdds::dds::VOLATILE_DURABILITY_QOS);
  EXPECT_EQ(latest.data_sharing().kind(), eprosima::fastdds::dds::AUTO);
}

TEST_F(DeployProfilesTest, StreamsKeepARunForLateJoiners) {
  eprosima::fastdds::dds::DataWriterQos w;
  ASSERT_EQ(publisher_->get_datawriter_qos_from_profile("octcal_stream", w), ReturnCode_t::RETCODE_OK);
  EXPECT_EQ(w.durability().kind, eprosima::fastdds::dds::TRANSIENT_LOCAL_DURABILITY_QOS);
  EXPECT_GE(w.history().depth, 31);  // a paper trajectory
}

// A killed service: its participant is dropped within seconds (a dead volume reader would hold
// the acquisition's writer until then), and it leaves no data-sharing pool of a small-sample
// writer in /dev/shm (only volume writers have pools).
TEST_F(DeployProfilesTest, AKilledServiceIsDroppedSoonAndOnlyVolumesUseDataSharing) {
  eprosima::fastdds::dds::DomainParticipantQos p;
  ASSERT_EQ(DomainParticipantFactory::get_instance()->get_participant_qos_from_profile("octcal_participant", p),
            ReturnCode_t::RETCODE_OK);
  const auto& discovery = p.wire_protocol().builtin.discovery_config;
  EXPECT_LE(discovery.leaseDuration.seconds, 5);
  EXPECT_LT(discovery.leaseDuration_announcementperiod.seconds, discovery.leaseDuration.seconds);
  for (const char* profile : {"octcal_durable", "octcal_stream", "octcal_events"}) {
    eprosima::fastdds::dds::DataWriterQos w;
    eprosima::fastdds::dds::DataReaderQos r;
    ASSERT_EQ(publisher_->get_datawriter_qos_from_profile(profile, w), ReturnCode_t::RETCODE_OK);
    ASSERT_EQ(subscriber_->get_datareader_qos_from_profile(profile, r), ReturnCode_t::RETCODE_OK);
    EXPECT_EQ(w.data_sharing().kind(), eprosima::fastdds::dds::OFF) << profile;
    EXPECT_EQ(r.data_sharing().kind(), eprosima::fastdds::dds::OFF) << profile;
  }
}

}  // namespace
}  // namespace octcal

namespace octcal {
namespace {

// A profiles file without its comments and participant profiles, whitespace collapsed: its QoS
// and transports.
std::string QosOf(const std::string& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  std::string s = std::regex_replace(text.str(), std::regex("<!--[\\s\\S]*?-->"), "");
  s = std::regex_replace(s, std::regex("<participant [\\s\\S]*?</participant>"), "");
  return std::regex_replace(s, std::regex("\\s+"), " ");
}

// The OR's profiles (deploy/or/fastdds_profiles.xml) are the project's with only discovery
// changed: the same QoS and transports, and participants that discover by unicast alone.
TEST(DeployOrProfilesTest, SameQosAsTheProjectsAndUnicastDiscoveryOnly) {
  EXPECT_EQ(QosOf(OCTCAL_OR_PROFILES_FILE), QosOf(OCTCAL_PROFILES_FILE));
  std::ifstream in(OCTCAL_OR_PROFILES_FILE);
  std::stringstream text;
  text << in.rdbuf();
  const std::string xml = std::regex_replace(text.str(), std::regex("<!--[\\s\\S]*?-->"), "");
  const std::regex participant("<participant [\\s\\S]*?</participant>");
  int participants = 0;
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), participant); it != std::sregex_iterator(); ++it) {
    const std::string p = it->str();
    ++participants;
    EXPECT_NE(p.find("<metatrafficUnicastLocatorList>"), std::string::npos) << "multicast discovery left on: " << p;
    EXPECT_EQ(p.find("Multicast"), std::string::npos) << p;
    for (const char* host : {"10.73.0.11", "10.73.0.12", "10.73.0.13", "10.73.0.14"}) {
      EXPECT_NE(p.find(std::string("<address>") + host + "</address>"), std::string::npos) << host << " missing: " << p;
    }
  }
  EXPECT_EQ(participants, 1);
}

}  // namespace
}  // namespace octcal
