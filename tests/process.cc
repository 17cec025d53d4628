#include "tests/process.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <thread>

extern char** environ;

namespace octcal::testing {
namespace {

std::string Slurp(const std::string& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

Process::Process(const std::vector<std::string>& argv, const std::string& log_stem)
    : out_(log_stem + ".out"), err_(log_stem + ".err") {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  // The test's own blocked signals must not be inherited: children decide their own.
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none;
  sigemptyset(&none);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK);
  const int rc = posix_spawn(&pid_, args[0], &actions, &attr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) throw std::runtime_error("cannot start " + argv[0]);
}

Process::~Process() {
  if (Running()) {
    kill(pid_, SIGKILL);
    WaitFor(std::chrono::seconds(5));
  }
}

void Process::Signal(int signal) const { kill(pid_, signal); }

std::optional<int> Process::WaitFor(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!exit_code_) {
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      break;
    }
    if (std::chrono::steady_clock::now() > deadline) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return exit_code_;
}

bool Process::Running() { return !WaitFor(std::chrono::milliseconds(0)); }

std::string Process::Stdout() const { return Slurp(out_); }
std::string Process::Stderr() const { return Slurp(err_); }

int RunToEnd(const std::vector<std::string>& argv, const std::string& log_stem, std::string* out,
             std::chrono::seconds timeout) {
  Process p(argv, log_stem);
  const std::optional<int> code = p.WaitFor(timeout);
  if (out) *out = p.Stdout();
  return code.value_or(-1);
}

std::filesystem::path FreshTempDir(const std::string& stem) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / (stem + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

void PrintStderrTails(const std::vector<std::unique_ptr<Process>>& processes, const std::vector<std::string>& names,
                      std::size_t chars) {
  for (std::size_t k = 0; k < processes.size(); ++k) {
    const std::string err = processes[k]->Stderr();
    std::cerr << "---- " << names[k] << " (last lines of stderr)\n"
              << err.substr(err.size() > chars ? err.size() - chars : 0) << "\n";
  }
}

}  // namespace octcal::testing
