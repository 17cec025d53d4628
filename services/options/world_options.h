#pragma once

/// @file
/// The simulated world's options, shared by the simulated robot and the simulated OCT: both
/// build the same world from them (same seed ⇒ same hidden mount, tool and noise), and nothing
/// else sees it.

#include <string>

#include <CLI/CLI.hpp>

#include "common/simulation/simulated_world.h"

namespace octcal::cli {

struct WorldArgs {
  std::string size = "small";
  std::uint64_t seed = 1;
  double noise_sigma = 0.0;
  bool ball = false;
  bool poses = false;
  bool no_retina = false;
  int render_threads = 1;

  /// Throws std::invalid_argument naming the option that is wrong.
  SimulatedWorldOptions ToOptions() const;
};

/// --size, --seed, --noise-sigma, --ball, --poses, --no-retina, --render-threads.
void AddWorldOptions(CLI::App& app, WorldArgs* args);

}  // namespace octcal::cli
