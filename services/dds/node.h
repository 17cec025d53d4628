#pragma once

/// @file
/// A DDS participant and typed readers and writers over Fast DDS 2.9, with every QoS taken from
/// the XML profiles (deploy/fastdds_profiles.xml): code names a profile, never a QoS value.
///
/// Profiles: NodeOptions::profiles_file if set; else the file in FASTRTPS_DEFAULT_PROFILES_FILE
/// (Fast DDS loads it itself); else the installed share/octcal/deploy/fastdds_profiles.xml beside
/// the program (bin/../share/octcal/); else the source tree's deploy/fastdds_profiles.xml.
///
/// DDS Security (docs/security.md) is on unless explicitly turned off: the participant loads Fast
/// DDS's builtin plugins (PKI-DH, Access-Permissions, AES-GCM-GMAC) with the files of its role in
/// a credentials folder made by deploy/security/make-credentials.sh; the policies (governance,
/// permissions) are in those files, not here.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <thread>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantListener.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "services/dds/data_sharing_files.h"
#include "services/dds/peer_log.h"
#include "services/dds/topic_types.h"
#include "services/dds/topics.h"

namespace octcal::dds {

struct NodeOptions {
  int domain_id = 0;
  std::string profiles_file;    ///< Fast DDS XML; empty = environment or the project's default.
  std::string name = "octcal";  ///< Participant name (shown by `octcal topics`).
  /// DDS Security on (the default) or off: off only when asked for here (the command lines'
  /// --no-security) or by OCTCAL_SECURITY=off, and the node then logs a warning saying so.
  bool security = true;
  /// The credentials folder; empty = $OCTCAL_SECURITY_DIR, else the build tree's security/.
  std::string security_dir;
  /// This participant's identity in it: DIR/ROLE/{cert.pem,key.pem,permissions.smime}, one of
  /// deploy/security/roles.txt (robot, acquisition, tip-detection, distortion, estimation,
  /// bridge, recorder, operator, navigation). Services set their own.
  std::string security_role;

  bool IsValid(std::string* error) const;
};

/// Whether `options` give a secured participant (false: `options.security` or
/// OCTCAL_SECURITY=off, *why says which). Throws std::invalid_argument on an OCTCAL_SECURITY
/// that is neither on nor off.
bool SecurityInUse(const NodeOptions& options, std::string* why = nullptr);
/// The credentials folder a secured node will use.
std::string SecurityDirInUse(const NodeOptions& options);

/// The profiles file a node will use (for messages and logs).
std::string ProfilesFileInUse(const NodeOptions& options);

/// Switches off Fast DDS's intra-process shortcut for this process, so that samples between two
/// of its participants go through the transports and the writer's shared pool as between two
/// processes (tests and benchmarks that host both ends). Call it before creating participants.
void DeliverBetweenParticipantsAsBetweenProcesses();

/// One participant with one publisher and one subscriber. Throws std::runtime_error naming
/// what failed (profile file, participant, type, topic, endpoint).
class Node {
 public:
  /// `listener` (optional, outliving the node) hears discovery events; without one the node logs
  /// its peers (peer_log.h).
  explicit Node(const NodeOptions& options, eprosima::fastdds::dds::DomainParticipantListener* listener = nullptr);
  ~Node();
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  eprosima::fastdds::dds::DomainParticipant* participant() { return participant_; }
  const NodeOptions& options() const { return options_; }

  /// The topic of `spec` with its type registered (created once per node).
  eprosima::fastdds::dds::Topic* TopicFor(const TopicSpec& spec, eprosima::fastdds::dds::TopicDataType* type);
  eprosima::fastdds::dds::DataWriter* CreateWriter(const TopicSpec& spec, eprosima::fastdds::dds::Topic* topic);
  eprosima::fastdds::dds::DataReader* CreateReader(const TopicSpec& spec, eprosima::fastdds::dds::Topic* topic,
                                                   eprosima::fastdds::dds::DataReaderListener* listener);
  void DeleteWriter(eprosima::fastdds::dds::DataWriter* writer);
  void DeleteReader(eprosima::fastdds::dds::DataReader* reader);

 private:
  NodeOptions options_;
  PeerLog peer_log_;
  WriterMatchLog writer_match_log_;
  eprosima::fastdds::dds::DomainParticipant* participant_ = nullptr;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber_ = nullptr;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
  /// The data-sharing files of this node's endpoints, marked as held (data_sharing_files.h).
  std::map<const void*, std::unique_ptr<DataSharingFileOwner>> data_sharing_owners_;
  std::string WhyNoEndpoint(const TopicSpec& spec, const char* verb) const;
  void OwnDataSharingFile(const void* entity, const eprosima::fastrtps::rtps::GUID_t& guid);
};

/// Writers matched by `reader` now.
inline int MatchedWriters(const eprosima::fastdds::dds::DataReader* reader) {
  eprosima::fastdds::dds::SubscriptionMatchedStatus status;
  reader->get_subscription_matched_status(status);
  return status.current_count;
}

/// Pull mode: waits until `reader` has an unread sample, for at most 100 ms at a time and never
/// past `deadline`; false once the deadline has passed.
inline bool WaitForUnread(eprosima::fastdds::dds::DataReader* reader, std::chrono::steady_clock::time_point deadline) {
  const auto left = deadline - std::chrono::steady_clock::now();
  if (left <= std::chrono::steady_clock::duration::zero()) return false;
  reader->wait_for_unread_message(eprosima::fastrtps::Duration_t(
      std::chrono::duration<double>(std::min<std::chrono::steady_clock::duration>(left, std::chrono::milliseconds(100)))
          .count()));
  return true;
}

/// Writes samples of one IDL type (PubSub = the generated …PubSubType) on one topic.
template <typename PubSub>
class Writer {
 public:
  using Sample = typename PubSub::type;

  Writer(Node& node, const TopicSpec& spec) : node_(node), spec_(spec) {
    auto* topic = node.TopicFor(spec, new Checked<PubSub>());
    writer_ = node.CreateWriter(spec, topic);
  }
  ~Writer() { node_.DeleteWriter(writer_); }
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  /// Throws std::runtime_error when Fast DDS refuses the sample.
  void Write(Sample& sample) {
    if (!TryWrite(sample)) throw std::runtime_error(std::string(spec_.name) + ": write failed");
  }
  /// False when Fast DDS refuses the sample (e.g. a full KEEP_ALL history: readers are behind).
  bool TryWrite(Sample& sample) { return writer_->write(&sample); }
  /// Writes the sample, trying again every `retry` while Fast DDS refuses it, for up to
  /// `timeout` or until *stop turns true; false then. Fast DDS refuses a write to a full
  /// KEEP_ALL history (the readers are behind: this paces the writer), and Fast DDS 2.9 at times
  /// also after 4–200 ms (RETCODE_TIMEOUT), long before the profile's max_blocking_time, while
  /// the previous sample's acknowledgement is on its way. `give_up`, when set, is asked after
  /// every refusal and ends the wait (false) when it says so.
  bool WriteWithin(Sample& sample, std::chrono::steady_clock::duration timeout,
                   std::chrono::steady_clock::duration retry, const std::atomic<bool>* stop = nullptr,
                   const std::function<bool()>& give_up = {}) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!TryWrite(sample)) {
      if (std::chrono::steady_clock::now() > deadline || (stop && *stop) || (give_up && give_up())) return false;
      std::this_thread::sleep_for(retry);
    }
    return true;
  }
  const eprosima::fastrtps::rtps::GUID_t& guid() const { return writer_->guid(); }
  int matched_readers() const {
    eprosima::fastdds::dds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    return status.current_count;
  }
  /// Readers that matched this writer and left since it was made (died, or deleted their reader).
  int readers_left() const {
    eprosima::fastdds::dds::PublicationMatchedStatus status;
    writer_->get_publication_matched_status(status);
    return status.total_count - status.current_count;
  }
  /// Waits until at least `count` readers match; false on timeout or when *stop turns true.
  bool WaitForReaders(int count, std::chrono::milliseconds timeout, const std::atomic<bool>* stop = nullptr) const {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (matched_readers() < count) {
      if (std::chrono::steady_clock::now() > deadline || (stop && *stop)) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }
  /// Waits until every matched reliable reader acknowledged what was written.
  bool WaitForAcknowledgments(std::chrono::milliseconds timeout) {
    return writer_->wait_for_acknowledgments(eprosima::fastrtps::Duration_t(
               static_cast<double>(timeout.count()) / 1000.0)) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK;
  }

 private:
  Node& node_;
  TopicSpec spec_;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
};

/// Reads samples of one IDL type from one topic, in one of two ways:
/// - push: `on_sample` is called on a Fast DDS listener thread with every valid sample (keep it
///   short: post the sample to the service's own thread);
/// - pull: the service takes samples when it is ready (TakeNext), so that with a KEEP_ALL
///   profile of bounded depth the reliable protocol holds the writer back instead of anything
///   queueing up in memory (volumes).
template <typename PubSub>
class Reader : public eprosima::fastdds::dds::DataReaderListener {
 public:
  using Sample = typename PubSub::type;
  using Callback = std::function<void(std::shared_ptr<const Sample>)>;

  /// Push mode.
  Reader(Node& node, const TopicSpec& spec, Callback on_sample) : node_(node), on_sample_(std::move(on_sample)) {
    auto* topic = node.TopicFor(spec, new Checked<PubSub>());
    reader_ = node.CreateReader(spec, topic, this);
  }
  /// Pull mode.
  Reader(Node& node, const TopicSpec& spec) : node_(node) {
    auto* topic = node.TopicFor(spec, new Checked<PubSub>());
    reader_ = node.CreateReader(spec, topic, nullptr);
  }
  ~Reader() override { node_.DeleteReader(reader_); }
  Reader(const Reader&) = delete;
  Reader& operator=(const Reader&) = delete;

  int matched_writers() const { return MatchedWriters(reader_); }

  /// Pull mode: the next valid sample, waiting up to `wait` for one; nullptr if none came.
  std::shared_ptr<Sample> TakeNext(std::chrono::milliseconds wait) {
    auto sample = Recycled();
    eprosima::fastdds::dds::SampleInfo info;
    const auto deadline = std::chrono::steady_clock::now() + wait;
    do {
      while (reader_->take_next_sample(sample.get(), &info) == eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
        if (info.valid_data) return sample;
      }
    } while (WaitForUnread(reader_, deadline));
    return nullptr;
  }

  void on_subscription_matched(eprosima::fastdds::dds::DataReader* reader,
                               const eprosima::fastdds::dds::SubscriptionMatchedStatus& status) override {
    TraceMatch("reader", reader->get_topicdescription()->get_name(), status.last_publication_handle,
               status.current_count, status.current_count_change);
  }

  void on_data_available(eprosima::fastdds::dds::DataReader* reader) override {
    eprosima::fastdds::dds::SampleInfo info;
    for (;;) {
      auto sample = Recycled();
      if (reader->take_next_sample(sample.get(), &info) != eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK) {
        return;
      }
      if (info.valid_data) on_sample_(std::move(sample));
    }
  }

 private:
  // The last sample again once every consumer has let go of it: deserialising a 64 MiB volume
  // into a vector of the right size costs one copy, into a new one also a 64 MiB zero-fill and
  // its page faults (10× the copy). Called from one thread at a time (the listener or the puller).
  std::shared_ptr<Sample> Recycled() {
    if (!spare_ || spare_.use_count() > 1) spare_ = std::make_shared<Sample>();
    return spare_;
  }
  std::shared_ptr<Sample> spare_;

  Node& node_;
  Callback on_sample_;
  eprosima::fastdds::dds::DataReader* reader_ = nullptr;
};

}  // namespace octcal::dds
