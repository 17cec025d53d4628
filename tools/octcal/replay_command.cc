// octcal replay SESSION: republishes a recorded session's samples at their original pace (or
// faster), so that services see the run again. The session is read one record at a time, so
// memory stays at a few samples whatever the file's size.

#include <algorithm>
#include <chrono>
#include <map>
#include <memory>
#include <sstream>
#include <thread>

#include "idl/session_file.h"
#include "services/dds/service_main.h"
#include "services/dds/topic_types.h"
#include "tools/octcal/cdr_republisher.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

using Clock = std::chrono::steady_clock;

struct ReplayArgs {
  dds::NodeOptions node;
  std::string session;
  double rate = 1.0;
  std::vector<std::string> topics;
  double wait_s = 5.0;
  double stall_s = 60.0;
  bool restamp = false;
  bool json = false;
};

int RunReplay(const ReplayArgs& a) {
  for (const std::string& t : a.topics) {
    if (!dds::VisitTopic(t, [](auto, const dds::TopicSpec&) {})) {
      return Fail("--topics: \"" + t + "\" is not one of octcal's: " + dds::TopicNames(), a.json);
    }
  }
  SessionReader reader(a.session);  // throws naming the file when it is not a session

  dds::NodeOptions node_options = a.node;
  node_options.name = "octcal replay";
  dds::Node node(node_options);
  std::map<std::string, std::unique_ptr<CdrRepublisher>> writers;
  std::vector<std::string> unmatched;
  std::map<std::string, int> counts;
  const auto wait = std::chrono::milliseconds(static_cast<long>(1000 * a.wait_s));
  const auto stall = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.stall_s));
  std::uint64_t replayed = 0, first_ns = 0;
  Clock::time_point t0;
  Clock::duration waited{};  // for subscribers to match: not part of the recorded pace
  session::Sample s;
  while (reader.Next(&s)) {
    const std::string where = a.session + ": record " + std::to_string(reader.records()) + " (" + s.topic() + ")";
    if (!a.topics.empty() && std::find(a.topics.begin(), a.topics.end(), s.topic()) == a.topics.end()) continue;
    auto writer = writers.find(s.topic());
    if (writer == writers.end()) {
      const bool known = dds::VisitTopic(s.topic(), [&](auto, const dds::TopicSpec& spec) {
        if (spec.type != s.type()) {
          throw std::runtime_error(where + ": recorded as " + s.type() + ", octcal's is " + std::string(spec.type));
        }
      });
      if (!known) throw std::runtime_error(where + ": not one of octcal's topics");
      auto created = std::make_unique<CdrRepublisher>(node, s.topic());
      // Give the subscribers time to match, so that nothing is published into the void.
      const auto before = Clock::now();
      if (!created->WaitForReaders(wait)) unmatched.push_back(s.topic());
      waited += Clock::now() - before;
      writer = writers.emplace(s.topic(), std::move(created)).first;
    }
    if (replayed == 0) {
      t0 = Clock::now();
      waited = {};
      first_ns = s.receive_time_ns();
    }
    if (a.rate > 0.0 && s.receive_time_ns() > first_ns) {
      const double at_s = static_cast<double>(s.receive_time_ns() - first_ns) * 1e-9 / a.rate;
      std::this_thread::sleep_until(t0 + waited +
                                    std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(at_s)));
    }
    try {
      writer->second->Write(s.mutable_cdr(), a.restamp, stall);
    } catch (const std::exception& e) {
      throw std::runtime_error(where + ": " + e.what());
    }
    ++counts[s.topic()];
    ++replayed;
  }
  if (replayed == 0) return Fail(a.session + ": no samples to replay", a.json);
  for (auto& [topic, w] : writers) w->WaitForAcknowledgments(std::chrono::seconds(10));
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  nlohmann::json j{{"status", "ok"},   {"session", a.session}, {"samples", replayed},
                   {"topics", counts}, {"seconds", seconds},   {"topics_without_subscribers", unmatched}};
  std::ostringstream h;
  h << "replayed " << replayed << " samples of " << counts.size() << " topics in " << seconds << " s\n";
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
  cmd->add_option("--rate", args->rate,
                  "Pace: 1 = as recorded, 2 = twice as fast, 0 = as fast as the readers take them (a slower "
                  "reader always paces the replay: nothing is dropped)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--topics", args->topics, "Replay only these topics (comma-separated)")->delimiter(',');
  cmd->add_option("--wait", args->wait_s, "Seconds to wait for each topic's first subscriber")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--stall", args->stall_s, "Fail when the readers of a topic take nothing for this many seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--restamp", args->restamp,
                "Set each sample's source time to when it is republished (latency measurements)");
  OnRun(cmd, &args->json, exit_code, [args] { return RunReplay(*args); });
}

}  // namespace octcal::cli
