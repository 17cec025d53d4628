#pragma once

/// @file
/// What every `octcal` subcommand shares: the output contract of design.md §3 (one JSON object on
/// stdout with --json, human text otherwise; a one-line reason on stderr and a non-zero exit
/// on failure) and a progress bar for terminals.

#include <functional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "common/detection/needle_detector.h"
#include "services/dds/node.h"

namespace octcal::cli {

/// Exit codes: 0 ok, 1 the input could not be honoured or the job failed, 2 usage error.
constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;

/// Prints `result` (a JSON object with "status") as JSON or as `human` text.
void Emit(const nlohmann::json& result, const std::string& human, bool json);

/// Reports a failure: `reason` on stderr (one line) and, with --json, {"status": reason, ...}
/// merged with `partial` on stdout. Returns kExitFailure.
int Fail(const std::string& reason, bool json, nlohmann::json partial = nlohmann::json::object());

/// Runs `body`, turning any exception into Fail(what()).
int Guarded(bool json, const std::function<int()>& body);

/// Adds `--json` (into *json) to `cmd` and runs `run` under Guarded when `cmd` is chosen,
/// storing its exit code in *exit_code.
void OnRun(CLI::App* cmd, bool* json, int* exit_code, std::function<int()> run);

/// The DDS commands' options: the services' (--domain, --profile, --security-dir,
/// --no-security) and --security-role, the identity to take (default operator: the operator's
/// console; navigation for a read-only client on the navigation host).
void AddDdsOptions(CLI::App* cmd, dds::NodeOptions* node);

/// A one-line progress bar on stderr, drawn only when stderr is a terminal.
class Progress {
 public:
  Progress(std::string label, int total);
  ~Progress();
  void Update(int done);

 private:
  std::string label_;
  int total_;
  bool enabled_;
};

/// Mean, median (the upper middle) and max of a list; zeros for an empty one.
struct Stats {
  double mean = 0.0, median = 0.0, max = 0.0;
};
Stats Summarise(std::vector<double> values);
nlohmann::json StatsJson(const Stats& s);

/// The detection result as JSON (design.md §3: status, tip_mm, tip_raw_mm, quality, timings).
nlohmann::json DetectionJson(const NeedleDetection& d, const NeedleDetectorOptions& o);

/// Registers the subcommands (each in its own file); a command stores its exit code.
void AddSimulateCommand(CLI::App& app, int* exit_code);
void AddDistortionCalibrateCommand(CLI::App& app, int* exit_code);
void AddDetectCommand(CLI::App& app, int* exit_code);
void AddCalibrateCommand(CLI::App& app, int* exit_code);
void AddEvaluateCommand(CLI::App& app, int* exit_code);
void AddTopicsCommand(CLI::App& app, int* exit_code);
void AddEchoCommand(CLI::App& app, int* exit_code);
void AddReplayCommand(CLI::App& app, int* exit_code);
void AddExperimentCommand(CLI::App& app, int* exit_code);
void AddTrackCommand(CLI::App& app, int* exit_code);

}  // namespace octcal::cli
