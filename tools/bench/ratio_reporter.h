#pragma once

/// @file
/// What octcal's benchmark binaries share: Google Benchmark's console output, plus the real time
/// and counters of every run kept so that main can print ratios measured in this one run.

#include <benchmark/benchmark.h>

#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <utility>

#include "common/parallel/process_memory.h"

namespace octcal {

class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      // A repeated benchmark counts by its median (its first repetition pays the warm-up).
      if (r.error_occurred || (r.run_type == Run::RT_Aggregate && r.aggregate_name != "median")) continue;
      seconds_[r.run_name.function_name] = r.GetAdjustedRealTime() / 1e3;  // ms → s
      for (const auto& [name, counter] : r.counters) counters_[{r.run_name.function_name, name}] = counter.value;
    }
    ConsoleReporter::ReportRuns(runs);
  }
  /// Seconds per iteration of a benchmark function (0 when it did not run).
  double seconds(const std::string& function) const {
    const auto it = seconds_.find(function);
    return it == seconds_.end() ? 0.0 : it->second;
  }
  /// A counter of a benchmark function (of its median run when repeated).
  bool has_counter(const std::string& function, const std::string& name) const {
    return counters_.count({function, name}) > 0;
  }
  double counter(const std::string& function, const std::string& name) const { return counters_.at({function, name}); }

 private:
  std::map<std::string, double> seconds_;
  std::map<std::pair<std::string, std::string>, double> counters_;
};

/// A benchmark binary's main: runs what the command line selects, then `print_ratios`. The
/// process keeps its freed memory, as the services and the command line do.
inline int RunBenchmarksWithRatios(int argc, char** argv,
                                   const std::function<void(const RatioReporter&)>& print_ratios) {
  KeepFreedMemoryMapped();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  std::printf("\nRatios measured in this run (the targets of docs/performance.md in parentheses):\n");
  print_ratios(reporter);
  benchmark::Shutdown();
  return 0;
}

}  // namespace octcal
