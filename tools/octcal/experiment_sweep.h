#pragma once

/// @file
/// `octcal experiment --part sweep`: the variety sweep (docs/simulation.md), resumable in pieces.

#include <string>

#include <CLI/CLI.hpp>

#include "common/evaluation/variety_sweep.h"

namespace octcal::cli {

struct SweepArgs {
  std::string rolls = "0:330:30";
  std::string bevels = "12,20,30";
  std::string sigmas = "0,20";
  std::string seeds = "1,2,3";
  std::string sizes = "full";
  std::string methods = "axis,end,paper";
  double budget_min = 14.0;
};

/// Adds the --sweep-* options to `cmd`.
void AddSweepOptions(CLI::App* cmd, SweepArgs* args);

/// Runs the scenes of the grid not yet in OUT/sweep/ (until the budget), then writes the table of
/// every scene there: OUT/sweep/sweep.md and sweep.json. Throws std::invalid_argument on a bad list.
int RunSweep(const SweepArgs& args, const std::string& out, int threads, bool json);

}  // namespace octcal::cli
