#include "services/options/world_options.h"

#include <stdexcept>

namespace octcal::cli {

SimulatedWorldOptions WorldArgs::ToOptions() const {
  const auto volume_size = Parse(kVolumeSizeNames, size);
  if (!volume_size) throw std::invalid_argument("--size " + size + ": expected " + NameList(kVolumeSizeNames));
  SimulatedWorldOptions o;
  o.geometry = PaperGeometry(*volume_size);
  o.realism.added_noise_sigma = noise_sigma;
  o.realism.threads = render_threads;
  o.ball = ball;
  o.retina = !no_retina;
  o.full_poses = poses;
  o.seed = seed;
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("simulated world: " + error);
  return o;
}

void AddWorldOptions(CLI::App& app, WorldArgs* a) {
  app.add_option("--size", a->size, "Simulated volumes: full (512×128×1024), small (256×64×512) or tiny (128×32×256)")
      ->check(CLI::IsMember(Names(kVolumeSizeNames)))
      ->capture_default_str();
  app.add_option("--seed", a->seed, "Seed of the simulated world (robot and OCT must agree)")->capture_default_str();
  app.add_option("--noise-sigma", a->noise_sigma, "Gaussian noise added to every B-scan (grey levels)")
      ->check(CLI::Range(0.0, 255.0))
      ->capture_default_str();
  app.add_flag("--ball", a->ball, "The reference ball is glued on the needle");
  app.add_flag("--poses", a->poses, "The robot reports full flange poses and rotates the tool");
  app.add_flag("--no-retina", a->no_retina, "No eye phantom under the needle");
  app.add_option("--render-threads", a->render_threads, "Threads of the simulated OCT's renderer")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
}

}  // namespace octcal::cli
