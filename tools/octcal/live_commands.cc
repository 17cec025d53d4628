// octcal topics, octcal echo TOPIC: introspection of a running system (as `ros2 topic list` and
// `ros2 topic echo` are for ROS users).

#include <chrono>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <fastdds/rtps/reader/ReaderDiscoveryInfo.h>
#include <fastdds/rtps/writer/WriterDiscoveryInfo.h>

#include "octcalPubSubTypes.h"
#include "services/dds/conversions.h"
#include "services/dds/service_main.h"
#include "services/dds/topic_types.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

// Counts the remote writers and readers of every topic as they are discovered.
class DiscoveryListener : public eprosima::fastdds::dds::DomainParticipantListener {
 public:
  struct Endpoints {
    std::string type;
    std::set<std::string> writers, readers;  // GUIDs
  };
  void on_publisher_discovery(eprosima::fastdds::dds::DomainParticipant*,
                              eprosima::fastrtps::rtps::WriterDiscoveryInfo&& info) override {
    Record(info.info.topicName().to_string(), info.info.typeName().to_string(), Guid(info.info.guid()),
           info.status == eprosima::fastrtps::rtps::WriterDiscoveryInfo::REMOVED_WRITER, true);
  }
  void on_subscriber_discovery(eprosima::fastdds::dds::DomainParticipant*,
                               eprosima::fastrtps::rtps::ReaderDiscoveryInfo&& info) override {
    Record(info.info.topicName().to_string(), info.info.typeName().to_string(), Guid(info.info.guid()),
           info.status == eprosima::fastrtps::rtps::ReaderDiscoveryInfo::REMOVED_READER, false);
  }
  std::map<std::string, Endpoints> Snapshot() {
    std::lock_guard<std::mutex> lock(mutex_);
    return topics_;
  }

 private:
  static std::string Guid(const eprosima::fastrtps::rtps::GUID_t& g) {
    std::ostringstream s;
    s << g;
    return s.str();
  }
  void Record(const std::string& topic, const std::string& type, const std::string& guid, bool removed, bool writer) {
    std::lock_guard<std::mutex> lock(mutex_);
    Endpoints& e = topics_[topic];
    e.type = type;
    auto& set = writer ? e.writers : e.readers;
    if (removed)
      set.erase(guid);
    else
      set.insert(guid);
  }
  std::mutex mutex_;
  std::map<std::string, Endpoints> topics_;
};

struct TopicsArgs {
  dds::NodeOptions node;
  double wait_s = 2.0;
  bool json = false;
};

int RunTopics(const TopicsArgs& a) {
  DiscoveryListener listener;
  dds::NodeOptions node_options = a.node;
  node_options.name = "octcal topics";
  {
    dds::Node node(node_options, &listener);
    std::this_thread::sleep_for(std::chrono::duration<double>(a.wait_s));
  }
  auto seen = listener.Snapshot();
  nlohmann::json topics = nlohmann::json::array();
  std::ostringstream h;
  h << "topics on domain " << a.node.domain_id << " (writers / readers seen in " << a.wait_s << " s):\n";
  auto add = [&](const std::string& name, const std::string& type, const std::string& profile) {
    const auto it = seen.find(name);
    const std::size_t writers = it == seen.end() ? 0 : it->second.writers.size();
    const std::size_t readers = it == seen.end() ? 0 : it->second.readers.size();
    topics.push_back(
        {{"name", name}, {"type", type}, {"profile", profile}, {"writers", writers}, {"readers", readers}});
    h << "  " << name << "  [" << type << "]  " << writers << " / " << readers << "\n";
    if (it != seen.end()) seen.erase(it);
  };
  for (const dds::TopicSpec& t : dds::kAllTopics) add(std::string(t.name), std::string(t.type), std::string(t.profile));
  for (const auto& [name, e] : seen) add(name, e.type, "");  // not octcal's
  Emit({{"status", "ok"}, {"domain", a.node.domain_id}, {"topics", topics}}, h.str(), a.json);
  return kExitOk;
}

struct EchoArgs {
  dds::NodeOptions node;
  std::string topic;
  int count = 0;
  double timeout_s = 0.0;
  bool json = false;  // samples are always JSON lines
};

// Prints every sample of one topic as one JSON line until `count` samples or the timeout.
template <typename PubSub>
int Echo(const EchoArgs& a, const dds::TopicSpec& spec) {
  std::mutex mutex;
  std::condition_variable cv;
  int printed = 0;
  bool stopped = false;
  dds::BlockStopSignals();  // before the node's threads start
  dds::NodeOptions node_options = a.node;
  node_options.name = "octcal echo";
  dds::Node node(node_options);
  dds::Reader<PubSub> reader(node, spec, [&](std::shared_ptr<const typename PubSub::type> s) {
    std::lock_guard<std::mutex> lock(mutex);
    if (a.count > 0 && printed >= a.count) return;
    std::cout << dds::ToJson(*s).dump() << std::endl;
    ++printed;
    cv.notify_all();
  });
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.timeout_s);
  // Ends on the count, the timeout or SIGINT/SIGTERM.
  return dds::RunUntilSignal(
      [&] {
        std::unique_lock<std::mutex> lock(mutex);
        while (!stopped && !(a.count > 0 && printed >= a.count)) {
          if (a.timeout_s > 0.0 && std::chrono::steady_clock::now() > deadline) {
            if (printed == 0) std::cerr << "octcal echo: nothing on " << a.topic << " within " << a.timeout_s << " s\n";
            return printed > 0 ? kExitOk : kExitFailure;
          }
          cv.wait_for(lock, std::chrono::milliseconds(50));
        }
        return kExitOk;
      },
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        stopped = true;
        cv.notify_all();
      });
}

int RunEcho(const EchoArgs& a) {
  int code = kExitOk;
  const bool known = dds::VisitTopic(
      a.topic, [&](auto tag, const dds::TopicSpec& spec) { code = Echo<typename decltype(tag)::type>(a, spec); });
  if (!known) return Fail("topic \"" + a.topic + "\" is not one of octcal's: " + dds::TopicNames(), a.json);
  return code;
}

}  // namespace

void AddTopicsCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<TopicsArgs>();
  CLI::App* cmd =
      app.add_subcommand("topics", "List octcal's topics with the writers and readers running on a domain.");
  AddDdsOptions(cmd, &args->node);
  cmd->add_option("--wait", args->wait_s, "Seconds to listen for discovery")
      ->check(CLI::Range(0.1, 60.0))
      ->capture_default_str();
  OnRun(cmd, &args->json, exit_code, [args] { return RunTopics(*args); });
}

void AddEchoCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<EchoArgs>();
  CLI::App* cmd = app.add_subcommand("echo", "Print a topic's samples as JSON lines (volumes: header and geometry).");
  cmd->add_option("TOPIC", args->topic, "Topic name, e.g. octcal/calibration/result")->required();
  AddDdsOptions(cmd, &args->node);
  cmd->add_option("--count", args->count, "Stop after this many samples (0: until interrupted)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--timeout", args->timeout_s, "Stop after this many seconds (exit 1 if nothing came)")
      ->check(CLI::NonNegativeNumber);
  OnRun(cmd, &args->json, exit_code, [args] { return RunEcho(*args); });
}

}  // namespace octcal::cli
