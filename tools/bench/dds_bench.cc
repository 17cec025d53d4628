// DDS volume transport (issue #4, benchmark 3): full-size volumes (512 × 128 × 1024 uint8,
// 64 MiB) from a writer to a reader on one host, through deploy/fastdds_profiles.xml's volume
// profile (reliable, KEEP_ALL of 1, data sharing). Reported as ratios to a 64 MiB memcpy
// measured in the same run, with the reader's sustained rate and the process's RSS growth.
//
// Writer and reader live in one process, with Fast DDS's intra-process shortcut switched off
// so that the samples really go through the writer's shared pool, as between two services
// (the pool is then mapped twice in this process: the RSS growth counts it twice).
//
//   build/tools/bench/octcal_dds_bench

#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <string>

#include <fastrtps/xmlparser/XMLProfileManager.h>

#include "octcalPubSubTypes.h"
#include "services/support/node.h"
#include "services/support/topic_types.h"
#include "tools/bench/ratio_reporter.h"

namespace octcal {
namespace {

constexpr std::size_t kVolumeBytes = std::size_t{512} * 128 * 1024;

double RssMiB() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmRSS:") {
      double kib = 0;
      status >> kib;
      return kib / 1024.0;
    }
    status.ignore(1 << 20, '\n');
  }
  return 0.0;
}

// A writer and a reader of octcal/oct/volume on their own domain, and a counter of what arrived.
struct Link {
  Link() : writer_node(Options("bench writer", true)), reader_node(Options("bench reader", false)),
           writer(writer_node, dds::kVolume),
           reader(reader_node, dds::kVolume, [this](std::shared_ptr<const msg::OctVolume> v) {
             std::lock_guard<std::mutex> lock(mutex);
             ++received;
             bytes_ok = bytes_ok && v->data().size() == kVolumeBytes;
             cv.notify_all();
           }) {
    writer.WaitForReaders(1, std::chrono::seconds(10));
    sample.nx(512);
    sample.ny(128);
    sample.nz(1024);
    sample.data().assign(kVolumeBytes, 7);
  }
  static dds::NodeOptions Options(const std::string& name, bool writes_volumes) {
    dds::NodeOptions o;
    o.domain_id = 97;
    o.name = name;
    o.writes_volumes = writes_volumes;
    return o;
  }
  // Writes the sample, trying again every 200 µs while Fast DDS refuses it; false after 30 s.
  bool Send() { return writer.WriteWithin(sample, std::chrono::seconds(30), std::chrono::microseconds(200)); }
  // False when the reader has not got `count` volumes within 30 s: some were lost.
  bool WaitFor(long count) {
    std::unique_lock<std::mutex> lock(mutex);
    return cv.wait_for(lock, std::chrono::seconds(30), [&] { return received >= count; });
  }
  dds::Node writer_node, reader_node;
  dds::Writer<dds::OctVolumeTypeSupport> writer;
  std::mutex mutex;
  std::condition_variable cv;
  long received = 0;
  bool bytes_ok = true;
  dds::Reader<dds::OctVolumeTypeSupport> reader;
  msg::OctVolume sample;
};

Link& TheLink() {
  static Link* link = [] {
    eprosima::fastrtps::LibrarySettingsAttributes settings;
    settings.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
    eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(settings);
    auto* fresh = new Link();
    // The first pass through the writer's pool and the reader's sample faults their pages in
    // (~0.2 s per 64 MiB on this VM); a stream of volumes pays it once, so the runs below start
    // after it.
    for (long n = 1; n <= 8; ++n) {
      if (!fresh->Send() || !fresh->WaitFor(n)) break;
    }
    return fresh;
  }();
  return *link;
}

void BM_Memcpy64MiB(benchmark::State& state) {
  std::vector<std::uint8_t> a(kVolumeBytes, 1), b(kVolumeBytes, 0);
  for (auto _ : state) {
    std::memcpy(b.data(), a.data(), a.size());
    benchmark::DoNotOptimize(b.data());
    benchmark::ClobberMemory();
  }
}
BENCHMARK(BM_Memcpy64MiB)->Unit(benchmark::kMillisecond)->MinTime(1.0);

// One volume at a time: write, then wait until the reader has it (latency).
void BM_DdsVolumeLatency(benchmark::State& state) {
  Link& link = TheLink();
  for (auto _ : state) {
    const long target = link.received + 1;
    link.sample.header().move_id(static_cast<std::uint32_t>(target));
    if (!link.Send()) {
      state.SkipWithError("the writer refused a volume for 30 s");
      return;
    }
    if (!link.WaitFor(target)) {
      state.SkipWithError("a volume was lost");
      return;
    }
  }
  if (!link.bytes_ok) state.SkipWithError("a volume arrived with the wrong size");
}
BENCHMARK(BM_DdsVolumeLatency)->Unit(benchmark::kMillisecond)->Iterations(20);

// 40 volumes back to back (the history bounds what is in flight): sustained rate, no loss,
// memory growth over the burst.
void BM_DdsVolumeStream(benchmark::State& state) {
  Link& link = TheLink();
  const double rss_before = RssMiB();
  long sent = 0;
  for (auto _ : state) {
    const long first = link.received;
    for (int n = 0; n < 40; ++n) {
      if (!link.Send()) {
        state.SkipWithError("the writer refused a volume for 30 s");
        return;
      }
      ++sent;
    }
    if (!link.WaitFor(first + 40)) {
      state.SkipWithError("volumes were lost");
      return;
    }
  }
  state.counters["volumes_per_s"] = benchmark::Counter(static_cast<double>(sent), benchmark::Counter::kIsRate);
  state.counters["rss_growth_MiB"] = RssMiB() - rss_before;
  if (!link.bytes_ok) state.SkipWithError("a volume arrived with the wrong size");
}
BENCHMARK(BM_DdsVolumeStream)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

void PrintRatios(const RatioReporter& r) {
  const auto get = [&](const char* n) { return r.seconds(n); };
    if (get("BM_Memcpy64MiB") > 0 && get("BM_DdsVolumeLatency") > 0) {
      std::printf("  64 MiB volume latency ÷ 64 MiB memcpy = %6.1f  (≤ 2)\n", get("BM_DdsVolumeLatency") / get("BM_Memcpy64MiB"));
    }
    if (r.has_counter("BM_DdsVolumeStream", "volumes_per_s")) {
      std::printf("  sustained volumes per second          = %6.1f  (≥ 10, no loss)\n", r.counter("BM_DdsVolumeStream", "volumes_per_s"));
      std::printf("  RSS growth over 3 × 40 volumes        = %6.1f MiB (flat)\n", r.counter("BM_DdsVolumeStream", "rss_growth_MiB"));
    }
}

}  // namespace
}  // namespace octcal

int main(int argc, char** argv) { return octcal::RunBenchmarksWithRatios(argc, argv, octcal::PrintRatios); }
