#include "services/dds/peer_log.h"

#include <cstdlib>
#include <sstream>
#include <string>

#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/topic/Topic.hpp>

#include "services/dds/log.h"

namespace octcal::dds {
namespace {

using eprosima::fastrtps::rtps::ParticipantDiscoveryInfo;

std::string Text(const eprosima::fastrtps::rtps::GUID_t& guid) {
  std::ostringstream s;
  s << guid;
  return s.str();
}

// Writer/ReaderDiscoveryInfo's statuses, in their order.
constexpr const char* kEndpointEvents[3] = {"discovered", "changed", "removed"};

bool TraceEndpoints() {
  static const bool on = [] {
    const char* v = std::getenv("OCTCAL_TRACE_DISCOVERY");
    return v && std::string(v) == "1";
  }();
  return on;
}

}  // namespace

void TraceMatch(const char* endpoint, const std::string& topic,
                const eprosima::fastrtps::rtps::InstanceHandle_t& remote, int current_count, int change) {
  if (!TraceEndpoints()) return;
  Log().info("{} of {}: {} {} ({} now)", endpoint, topic, change > 0 ? "matched" : "lost",
             Text(eprosima::fastrtps::rtps::iHandle2GUID(remote)), current_count);
}

void WriterMatchLog::on_publication_matched(eprosima::fastdds::dds::DataWriter* writer,
                                            const eprosima::fastdds::dds::PublicationMatchedStatus& status) {
  TraceMatch("writer", writer->get_topic()->get_name(), status.last_subscription_handle, status.current_count,
             status.current_count_change);
}

void PeerLog::on_participant_discovery(eprosima::fastdds::dds::DomainParticipant*, ParticipantDiscoveryInfo&& info) {
  const char* what = nullptr;
  switch (info.status) {
    case ParticipantDiscoveryInfo::DISCOVERED_PARTICIPANT:
      what = "discovered";
      break;
    case ParticipantDiscoveryInfo::REMOVED_PARTICIPANT:
      what = "left";
      break;
    case ParticipantDiscoveryInfo::DROPPED_PARTICIPANT:
      what = "dropped (its lease expired)";
      break;
    default:
      return;
  }
  Log().info("peer {}: {} ({})", what, info.info.m_participantName.to_string(), Text(info.info.m_guid));
}

void PeerLog::onParticipantAuthentication(eprosima::fastdds::dds::DomainParticipant*,
                                          eprosima::fastrtps::rtps::ParticipantAuthenticationInfo&& info) {
  if (info.status == eprosima::fastrtps::rtps::ParticipantAuthenticationInfo::AUTHORIZED_PARTICIPANT) {
    Log().info("peer authenticated: {}", Text(info.guid));
  } else {
    Log().warn("peer refused by DDS Security: {}", Text(info.guid));
  }
}

void PeerLog::on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                     eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) {
  if (!TraceEndpoints()) return;
  Log().info("remote writer of {} {}: {}", info.info.topicName().to_string(), kEndpointEvents[info.status % 3],
             Text(info.info.guid()));
}

void PeerLog::on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant*,
                                      eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) {
  if (!TraceEndpoints()) return;
  Log().info("remote reader of {} {}: {}", info.info.topicName().to_string(), kEndpointEvents[info.status % 3],
             Text(info.info.guid()));
}

}  // namespace octcal::dds
