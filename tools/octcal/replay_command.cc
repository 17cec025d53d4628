// octcal replay SESSION: republishes a recorded session's samples at their original pace (or
// faster), so that services see the run again.

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "idl/session_file.h"
#include "services/dds/service_main.h"
#include "services/dds/topic_types.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

struct ReplayArgs {
  dds::NodeOptions node;
  std::string session;
  double rate = 1.0;
  std::vector<std::string> topics;
  double wait_s = 5.0;
  bool json = false;
};

// A writer of one topic that republishes CDR bytes.
class Republisher {
 public:
  virtual ~Republisher() = default;
  virtual void Write(const std::string& cdr) = 0;
  virtual bool WaitForReaders(std::chrono::milliseconds timeout) = 0;
  virtual bool WaitForAcknowledgments(std::chrono::milliseconds timeout) = 0;
};

template <typename PubSub>
class TypedRepublisher : public Republisher {
 public:
  TypedRepublisher(dds::Node& node, const dds::TopicSpec& spec) : writer_(node, spec) {}
  void Write(const std::string& cdr) override {
    auto sample = dds::Deserialize<PubSub>(cdr);
    writer_.Write(sample);
  }
  bool WaitForReaders(std::chrono::milliseconds timeout) override { return writer_.WaitForReaders(1, timeout); }
  bool WaitForAcknowledgments(std::chrono::milliseconds timeout) override {
    return writer_.WaitForAcknowledgments(timeout);
  }

 private:
  dds::Writer<PubSub> writer_;
};

int RunReplay(const ReplayArgs& a) {
  for (const std::string& t : a.topics) {
    if (!dds::VisitTopic(t, [](auto, const dds::TopicSpec&) {})) {
      return Fail("--topics: \"" + t + "\" is not one of octcal's: " + dds::TopicNames(), a.json);
    }
  }
  // Read the whole session first: a corrupt file fails before anything is published.
  std::vector<session::Sample> samples;
  {
    SessionReader reader(a.session);
    session::Sample s;
    while (reader.Next(&s)) {
      if (a.topics.empty() || std::find(a.topics.begin(), a.topics.end(), s.topic()) != a.topics.end()) {
        samples.push_back(std::move(s));
      }
    }
  }
  if (samples.empty()) return Fail(a.session + ": no samples to replay", a.json);

  dds::NodeOptions node_options = a.node;
  node_options.name = "octcal replay";
  node_options.writes_volumes = true;  // a session recorded with --volumes holds them
  dds::Node node(node_options);
  std::map<std::string, std::unique_ptr<Republisher>> writers;
  for (const session::Sample& s : samples) {
    if (writers.count(s.topic())) continue;
    const bool known = dds::VisitTopic(s.topic(), [&](auto tag, const dds::TopicSpec& spec) {
      if (spec.type != s.type()) {
        throw std::runtime_error(a.session + ": " + s.topic() + " was recorded as " + s.type() + ", octcal's is " +
                                 std::string(spec.type));
      }
      writers[s.topic()] = std::make_unique<TypedRepublisher<typename decltype(tag)::type>>(node, spec);
    });
    if (!known) throw std::runtime_error(a.session + ": topic " + s.topic() + " is not one of octcal's");
  }
  // Give the subscribers time to match, so that nothing is published into the void.
  const auto wait = std::chrono::milliseconds(static_cast<long>(1000 * a.wait_s));
  std::vector<std::string> unmatched;
  for (auto& [topic, w] : writers) {
    if (!w->WaitForReaders(wait)) unmatched.push_back(topic);
  }
  std::map<std::string, int> counts;
  const auto t0 = std::chrono::steady_clock::now();
  const std::uint64_t first_ns = samples.front().receive_time_ns();
  for (const session::Sample& s : samples) {
    if (a.rate > 0.0) {
      const double at_s = static_cast<double>(s.receive_time_ns() - first_ns) * 1e-9 / a.rate;
      std::this_thread::sleep_until(t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                             std::chrono::duration<double>(at_s)));
    }
    writers.at(s.topic())->Write(s.cdr());
    ++counts[s.topic()];
  }
  for (auto& [topic, w] : writers) w->WaitForAcknowledgments(std::chrono::seconds(10));
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json j{{"status", "ok"}, {"session", a.session}, {"samples", samples.size()},
                   {"topics", counts}, {"seconds", seconds}, {"topics_without_subscribers", unmatched}};
  std::ostringstream h;
  h << "replayed " << samples.size() << " samples of " << counts.size() << " topics in " << seconds << " s\n";
  for (const auto& [topic, n] : counts) h << "  " << topic << ": " << n << "\n";
  if (!unmatched.empty()) {
    h << "  without subscribers:";
    for (const auto& t : unmatched) h << " " << t;
    h << "\n";
  }
  Emit(j, h.str(), a.json);
  return kExitOk;
}

}  // namespace

void AddReplayCommand(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ReplayArgs>();
  CLI::App* cmd = app.add_subcommand("replay", "Republish a recorded session (octcal-recorder) over DDS.");
  cmd->add_option("SESSION", args->session, "Session file")->required()->check(CLI::ExistingFile);
  AddDdsOptions(cmd, &args->node);
  cmd->add_option("--rate", args->rate, "Pace: 1 = as recorded, 2 = twice as fast, 0 = as fast as possible")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  cmd->add_option("--topics", args->topics, "Replay only these topics (comma-separated)")->delimiter(',');
  cmd->add_option("--wait", args->wait_s, "Seconds to wait for each topic's first subscriber")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  OnRun(cmd, &args->json, exit_code, [args] { return RunReplay(*args); });
}

}  // namespace octcal::cli
