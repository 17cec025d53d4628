// A volume writer for the fault tests (a process of its own, so that a test can kill it): writes
// `count` tiny volumes on octcal/oct/volume, each once the reader has taken the one before
// (histories of 1), printing "wrote MOVE" after each, then waits for SIGTERM (and then deletes
// its writer, as a replay that ends does) or SIGKILL.
//
// Usage: volume_writer_helper DOMAIN FIRST_MOVE COUNT

#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "services/dds/conversions.h"
#include "services/dds/node.h"
#include "services/dds/topic_types.h"
#include "tests/volume_pattern.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: %s DOMAIN FIRST_MOVE COUNT\n", argv[0]);
    return 2;
  }
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop, nullptr);
  try {
    octcal::dds::NodeOptions options;
    options.domain_id = std::atoi(argv[1]);
    options.name = "volume writer helper";
    options.security_role = "acquisition";  // DDS Security: the one role that writes volumes
    octcal::dds::Node node(options);
    octcal::dds::Writer<octcal::dds::OctVolumeTypeSupport> writer(node, octcal::dds::kVolume);
    if (!writer.WaitForReaders(1, std::chrono::seconds(20))) throw std::runtime_error("no reader within 20 s");
    // The reader may match this writer a little after this writer matched it, and a volatile
    // sample written in between never reaches it (eProsima/Fast-DDS#2641). On a loaded two-core
    // machine that "little" reached past 500 ms (1 lost volume in a full-suite run): 2 s.
    std::this_thread::sleep_for(std::chrono::seconds(2));
    const auto first = static_cast<std::uint32_t>(std::atoi(argv[2]));
    const int count = std::atoi(argv[3]);
    for (std::uint32_t move = first; move < first + static_cast<std::uint32_t>(count); ++move) {
      octcal::msg::OctVolume sample = octcal::testing::PatternVolume(move);
      if (!writer.WriteWithin(sample, std::chrono::seconds(20), std::chrono::milliseconds(5))) {
        throw std::runtime_error("volume " + std::to_string(move) + " not taken within 20 s");
      }
      std::printf("wrote %u\n", move);
      std::fflush(stdout);
    }
    int signal = 0;
    sigwait(&stop, &signal);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "volume_writer_helper: %s\n", e.what());
    return 1;
  }
  return 0;
}
