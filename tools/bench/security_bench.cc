// What DDS Security costs on one host (issue 19, docs/security.md's cost table): discovery (two
// participants created until their robot-state writer and reader match, the security handshake
// included), the latency of a small sample (robot state: robot → estimation; a corrected tip:
// distortion → estimation) and of a volume (acquisition → tip detection, read in place) at the
// simulator's tiny (128 × 32 × 256, 1 MiB) and small (256 × 64 × 512, 8 MiB) sizes. Each
// participant has the role of the service it stands for, so the same binary runs
//
//   OCTCAL_SECURITY=off build/tools/bench/octcal_security_bench      # in the open
//   OCTCAL_SECURITY_DIR=DIR build/tools/bench/octcal_security_bench  # DIR: one-host or multi-host
//
// (make-credentials.sh init DIR --deployment one-host|multi-host): one-host keeps the volumes on
// data sharing, multi-host encrypts them (no data sharing). Writer and reader live in one
// process with Fast DDS's intra-process shortcut off, so samples go through the transports (and
// the security plugins) as between two services. Latencies: one sample at a time, each written
// once the previous one arrived; median and 95th percentile as counters (ms).

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>

#include "octcalPubSubTypes.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/node.h"
#include "services/dds/topic_types.h"

namespace octcal {
namespace {

using Clock = std::chrono::steady_clock;

dds::NodeOptions Options(const std::string& role, int domain_id) {
  static const bool configured = [] {
    dds::DeliverBetweenParticipantsAsBetweenProcesses();
    return true;
  }();
  static_cast<void>(configured);
  dds::NodeOptions o;
  o.domain_id = domain_id;
  o.name = "bench " + role;
  o.security_role = role;
  return o;
}

// Counts arrivals and lets the timing thread wait for the next one.
class Arrivals {
 public:
  void Arrived() {
    std::lock_guard<std::mutex> lock(mutex_);
    ++count_;
    cv_.notify_all();
  }
  long count() {
    std::lock_guard<std::mutex> lock(mutex_);
    return count_;
  }
  bool WaitFor(long count, std::chrono::seconds timeout = std::chrono::seconds(30)) {
    std::unique_lock<std::mutex> lock(mutex_);
    return cv_.wait_for(lock, timeout, [&] { return count_ >= count; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  long count_ = 0;
};

// Median and 95th percentile of the iterations' times, in ms, as the run's counters.
void ReportPercentiles(benchmark::State& state, std::vector<double> seconds) {
  if (seconds.empty()) return;
  std::sort(seconds.begin(), seconds.end());
  state.counters["median_ms"] = 1e3 * seconds[seconds.size() / 2];
  state.counters["p95_ms"] = 1e3 * seconds[std::min(seconds.size() - 1, seconds.size() * 95 / 100)];
}

// Two fresh participants (robot, estimation) on a domain of their own per iteration, created and
// matched: what a service pays at start-up before its first sample can reach a peer.
void BM_Discovery(benchmark::State& state) {
  int domain_id = 40;  // 40-49; every domain here is below 100 (tests/domains.h: ephemeral ports)
  std::vector<double> times;
  for (auto _ : state) {
    const auto start = Clock::now();
    dds::Node writer_node(Options("robot", domain_id));
    dds::Node reader_node(Options("estimation", domain_id));
    dds::Writer<msg::RobotStatePubSubType> writer(writer_node, dds::kRobotState);
    dds::Reader<msg::RobotStatePubSubType> reader(reader_node, dds::kRobotState,
                                                  [](std::shared_ptr<const msg::RobotState>) {});
    const bool matched = writer.WaitForReaders(1, std::chrono::seconds(30));
    while (matched && reader.matched_writers() < 1 && Clock::now() - start < std::chrono::seconds(30)) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (!matched || reader.matched_writers() < 1) {
      state.SkipWithError("the writer and the reader did not match within 30 s");
      return;
    }
    state.SetIterationTime(seconds);
    times.push_back(seconds);
    ++domain_id;
  }
  ReportPercentiles(state, times);
}
BENCHMARK(BM_Discovery)->Unit(benchmark::kMillisecond)->Iterations(10)->UseManualTime();

// One small sample at a time from `writer_role` to `reader_role` on `spec`.
template <typename PubSub>
void SmallSampleLatency(benchmark::State& state, const dds::TopicSpec& spec, const std::string& writer_role,
                        const std::string& reader_role, int domain_id) {
  dds::Node writer_node(Options(writer_role, domain_id));
  dds::Node reader_node(Options(reader_role, domain_id));
  dds::Writer<PubSub> writer(writer_node, spec);
  Arrivals arrivals;
  dds::Reader<PubSub> reader(reader_node, spec,
                             [&](std::shared_ptr<const typename PubSub::type>) { arrivals.Arrived(); });
  if (!writer.WaitForReaders(1, std::chrono::seconds(30))) {
    state.SkipWithError("no reader matched within 30 s");
    return;
  }
  typename PubSub::type sample;
  std::vector<double> times;
  std::uint32_t move = 0;
  for (auto _ : state) {
    sample.header().move_id(++move);
    const long target = arrivals.count() + 1;
    const auto start = Clock::now();
    if (!writer.WriteWithin(sample, std::chrono::seconds(10), std::chrono::microseconds(100)) ||
        !arrivals.WaitFor(target)) {
      state.SkipWithError("a sample was refused or lost");
      return;
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    state.SetIterationTime(seconds);
    times.push_back(seconds);
  }
  ReportPercentiles(state, times);
}
void BM_RobotStateLatency(benchmark::State& state) {
  SmallSampleLatency<msg::RobotStatePubSubType>(state, dds::kRobotState, "robot", "estimation", 50);
}
void BM_TipLatency(benchmark::State& state) {
  SmallSampleLatency<msg::TipObservationPubSubType>(state, dds::kTipCorrected, "distortion", "estimation", 51);
}
BENCHMARK(BM_RobotStateLatency)->Unit(benchmark::kMillisecond)->Iterations(200)->UseManualTime();
BENCHMARK(BM_TipLatency)->Unit(benchmark::kMillisecond)->Iterations(200)->UseManualTime();

// One volume of nx × ny × nz (state.range) at a time, read in place as the tip detection reads
// it: from the write until the reader holds it; the reader returns the loan before the next.
void BM_VolumeLatency(benchmark::State& state) {
  const int nx = static_cast<int>(state.range(0)), ny = static_cast<int>(state.range(1)),
            nz = static_cast<int>(state.range(2));
  dds::Node writer_node(Options("acquisition", 52 + static_cast<int>(state.range(3))));
  dds::Node reader_node(Options("tip-detection", 52 + static_cast<int>(state.range(3))));
  dds::Writer<dds::OctVolumeTypeSupport> writer(writer_node, dds::kVolume);
  dds::InPlaceVolumeReader reader(reader_node, dds::kVolume);
  if (!writer.WaitForReaders(1, std::chrono::seconds(30))) {
    state.SkipWithError("no reader matched within 30 s");
    return;
  }
  msg::OctVolume sample;
  sample.nx(nx);
  sample.ny(ny);
  sample.nz(nz);
  sample.dx_mm(0.0059);
  sample.dy_mm(0.0244);
  sample.dz_mm(0.0025);
  sample.data().assign(static_cast<std::size_t>(nx) * ny * nz, 7);
  std::vector<double> times;
  std::uint32_t move = 0;
  bool all_ok = true;
  for (auto _ : state) {
    sample.header().move_id(++move);
    const auto start = Clock::now();
    if (!writer.WriteWithin(sample, std::chrono::seconds(30), std::chrono::microseconds(200))) {
      state.SkipWithError("the writer refused a volume for 30 s");
      return;
    }
    auto volume = reader.TakeNext(std::chrono::seconds(30));
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    if (!volume) {
      state.SkipWithError("a volume was lost");
      return;
    }
    all_ok =
        all_ok && volume->fields().header().move_id() == move && volume->View().byte_size() == sample.data().size();
    state.SetIterationTime(seconds);
    times.push_back(seconds);
  }
  if (!all_ok) state.SkipWithError("a volume arrived with the wrong size or out of order");
  ReportPercentiles(state, times);
}
// nx, ny, nz, and a domain offset per size.
BENCHMARK(BM_VolumeLatency)
    ->Name("BM_VolumeLatency/tiny")
    ->Args({128, 32, 256, 0})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(30)
    ->UseManualTime();
BENCHMARK(BM_VolumeLatency)
    ->Name("BM_VolumeLatency/small")
    ->Args({256, 64, 512, 1})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(30)
    ->UseManualTime();

}  // namespace
}  // namespace octcal

BENCHMARK_MAIN();
