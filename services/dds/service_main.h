#pragma once

/// @file
/// What every service's `main` shares (the Fast DDS examples' shape): block SIGINT/SIGTERM
/// before any thread starts, build the service, run it on a thread, wait for a signal (or for
/// Run to end by itself), Stop, join, and return an exit code. Nothing runs in a signal handler.

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <string>

#include <CLI/CLI.hpp>

#include "common/parallel/process_memory.h"
#include "services/dds/node.h"

namespace octcal::dds {

/// `options` when options.IsValid(&why); else throws std::invalid_argument("SERVICE: why").
template <typename Options>
const Options& Validated(const Options& options, const std::string& service) {
  std::string why;
  if (!options.IsValid(&why)) throw std::invalid_argument(service + ": " + why);
  return options;
}

/// `options` with the participant named `name` (what `octcal topics` and discovery tools show).
inline NodeOptions NamedNode(NodeOptions options, const std::string& name) {
  options.name = name;
  return options;
}
/// The same with the participant's DDS Security role (deploy/security/roles.txt).
inline NodeOptions NamedNode(NodeOptions options, const std::string& name, const std::string& security_role) {
  options.name = name;
  options.security_role = security_role;
  return options;
}

/// Blocks SIGINT and SIGTERM in the calling thread; threads started later inherit the mask, so
/// only RunUntilSignal's sigtimedwait receives them. Call first in main.
void BlockStopSignals();

/// How long a service has to end once it stops (by a signal, or its Run returning) before the
/// watchdog ends the process: Fast DDS 2.9 can block a write, a read or the deletion of a reader
/// for ever (docs/faults.md), and a service must still stop.
inline constexpr std::chrono::milliseconds kStopDeadline{10000};

/// Runs `run` on a thread until it returns or SIGINT/SIGTERM arrives (then calls `stop` and
/// waits for `run`). Returns run's exit code (0 after a signal unless run says otherwise).
/// From then on a watchdog runs: if the process has not ended `stop_deadline` later (what
/// follows, e.g. the service's DDS entities being deleted, included), or when a second
/// SIGINT/SIGTERM comes, it logs why and ends the process at once (_exit, code 3).
int RunUntilSignal(const std::function<int()>& run, const std::function<void()>& stop,
                   std::chrono::milliseconds stop_deadline = kStopDeadline);

/// Logs go to stderr (stdout is for results), each line tagged with the service's name.
void UseStderrLog(const std::string& name);

/// --domain (default: $OCTCAL_DOMAIN or 0), --profile, --security-dir and --no-security.
void AddNodeOptions(CLI::App& app, NodeOptions* options);

/// Parses, builds and runs a service: the whole of a service's main. `make` builds the service
/// after parsing (throwing on failure, which is reported in one line with exit code 1).
template <typename Service>
int ServiceMain(CLI::App& app, int argc, char** argv, const std::function<std::unique_ptr<Service>()>& make) {
  KeepFreedMemoryMapped();
  BlockStopSignals();
  UseStderrLog(app.get_name());
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  std::unique_ptr<Service> service;
  try {
    service = make();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: %s\n", app.get_name().c_str(), e.what());
    return 1;
  }
  const int code = RunUntilSignal([&] { return service->Run(); }, [&] { service->Stop(); });
  service.reset();  // its DDS entities deleted while the stop watchdog runs
  return code;
}

/// A service's own thread: listener callbacks Post work, Run executes it in order.
class WorkQueue {
 public:
  void Post(std::function<void()> work);
  /// Executes posted work until Stop(); calls `tick` (if set) at least every `period`.
  void Run(std::chrono::milliseconds period = std::chrono::milliseconds(100), const std::function<void()>& tick = {});
  void Stop();
  bool stopped() const { return stopped_; }
  const std::atomic<bool>* stop_flag() const { return &stopped_; }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> work_;
  std::atomic<bool> stopped_{false};
};

}  // namespace octcal::dds
