// An integrator's first program against the installed package: simulate trajectory #1 at small
// size, detect each tip, register, and judge the calibration against the simulator's truth.
// Exit 0 only when most frames give a tip, the registration succeeds and the calibration is right.
#include <cstdio>
#include <vector>

#include "common/detection/needle_detector.h"
#include "common/registration/registration.h"
#include "common/simulation/simulated_world.h"

int main() {
  using namespace octcal;
  SimulatedWorldOptions world_options;
  world_options.geometry = PaperGeometry(VolumeSize::kSmall);
  const SimulatedWorld world(world_options);

  std::vector<PointPair> pairs;
  std::vector<SimulatedFrame> frames;
  const std::vector<Eigen::Vector3d> trajectory = PaperTrajectory1();
  for (std::size_t f = 0; f < trajectory.size(); ++f) {
    SimulatedFrame frame = world.Acquire(trajectory[f], static_cast<int>(f));
    const NeedleDetection d = DetectNeedle(frame.volume, world_options.distortion, NeedleDetectorOptions{});
    if (!d.ok()) {  // a refusal is a status with its reason, never a tip
      std::printf("frame %zu refused: %s: %s\n", f, ToString(d.status).c_str(), d.message.c_str());
      continue;
    }
    pairs.push_back({d.tip_mm, frame.reported_position_mm, std::nullopt});
    frames.push_back(std::move(frame));
  }
  if (pairs.size() < 25) {
    std::fprintf(stderr, "only %zu of %zu frames gave a tip\n", pairs.size(), trajectory.size());
    return 1;
  }
  const RegistrationSummary X = Register(pairs, RegistrationOptions{});
  if (!X.ok()) {
    std::fprintf(stderr, "registration: %s: %s\n", ToString(X.status).c_str(), X.message.c_str());
    return 1;
  }
  // The calibration's error where it matters: the true tip, mapped, against where the robot
  // reported its tool (the tip's constant offset from the tool is part of T).
  double worst_mm = 0.0;
  for (const SimulatedFrame& frame : frames) {
    worst_mm = std::max(worst_mm, (X.Apply(frame.truth.p_Tip_O) - frame.reported_position_mm).norm());
  }
  std::printf("octcal consumer: %zu tips, FLE %.2f um RMS, worst true-tip error %.2f um\n", pairs.size(),
              1000.0 * X.fle_rms_mm, 1000.0 * worst_mm);
  // Small volumes sample 48 µm between B-scans; the detector's sub-slice tip keeps the worst
  // true-tip error of a 31-pair calibration inside half a B-scan spacing (~10 µm seen).
  return worst_mm < 0.024 ? 0 : 1;
}
