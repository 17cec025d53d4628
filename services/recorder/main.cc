// octcal-recorder: records octcal's topics to a session file (replay with `octcal replay`).

#include "services/recorder/recorder.h"

int main(int argc, char** argv) {
  octcal::RecorderOptions o;
  bool no_volumes = false;
  CLI::App app(
      "Recorder: writes every sample of octcal's topics to a session file (Protobuf container of CDR "
      "samples with topic, type and times).",
      "octcal-recorder");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--out", o.out, "Session file to write")->required();
  app.add_option("--topics", o.topics, "Record only these topics (default: all)")->delimiter(',');
  app.add_flag("--no-volumes", no_volumes, "Do not record volumes (octcal/oct/volume, octcal/oct/slide)");
  app.add_option("--zstd-level", o.zstd_level, "zstd level of volumes and other samples of 4 KiB or more (0: none)")
      ->capture_default_str();
  app.parse_complete_callback([&] { o.volumes = !no_volumes; });
  return octcal::dds::ServiceMain<octcal::Recorder>(app, argc, argv,
                                                    [&] { return std::make_unique<octcal::Recorder>(o); });
}
