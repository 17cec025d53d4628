#pragma once

/// @file
/// Child processes for end-to-end tests: spawn with stdout/stderr to files, signal, wait with
/// a timeout, and never leave one behind (the destructor kills what still runs).

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace octcal::testing {

class Process {
 public:
  /// Starts argv[0] with `argv`, stdout to `log_stem`.out and stderr to `log_stem`.err.
  /// Throws std::runtime_error if it cannot be started.
  Process(const std::vector<std::string>& argv, const std::string& log_stem);
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  void Signal(int signal) const;
  pid_t pid() const { return pid_; }
  /// The exit code (128 + n when killed by signal n) once it ends within `timeout`.
  std::optional<int> WaitFor(std::chrono::milliseconds timeout);
  bool Running();
  std::string Stdout() const;
  std::string Stderr() const;

 private:
  pid_t pid_ = -1;
  std::optional<int> exit_code_;
  std::string out_, err_;
};

/// Runs to completion (up to `timeout`); returns the exit code, stdout in *out.
int RunToEnd(const std::vector<std::string>& argv, const std::string& log_stem, std::string* out,
             std::chrono::seconds timeout = std::chrono::seconds(600));

/// An empty folder `stem`_PID in the temporary directory (made again if it was there): CTest
/// runs tests in parallel processes, each gets its own.
std::filesystem::path FreshTempDir(const std::string& stem);

/// For a failed test: the last `chars` characters of each process's stderr, under its name.
void PrintStderrTails(const std::vector<std::unique_ptr<Process>>& processes, const std::vector<std::string>& names,
                      std::size_t chars = 3000);

}  // namespace octcal::testing
