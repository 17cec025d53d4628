// octcal: marker-free OCT hand-eye calibration, command line. See README.md.

#include <CLI/CLI.hpp>

#include "common/parallel/process_memory.h"
#include "tools/octcal/cli_common.h"

int main(int argc, char** argv) {
  octcal::KeepFreedMemoryMapped();
  CLI::App app{
      "octcal — marker-free, online hand-eye calibration of a surgical robot against a "
      "microscope-integrated OCT (Zhou, Hamad et al., RA-L 2018). Units: mm and s."};
  app.require_subcommand(1);
  app.set_version_flag("--version", "octcal 0.1.0");
  app.failure_message(
      [](const CLI::App*, const CLI::Error& e) { return std::string("octcal: ") + e.what() + " (see --help)\n"; });
  int exit_code = octcal::cli::kExitOk;
  octcal::cli::AddSimulateCommand(app, &exit_code);
  octcal::cli::AddDistortionCalibrateCommand(app, &exit_code);
  octcal::cli::AddDetectCommand(app, &exit_code);
  octcal::cli::AddCalibrateCommand(app, &exit_code);
  octcal::cli::AddEvaluateCommand(app, &exit_code);
  octcal::cli::AddTopicsCommand(app, &exit_code);
  octcal::cli::AddEchoCommand(app, &exit_code);
  octcal::cli::AddReplayCommand(app, &exit_code);
  octcal::cli::AddExperimentCommand(app, &exit_code);
  octcal::cli::AddTrackCommand(app, &exit_code);
  CLI11_PARSE(app, argc, argv);
  return exit_code;
}
