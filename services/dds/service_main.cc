#include "services/dds/service_main.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "services/dds/log.h"

namespace octcal::dds {
namespace {

sigset_t StopSignals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  return set;
}

// Ends the process when it has not ended `deadline` after stopping began, or at once on a
// further SIGINT/SIGTERM (the signals stay blocked in every thread, so only this thread's
// sigtimedwait receives them now). Detached: the process's end ends it. _exit, because what
// blocks is Fast DDS, whose destructors would block exit() as well.
void StartStopWatchdog(std::chrono::milliseconds deadline) {
  std::thread([deadline] {
    const sigset_t set = StopSignals();
    const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline).count();
    const timespec wait{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
    const int signal = sigtimedwait(&set, nullptr, &wait);
    if (signal == SIGINT || signal == SIGTERM) {
      std::fprintf(stderr, "signal %d while stopping: exiting at once\n", signal);
    } else {
      std::fprintf(stderr, "still not stopped %.1f s after stopping began (Fast DDS blocked?): exiting at once\n",
                   static_cast<double>(deadline.count()) / 1000.0);
    }
    std::fflush(stderr);
    _exit(3);
  }).detach();
}

}  // namespace

void BlockStopSignals() {
  const sigset_t set = StopSignals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}

int RunUntilSignal(const std::function<int()>& run, const std::function<void()>& stop,
                   std::chrono::milliseconds stop_deadline) {
  std::atomic<bool> finished{false};
  int code = 0;
  std::thread worker([&] {
    try {
      code = run();
    } catch (const std::exception& e) {
      Log().error("{}", e.what());
      code = 1;
    }
    finished = true;
  });
  const sigset_t set = StopSignals();
  const timespec period{0, 50'000'000};
  while (!finished) {
    const int signal = sigtimedwait(&set, nullptr, &period);
    if (signal == SIGINT || signal == SIGTERM) {
      Log().info("signal {}: stopping", signal);
      StartStopWatchdog(stop_deadline);
      stop();
      break;
    }
  }
  if (finished) StartStopWatchdog(stop_deadline);
  worker.join();
  return code;
}

void UseStderrLog(const std::string& name) {
  auto logger = spdlog::stderr_logger_mt(name);
  logger->flush_on(spdlog::level::info);
  spdlog::set_default_logger(logger);
}

void AddNodeOptions(CLI::App& app, NodeOptions* options) {
  if (const char* env = std::getenv("OCTCAL_DOMAIN"); env && *env) options->domain_id = std::atoi(env);
  app.add_option("--domain", options->domain_id, "DDS domain id (default: $OCTCAL_DOMAIN or 0)")
      ->check(CLI::Range(0, 232))
      ->capture_default_str();
  app.add_option("--profile", options->profiles_file,
                 "Fast DDS XML profiles (default: $FASTRTPS_DEFAULT_PROFILES_FILE, else the installed "
                 "share/octcal/deploy/fastdds_profiles.xml beside the program, else the source tree's)")
      ->check(CLI::ExistingFile);
  app.add_option("--security-dir", options->security_dir,
                 "DDS Security credentials (deploy/security/make-credentials.sh; default: $OCTCAL_SECURITY_DIR or "
                 "the build tree's security/)");
  app.add_flag(
      "--no-security", [options](std::int64_t) { options->security = false; },
      "Run without DDS Security (logged): for development on a closed host only");
}

void WorkQueue::Post(std::function<void()> work) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    work_.push_back(std::move(work));
  }
  cv_.notify_one();
}

void WorkQueue::Run(std::chrono::milliseconds period, const std::function<void()>& tick) {
  while (!stopped_) {
    std::function<void()> work;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait_for(lock, period, [&] { return stopped_ || !work_.empty(); });
      if (stopped_) return;
      if (!work_.empty()) {
        work = std::move(work_.front());
        work_.pop_front();
      }
    }
    // One failed sample must not take the service down: report it and go on.
    try {
      if (work) work();
      if (tick) tick();
    } catch (const std::exception& e) {
      Log().error("{}", e.what());
    }
  }
}

void WorkQueue::Stop() {
  stopped_ = true;
  cv_.notify_all();
}

}  // namespace octcal::dds
