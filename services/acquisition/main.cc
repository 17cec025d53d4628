// octcal-acquisition: the volume acquisition service (the simulated OCT by default).

#include "services/acquisition/acquisition.h"

int main(int argc, char** argv) {
  octcal::AcquisitionOptions o;
  CLI::App app("Volume acquisition: answers every acquisition request with a raw OCT volume and a status.",
               "octcal-acquisition");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--dataset", o.dataset, "Replay this dataset's volumes (default: the simulated OCT)")
      ->check(CLI::ExistingDirectory);
  octcal::cli::AddWorldOptions(app, &o.world);
  app.add_option("--slide-tilt", o.slide_tilt_deg, "Simulated slides: tilt bound about both lateral axes (deg)")
      ->capture_default_str();
  app.add_option("--subscriber-wait", o.subscriber_wait_s, "Seconds a volume waits for its first subscriber")
      ->capture_default_str();
  app.add_option("--volume-readers", o.volume_readers,
                 "Readers each volume topic's first volume waits for (e.g. 2 with a recorder beside the tip detection)")
      ->capture_default_str();
  return octcal::dds::ServiceMain<octcal::Acquisition>(app, argc, argv,
                                                       [&] { return std::make_unique<octcal::Acquisition>(o); });
}
