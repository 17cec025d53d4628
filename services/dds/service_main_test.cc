// A service stops on SIGINT/SIGTERM even when what it waits on never returns (Fast DDS 2.9 can
// block a write, a read or a reader's deletion for ever): the stop watchdog ends the process
// after its deadline, or at once on a second signal. Each case runs in a child process.

#include "services/dds/service_main.h"

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <optional>
#include <thread>

#include <gtest/gtest.h>

namespace octcal {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// Starts a child that runs RunUntilSignal with `stops` telling whether Stop ends Run.
pid_t StartService(bool stops, std::chrono::milliseconds deadline) {
  const pid_t pid = fork();
  if (pid == 0) {
    dds::BlockStopSignals();
    std::atomic<bool> stop{false};
    const int code = dds::RunUntilSignal(
        [&] {
          while (!stop || !stops) std::this_thread::sleep_for(5ms);  // a blocked Run when !stops
          return 0;
        },
        [&] { stop = true; }, deadline);
    _exit(code);
  }
  return pid;
}

// The child's exit code once it ends within `timeout`.
std::optional<int> WaitFor(pid_t pid, std::chrono::milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(5ms);
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);
  return std::nullopt;
}

TEST(ServiceMainTest, AServiceThatStopsExitsWithItsCode) {
  const pid_t pid = StartService(true, 5000ms);
  std::this_thread::sleep_for(200ms);
  kill(pid, SIGTERM);
  EXPECT_EQ(WaitFor(pid, 3000ms), std::optional<int>(0));
}

TEST(ServiceMainTest, ABlockedServiceIsEndedByTheWatchdogAfterItsDeadline) {
  const pid_t pid = StartService(false, 500ms);
  std::this_thread::sleep_for(200ms);
  const auto signalled = Clock::now();
  kill(pid, SIGINT);
  EXPECT_EQ(WaitFor(pid, 5000ms), std::optional<int>(3));
  // Not before the deadline (the service had its chance), and well before the 5 s wait.
  EXPECT_GE(Clock::now() - signalled, 500ms);
}

TEST(ServiceMainTest, ASecondSignalEndsABlockedServiceAtOnce) {
  const pid_t pid = StartService(false, 60000ms);
  std::this_thread::sleep_for(200ms);
  kill(pid, SIGTERM);
  std::this_thread::sleep_for(200ms);
  kill(pid, SIGTERM);
  // Far from the 60 s deadline: the second signal did it.
  EXPECT_EQ(WaitFor(pid, 5000ms), std::optional<int>(3));
}

}  // namespace
}  // namespace octcal
