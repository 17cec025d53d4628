#pragma once

/// @file
/// What a node learns of the other participants of its domain, in its log: each peer as it is
/// discovered, authenticated (DDS Security), refused, and as it leaves or is dropped. A pair of
/// participants that discovered each other but never authenticated is then visible in both logs.

#include <string>

#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>

namespace octcal::dds {

/// With OCTCAL_TRACE_DISCOVERY=1: logs that `endpoint` (a reader or writer of `topic`) matched or
/// lost a remote endpoint.
void TraceMatch(const char* endpoint, const std::string& topic,
                const eprosima::fastrtps::rtps::InstanceHandle_t& remote, int current_count, int change);

/// Traces the matches of a node's writers (TraceMatch).
class WriterMatchLog : public eprosima::fastdds::dds::DataWriterListener {
 public:
  void on_publication_matched(eprosima::fastdds::dds::DataWriter* writer,
                              const eprosima::fastdds::dds::PublicationMatchedStatus& status) override;
};

class PeerLog : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  void on_participant_discovery(eprosima::fastdds::dds::DomainParticipant* participant,
                                eprosima::fastrtps::rtps::ParticipantDiscoveryInfo&& info) override;
  void onParticipantAuthentication(eprosima::fastdds::dds::DomainParticipant* participant,
                                   eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) override;
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant* participant,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override;
  void on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant* participant,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override;
};

}  // namespace octcal::dds
