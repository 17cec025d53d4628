// DDS volume transport on one host (docs/performance.md): full-size volumes (512 × 128 × 1024 uint8,
// 64 MiB) from a writer to a reader on one host, through deploy/fastdds_profiles.xml's volume
// profile (reliable, KEEP_ALL of 1, data sharing), read in place as the tip detection reads
// them, then read through and checked (and, to compare, deserialised into the reader's own
// sample). The latency ends when the reader can read the volume, written while the reader is
// idle (one volume alone). Reported as ratios to a 64 MiB memcpy measured in the same run, with
// the reader's sustained rate and the process's RSS growth.
//
// Writer and reader live in one process, with Fast DDS's intra-process shortcut switched off
// so that the samples really go through the writer's shared pool, as between two services
// (the pool is then mapped twice in this process: the RSS growth counts it twice).
//
//   build/tools/bench/octcal_dds_bench

#include <atomic>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "octcalPubSubTypes.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/node.h"
#include "services/dds/topic_types.h"
#include "tools/bench/ratio_reporter.h"
#include "tools/bench/volume_sample.h"

namespace octcal {
namespace {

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

// A writer and a reader of octcal/oct/volume on a domain of their own, and a counter of what
// arrived. The reader reads in place (as the tip detection does) or, to compare, deserialises
// each volume into its own sample (as the other services do).
class Link {
 public:
  Link(bool in_place, int domain_id)
      : writer_node_(Options("bench writer", true, domain_id)),
        reader_node_(Options("bench reader", false, domain_id)),
        writer_(writer_node_, dds::kVolume) {
    if (in_place) {
      in_place_ = std::make_unique<dds::InPlaceVolumeReader>(reader_node_, dds::kVolume);
      taker_ = std::thread([this] {
        while (!stop_) {
          if (auto v = in_place_->TakeNext(std::chrono::milliseconds(100))) {
            const Volume view = v->View();
            Arrived(view.byte_size() == kVolumeBytes);
            // Then read it all, as a detection would, and check that its slot was not reused.
            std::uint64_t sum = 0;
            for (std::size_t n = 0; n < view.byte_size(); n += 8) sum += view.bytes()[n];
            benchmark::DoNotOptimize(sum);
            Check(StampOf(view.bytes()) == v->fields().header().move_id() && v->StillValid());
            v.reset();  // the loan returned (and the volume's pages given back, as its reader's policy says)
            Finished();
          }
        }
      });
    } else {
      copying_ = std::make_unique<dds::Reader<dds::OctVolumeTypeSupport>>(
          reader_node_, dds::kVolume, [this](std::shared_ptr<const msg::OctVolume> v) {
            Arrived(v->data().size() == kVolumeBytes && StampOf(v->data().data()) == v->header().move_id());
            Finished();
          });
    }
    writer_.WaitForReaders(1, std::chrono::seconds(10));
    // The first pass through the writer's pool and the reader's sample faults their pages in
    // (~0.2 s per 64 MiB on this VM); a stream of volumes pays it once, so the runs start after it.
    for (long n = 1; n <= 8; ++n) {
      if (!Send() || !WaitFor(n)) break;
    }
  }
  ~Link() {
    stop_ = true;
    if (taker_.joinable()) taker_.join();
  }

  // Writes the volume, trying again every 200 µs while Fast DDS refuses it; false after 30 s.
  bool Send() {
    const std::uint32_t move = sample_.header().move_id() + 1;
    sample_.header().move_id(move);
    std::memcpy(sample_.data().data() + kVolumeBytes - 4, &move, 4);  // the last voxels say which volume
    return writer_.WriteWithin(sample_, std::chrono::seconds(30), std::chrono::microseconds(200));
  }
  // False when the reader has not got `count` volumes within 30 s: some were lost.
  bool WaitFor(long count) { return WaitUntil(received_, count); }
  // False when the reader has not finished with `count` volumes (read them through and returned
  // their loans) within 30 s.
  bool WaitUntilFinished(long count) { return WaitUntil(finished_, count); }
  long received() {
    std::lock_guard<std::mutex> lock(mutex_);
    return received_;
  }
  // False once a volume arrived with the wrong size or voxels, or was overwritten while read.
  bool all_ok() {
    std::lock_guard<std::mutex> lock(mutex_);
    return all_ok_;
  }

 private:
  static dds::NodeOptions Options(const std::string& name, bool writer, int domain_id) {
    dds::NodeOptions o;
    o.domain_id = domain_id;
    o.name = name;
    o.security_role = writer ? "acquisition" : "tip-detection";  // OCTCAL_SECURITY=off for none
    return o;
  }
  static std::uint32_t StampOf(const std::uint8_t* voxels) {
    std::uint32_t move = 0;
    std::memcpy(&move, voxels + kVolumeBytes - 4, 4);
    return move;
  }
  bool WaitUntil(const long& counter, long count) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, std::chrono::seconds(30), [&] { return counter >= count; });
  }
  void Arrived(bool ok) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++received_;
    all_ok_ = all_ok_ && ok;
    cv_.notify_all();
  }
  void Finished() {
    std::lock_guard<std::mutex> lock(mutex_);
    ++finished_;
    cv_.notify_all();
  }
  void Check(bool ok) {
    std::lock_guard<std::mutex> lock(mutex_);
    all_ok_ = all_ok_ && ok;
  }

  dds::Node writer_node_, reader_node_;
  dds::Writer<dds::OctVolumeTypeSupport> writer_;
  std::mutex mutex_;
  std::condition_variable cv_;
  long received_ = 0;
  long finished_ = 0;
  bool all_ok_ = true;
  std::atomic<bool> stop_{false};
  std::unique_ptr<dds::InPlaceVolumeReader> in_place_;
  std::thread taker_;
  std::unique_ptr<dds::Reader<dds::OctVolumeTypeSupport>> copying_;
  msg::OctVolume sample_ = FullSizeVolumeSample();
};

Link& TheLink(bool in_place) {
  static const bool configured = [] {
    dds::DeliverBetweenParticipantsAsBetweenProcesses();
    return true;
  }();
  static_cast<void>(configured);
  // Each link is a static made once its participants exist, so it is destroyed (its reader
  // thread stopped, its entities deleted) before Fast DDS's own statics at exit.
  if (in_place) {
    static const std::unique_ptr<Link> link = std::make_unique<Link>(true, 97);
    return *link;
  }
  static const std::unique_ptr<Link> link = std::make_unique<Link>(false, 98);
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

// One volume at a time: the time from writing it until the reader has it (latency). The reader
// finishes with each volume (reads it through, returns its loan) before the next is written,
// untimed: each latency is one volume's alone, as at an OCT's 1-26 volumes/s, not one that
// competes with the previous volume's reading for memory. BM_DdsVolumeStream measures volumes
// back to back.
void Latency(benchmark::State& state, bool in_place) {
  Link& link = TheLink(in_place);
  for (auto _ : state) {
    const long target = link.received() + 1;
    const auto start = std::chrono::steady_clock::now();
    if (!link.Send()) {
      state.SkipWithError("the writer refused a volume for 30 s");
      return;
    }
    if (!link.WaitFor(target)) {
      state.SkipWithError("a volume was lost");
      return;
    }
    state.SetIterationTime(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    if (!link.WaitUntilFinished(target)) {
      state.SkipWithError("the reader did not finish with a volume within 30 s");
      return;
    }
  }
  if (!link.all_ok()) state.SkipWithError("a volume arrived with the wrong voxels or was overwritten while read");
}
void BM_DdsVolumeLatencyInPlace(benchmark::State& state) { Latency(state, true); }
void BM_DdsVolumeLatencyCopying(benchmark::State& state) { Latency(state, false); }
BENCHMARK(BM_DdsVolumeLatencyInPlace)->Unit(benchmark::kMillisecond)->Iterations(20)->UseManualTime();
BENCHMARK(BM_DdsVolumeLatencyCopying)->Unit(benchmark::kMillisecond)->Iterations(20)->UseManualTime();

// 40 volumes back to back to the reader that reads in place (the history bounds what is in
// flight): sustained rate, no loss, memory growth over the burst.
void BM_DdsVolumeStream(benchmark::State& state) {
  Link& link = TheLink(true);
  const double rss_before = RssMiB();
  long sent = 0;
  for (auto _ : state) {
    const long first = link.received();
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
  if (!link.all_ok()) state.SkipWithError("a volume arrived with the wrong voxels or was overwritten while read");
}
BENCHMARK(BM_DdsVolumeStream)->Unit(benchmark::kMillisecond)->Iterations(3)->UseRealTime();

void PrintRatios(const RatioReporter& r) {
  const auto get = [&](const char* n) { return r.seconds(n); };
  if (get("BM_Memcpy64MiB") > 0 && get("BM_DdsVolumeLatencyInPlace") > 0) {
    std::printf("  64 MiB volume latency ÷ 64 MiB memcpy = %6.1f  (≤ 2; read in place)\n",
                get("BM_DdsVolumeLatencyInPlace") / get("BM_Memcpy64MiB"));
  }
  if (get("BM_Memcpy64MiB") > 0 && get("BM_DdsVolumeLatencyCopying") > 0) {
    std::printf("  same, deserialised into the reader's sample = %6.1f\n",
                get("BM_DdsVolumeLatencyCopying") / get("BM_Memcpy64MiB"));
  }
  if (r.has_counter("BM_DdsVolumeStream", "volumes_per_s")) {
    std::printf("  sustained volumes per second          = %6.1f  (≥ 10, no loss)\n",
                r.counter("BM_DdsVolumeStream", "volumes_per_s"));
    std::printf("  RSS growth over 3 × 40 volumes        = %6.1f MiB (flat)\n",
                r.counter("BM_DdsVolumeStream", "rss_growth_MiB"));
  }
}

}  // namespace
}  // namespace octcal

int main(int argc, char** argv) { return octcal::RunBenchmarksWithRatios(argc, argv, octcal::PrintRatios); }
