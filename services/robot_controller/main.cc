// octcal-robot: the robot controller service (the simulated robot by default).

#include "services/robot_controller/robot_controller.h"

int main(int argc, char** argv) {
  octcal::RobotControllerOptions o;
  CLI::App app(
      "Robot controller: runs a trajectory when a calibration control asks for one and, after each "
      "settled move, asks for an OCT acquisition and waits for it.",
      "octcal-robot");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--dataset", o.dataset, "Replay this dataset's robot positions (default: the simulated robot)")
      ->check(CLI::ExistingDirectory);
  octcal::cli::AddWorldOptions(app, &o.world);
  app.add_option("--step", o.step_mm, "Step of the paper's trajectories (mm)")->capture_default_str();
  app.add_option("--random-moves", o.random_moves, "Moves of the random trajectory")->capture_default_str();
  app.add_option("--cube", o.cube_mm, "Side of the random trajectory's cube (mm)")->capture_default_str();
  app.add_option("--trajectory-file", o.custom_trajectory_file,
                 "Trajectory \"custom\": JSON array of [x, y, z] offsets from the start (mm)")
      ->check(CLI::ExistingFile);
  app.add_option("--slides", o.slides, "Flat-slide acquisitions before each calibration run (distortion calibration)")
      ->capture_default_str();
  app.add_option("--acquisition-timeout", o.acquisition_timeout_s, "Seconds to wait for each acquisition")
      ->capture_default_str();
  app.add_option("--request-resend", o.request_resend_s,
                 "Seconds after which an unanswered acquisition request is sent again (the acquisition serves it once)")
      ->capture_default_str();
  app.add_option("--retries", o.retries, "Requests re-sent after a timeout before a run is aborted")
      ->capture_default_str();
  app.add_option("--settle", o.settle_s, "Seconds to wait after each move before acquiring")->capture_default_str();
  app.add_option("--autostart", o.autostart,
                 "Run this trajectory (1, 2, random, custom, dataset) once without a control");
  app.add_option("--truth-out", o.truth_out, "Simulated robot: write the hidden truth of each run here (for demos)");
  return octcal::dds::ServiceMain<octcal::RobotController>(
      app, argc, argv, [&] { return std::make_unique<octcal::RobotController>(o); });
}
