#include "tools/octcal/cli_common.h"

#include <algorithm>
#include <numeric>

#include <unistd.h>

#include <cstdio>
#include <iostream>

#include "services/dds/service_main.h"

namespace octcal::cli {

void Emit(const nlohmann::json& result, const std::string& human, bool json) {
  if (json) {
    std::cout << result.dump() << std::endl;
  } else {
    std::cout << human;
    if (!human.empty() && human.back() != '\n') std::cout << '\n';
    std::cout.flush();
  }
}

int Fail(const std::string& reason, bool json, nlohmann::json partial) {
  std::string line = reason;
  for (char& c : line) {
    if (c == '\n') c = ' ';
  }
  std::cerr << "octcal: " << line << std::endl;
  if (json) {
    partial["status"] = line;
    std::cout << partial.dump() << std::endl;
  }
  return kExitFailure;
}

int Guarded(bool json, const std::function<int()>& body) {
  try {
    return body();
  } catch (const std::exception& e) {
    return Fail(e.what(), json);
  }
}

void AddDdsOptions(CLI::App* cmd, dds::NodeOptions* node) {
  dds::AddNodeOptions(*cmd, node);
  node->security_role = "operator";
  cmd->add_option("--security-role", node->security_role,
                  "DDS Security identity in the credentials folder (deploy/security/roles.txt)")
      ->capture_default_str();
}

void OnRun(CLI::App* cmd, bool* json, int* exit_code, std::function<int()> run) {
  cmd->add_flag("--json", *json, "Print one JSON object on stdout");
  cmd->callback([json, exit_code, run = std::move(run)] { *exit_code = Guarded(*json, run); });
}

Progress::Progress(std::string label, int total)
    : label_(std::move(label)), total_(total), enabled_(isatty(STDERR_FILENO) != 0) {}

Progress::~Progress() {
  if (enabled_) std::fprintf(stderr, "\n");
}

void Progress::Update(int done) {
  if (!enabled_ || total_ <= 0) return;
  const int width = 30;
  const int filled = width * done / total_;
  std::fprintf(stderr, "\r%s [%s%s] %d/%d", label_.c_str(), std::string(static_cast<std::size_t>(filled), '#').c_str(),
               std::string(static_cast<std::size_t>(width - filled), '.').c_str(), done, total_);
  std::fflush(stderr);
}

Stats Summarise(std::vector<double> v) {
  Stats s;
  if (v.empty()) return s;
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
  std::sort(v.begin(), v.end());
  s.median = v[v.size() / 2];
  s.max = v.back();
  return s;
}

nlohmann::json StatsJson(const Stats& s) { return {{"mean", s.mean}, {"median", s.median}, {"max", s.max}}; }

}  // namespace octcal::cli
