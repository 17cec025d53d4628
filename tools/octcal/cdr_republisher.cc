#include "tools/octcal/cdr_republisher.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <stdexcept>
#include <thread>

#include <fastdds/rtps/common/SerializedPayload.h>

#include "services/dds/conversions.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/topic_types.h"

namespace octcal::cli {
namespace {

// A topic's type support whose "sample" is its CDR bytes (std::string): serialising copies
// them. It keeps the base's name, size bound and boundedness, so that the readers match it and
// volumes still go by data sharing.
template <typename Base>
class StoredCdrType : public Base {
 public:
  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    const auto* cdr = static_cast<const std::string*>(data);
    if (cdr->size() > payload->max_size || cdr->size() < 4) return false;
    std::memcpy(payload->data, cdr->data(), cdr->size());
    payload->length = static_cast<std::uint32_t>(cdr->size());
    // The encapsulation's second byte: 1 = little-endian CDR (as every writer of ours on x86).
    payload->encapsulation = (*cdr)[1] == 1 ? CDR_LE : CDR_BE;
    return true;
  }
  std::function<std::uint32_t()> getSerializedSizeProvider(void* data) override {
    const auto* cdr = static_cast<const std::string*>(data);
    return [size = cdr->size()] { return static_cast<std::uint32_t>(size); };
  }
};

// Deserialises small samples to check them; a volume only has its fields parsed and its voxel
// count checked against its bytes (deserialising it would cost the copies this file avoids).
template <typename PubSub>
std::function<void(const std::string&)> CheckerFor(const dds::TopicSpec& spec) {
  if (spec.name == dds::kVolume.name) {
    return [](const std::string& cdr) {
      std::array<std::uint8_t, dds::kInPlaceFieldBytes> head{};  // zero-padded: ParseInPlace reads up to its size
      std::memcpy(head.data(), cdr.data(), std::min(cdr.size(), head.size()));
      const dds::InPlaceFields f = dds::ParseInPlace(head.data());
      const std::size_t voxels_at = static_cast<std::size_t>(f.voxels - head.data());
      if (voxels_at + f.voxel_bytes > cdr.size()) {
        throw std::invalid_argument("OctVolume: " + std::to_string(f.voxel_bytes) + " voxel bytes announced, " +
                                    std::to_string(cdr.size() - std::min(cdr.size(), voxels_at)) + " recorded");
      }
    };
  }
  return [name = std::string(spec.type)](const std::string& cdr) {
    PubSub type;
    eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<std::uint32_t>(cdr.size()));
    std::memcpy(payload.data, cdr.data(), cdr.size());
    payload.length = static_cast<std::uint32_t>(cdr.size());
    typename PubSub::type sample;
    if (!type.deserialize(&payload, &sample)) throw std::invalid_argument(name + ": the CDR bytes do not deserialize");
  };
}

}  // namespace

void SetSourceTime(std::string* cdr, std::uint64_t source_time_ns) {
  constexpr std::size_t kAt = eprosima::fastrtps::rtps::SerializedPayload_t::representation_header_size;
  if (cdr->size() < kAt + sizeof source_time_ns) throw std::invalid_argument("CDR bytes too short for a header");
  const bool little = (*cdr)[1] == 1;
  for (std::size_t k = 0; k < 8; ++k) {
    (*cdr)[kAt + (little ? k : 7 - k)] = static_cast<char>((source_time_ns >> (8 * k)) & 0xff);
  }
}

CdrRepublisher::CdrRepublisher(dds::Node& node, const std::string& topic) : node_(node) {
  const bool known = dds::VisitTopic(topic, [&](auto tag, const dds::TopicSpec& spec) {
    using PubSub = typename decltype(tag)::type;
    spec_ = spec;
    check_ = CheckerFor<PubSub>(spec);
    writer_ = node.CreateWriter(spec, node.TopicFor(spec, new StoredCdrType<PubSub>()));
  });
  if (!known) throw std::runtime_error(topic + ": not one of octcal's topics");
}

CdrRepublisher::~CdrRepublisher() { node_.DeleteWriter(writer_); }

void CdrRepublisher::Write(std::string* cdr, bool restamp, std::chrono::steady_clock::duration stall) {
  check_(*cdr);
  // Wait on the protocol, not in a loop of refused writes: each refused write would copy the
  // sample into the pool again, taking CPU from the readers that pace us.
  if (!WaitForAcknowledgments(stall)) {
    throw std::runtime_error(std::string(spec_.name) + ": the readers acknowledged nothing for " +
                             std::to_string(std::chrono::duration<double>(stall).count()) + " s");
  }
  if (restamp) SetSourceTime(cdr, dds::NowNs());
  // Fast DDS 2.9 may still refuse a write at times (RETCODE_TIMEOUT long before the profile's
  // max_blocking_time, dds::Writer::WriteWithin): try again every millisecond.
  const auto deadline = std::chrono::steady_clock::now() + stall;
  while (!writer_->write(cdr)) {
    if (std::chrono::steady_clock::now() > deadline) {
      throw std::runtime_error(std::string(spec_.name) + ": the writer refused the sample for " +
                               std::to_string(std::chrono::duration<double>(stall).count()) + " s");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

bool CdrRepublisher::WaitForReaders(std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    eprosima::fastdds::dds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    if (status.current_count > 0) return true;
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

bool CdrRepublisher::WaitForAcknowledgments(std::chrono::steady_clock::duration timeout) {
  return writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(
             std::chrono::duration<double>(timeout).count())) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK;
}

}  // namespace octcal::cli
