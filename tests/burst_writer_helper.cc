// A volume writer for the live-mode test (a process of its own, as the acquisition is): loads a
// dataset's frames (frame_*.nrrd, in name order) and writes BURSTS bursts of COUNT volumes on
// octcal/oct/volume, each as fast as the readers let it, volume m (move m, acquisition m + 1, run
// 1) being frame m mod the frame count, so that a tip names the voxels it came from. Prints
// "wrote M" after each volume and "burst B done" after each burst; waits for SIGUSR1 before the
// next burst; after the last prints "done" and waits for SIGTERM (which ends it at any wait).
//
// Usage: burst_writer_helper DOMAIN DATASET_DIR COUNT [BURSTS]   (BURSTS: 1 unless given)

#include <signal.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "common/io/nrrd.h"
#include "services/dds/conversions.h"
#include "services/dds/node.h"
#include "services/dds/topic_types.h"

int main(int argc, char** argv) {
  if (argc != 4 && argc != 5) {
    std::fprintf(stderr, "usage: %s DOMAIN DATASET_DIR COUNT [BURSTS]\n", argv[0]);
    return 2;
  }
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGUSR1);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  try {
    std::vector<std::filesystem::path> files;
    for (const auto& entry : std::filesystem::directory_iterator(argv[2])) {
      const std::string name = entry.path().filename().string();
      if (name.rfind("frame_", 0) == 0 && entry.path().extension() == ".nrrd") files.push_back(entry.path());
    }
    std::sort(files.begin(), files.end());
    if (files.empty()) throw std::runtime_error(std::string("no frame_*.nrrd in ") + argv[2]);
    std::vector<octcal::msg::OctVolume> frames;
    for (const auto& f : files) frames.push_back(octcal::dds::ToMsg(octcal::ReadNrrd(f), {}, false));
    const int count = std::atoi(argv[3]);
    const int bursts = argc == 5 ? std::atoi(argv[4]) : 1;
    if (count < 1 || bursts < 1) throw std::runtime_error("COUNT and BURSTS must be at least 1");

    octcal::dds::NodeOptions options;
    options.domain_id = std::atoi(argv[1]);
    options.security_role = "acquisition";  // DDS Security: the one role that writes volumes
    options.name = "burst writer helper";
    octcal::dds::Node node(options);
    octcal::dds::Writer<octcal::dds::OctVolumeTypeSupport> writer(node, octcal::dds::kVolume);
    if (!writer.WaitForReaders(1, std::chrono::seconds(20))) throw std::runtime_error("no reader within 20 s");
    // A volatile sample written just after matching can miss a reader that matches a little
    // later (eProsima/Fast-DDS#2641; volume_writer_helper.cc): 2 s.
    std::this_thread::sleep_for(std::chrono::seconds(2));
    int signal = 0;
    for (int burst = 1, m = 0; burst <= bursts; ++burst) {
      if (burst > 1) {
        sigwait(&signals, &signal);
        if (signal == SIGTERM) return 0;
      }
      for (const int end = m + count; m < end; ++m) {
        octcal::msg::OctVolume& sample = frames[static_cast<std::size_t>(m) % frames.size()];
        sample.header(octcal::dds::MakeHeader(1, static_cast<std::uint32_t>(m), static_cast<std::uint32_t>(m + 1)));
        if (!writer.WriteWithin(sample, std::chrono::seconds(60), std::chrono::microseconds(200))) {
          throw std::runtime_error("volume " + std::to_string(m) + " not taken within 60 s");
        }
        std::printf("wrote %d\n", m);
        std::fflush(stdout);
      }
      std::printf("burst %d done\n", burst);
      std::fflush(stdout);
    }
    std::printf("done\n");
    std::fflush(stdout);
    do {
      sigwait(&signals, &signal);
    } while (signal != SIGTERM);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "burst_writer_helper: %s\n", e.what());
    return 1;
  }
  return 0;
}
