// octcal's benchmarks (docs/performance.md): times in one process, reported as ratios to a streaming pass
// over the same full-size volume, so that they mean the same on any machine. Speed lives here,
// never in tests.
//
//   build/tools/bench/octcal_bench            (all; a few minutes on 2 cores)
//   build/tools/bench/octcal_bench --benchmark_filter=Registration

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <map>
#include <numeric>
#include <string>
#include <tuple>
#include <vector>

#include <zstd.h>
#include <opencv2/core/utility.hpp>

#include "common/detection/needle_detector.h"
#include "common/registration/registration.h"
#include "common/simulation/simulated_world.h"
#include "tools/bench/ratio_reporter.h"

namespace octcal {
namespace {

const SimulatedFrame& FullSizeFrame(bool ball) {
  static const auto make = [](bool with_ball) {
    SimulatedWorldOptions o;
    o.ball = with_ball;
    o.realism.threads = 2;
    return SimulatedWorld(o).Acquire(Eigen::Vector3d::Zero(), 0);
  };
  static const SimulatedFrame needle = make(false), with_ball = make(true);
  return ball ? with_ball : needle;
}

// The floor: one streaming pass over the volume's bytes.
std::uint64_t SumOfBytes(const Volume& v) {
  return std::accumulate(v.bytes(), v.bytes() + v.byte_size(), std::uint64_t{0});
}
void BM_StreamingPass(benchmark::State& state) {
  const Volume& v = FullSizeFrame(false).volume;
  for (auto _ : state) benchmark::DoNotOptimize(SumOfBytes(v));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations()) * static_cast<std::int64_t>(v.byte_size()));
}
BENCHMARK(BM_StreamingPass)->Unit(benchmark::kMillisecond)->MinTime(1.0);

void BM_RenderFullSize(benchmark::State& state) {
  SimulatedWorldOptions o;
  const SimulatedWorld world(o);
  for (auto _ : state) benchmark::DoNotOptimize(world.Acquire(Eigen::Vector3d::Zero(), 0).volume.byte_size());
}
BENCHMARK(BM_RenderFullSize)->Unit(benchmark::kMillisecond)->Iterations(3);

void Detect(benchmark::State& state, TipMethod method, Clustering clustering, bool ball, int threads = 1) {
  const SimulatedFrame& f = FullSizeFrame(ball);
  NeedleDetectorOptions o;
  o.threads = threads;
  o.method = method;
  o.clustering = clustering;
  o.ball = ball;
  o.insertion_direction = InsertionDirection::kPlusY;
  // One detector per pipeline for the whole run, as a service keeps one for its stream.
  static std::map<std::tuple<TipMethod, Clustering, bool, int>, NeedleDetector> detectors;
  NeedleDetector& detector = detectors.try_emplace({method, clustering, ball, threads}, o).first->second;
  NeedleDetection d;
  std::vector<double> pass_s;
  for (auto _ : state) {
    // One streaming pass just before each detection, untimed by the framework: this VM's speed
    // drifts by tens of per cent within minutes, so a ratio to a pass timed minutes earlier
    // (BM_StreamingPass) drifts too; the median of these passes sits in the detections' minutes.
    state.PauseTiming();
    const auto pass_start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(SumOfBytes(f.volume));
    pass_s.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - pass_start).count());
    state.ResumeTiming();
    d = detector.Detect(f.volume, FanModel::Paper());
  }
  if (!d.ok()) state.SkipWithError(ToString(d.status).c_str());
  std::nth_element(pass_s.begin(), pass_s.begin() + static_cast<std::ptrdiff_t>(pass_s.size() / 2), pass_s.end());
  state.counters["pass_s"] = pass_s[pass_s.size() / 2];
  state.counters["threshold_filter_s"] = d.timings.threshold_filter_s;
  state.counters["contours_ellipses_s"] = d.timings.contours_ellipses_s;
  state.counters["cloud_voxel_grid_s"] = d.timings.cloud_voxel_grid_s;
  state.counters["clustering_s"] = d.timings.clustering_s;
  state.counters["tip_s"] = d.timings.tip_s;
}
// The paper-faithful pipeline (first-slice tip, every B-scan filtered, PCL voxel grid and
// clusters), octcal's default (sub-slice tip, grown clusters), the default tip over the whole
// filtered volume with lattice clusters or PCL's (each step's share); the ball likewise.
void BM_DetectTipPaperPipeline(benchmark::State& s) { Detect(s, TipMethod::kPaper, Clustering::kPcl, false); }
void BM_DetectTipAxisPcl(benchmark::State& s) { Detect(s, TipMethod::kAxis, Clustering::kPcl, false); }
void BM_DetectTipAxisLattice(benchmark::State& s) { Detect(s, TipMethod::kAxis, Clustering::kGrid, false); }
void BM_DetectTipFast(benchmark::State& s) { Detect(s, TipMethod::kAxis, Clustering::kGrown, false); }
void BM_DetectTipFast2Threads(benchmark::State& s) { Detect(s, TipMethod::kAxis, Clustering::kGrown, false, 2); }
void BM_DetectBallPcl(benchmark::State& s) { Detect(s, TipMethod::kAxis, Clustering::kPcl, true); }
void BM_DetectBallFast(benchmark::State& s) { Detect(s, TipMethod::kAxis, Clustering::kGrown, true); }
BENCHMARK(BM_DetectTipPaperPipeline)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DetectTipAxisPcl)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DetectTipAxisLattice)->Unit(benchmark::kMillisecond)->Iterations(3);
// The fast pipelines: the median of 21 single detections (the first fills the detector's
// working memory, as the first volume of a stream does).
void MedianOf21(benchmark::internal::Benchmark* b) {
  b->Unit(benchmark::kMillisecond)->Iterations(1)->Repetitions(21)->ReportAggregatesOnly(true);
}
BENCHMARK(BM_DetectTipFast)->Apply(MedianOf21);
BENCHMARK(BM_DetectTipFast2Threads)->Apply(MedianOf21)->UseRealTime();
BENCHMARK(BM_DetectBallPcl)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DetectBallFast)->Apply(MedianOf21);

void Registration(benchmark::State& state, RegistrationMethod method) {
  std::vector<PointPair> pairs;
  const auto t = PaperTrajectory1();
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  for (std::size_t k = 0; k < t.size(); ++k) {
    const Eigen::Vector3d jitter(0.001 * std::sin(7.0 * k), 0.001 * std::cos(5.0 * k), 0.001 * std::sin(3.0 * k));
    pairs.push_back({t[k] + jitter, R * t[k] + Eigen::Vector3d(1, 2, 3), std::nullopt});
  }
  RegistrationOptions o;
  o.method = method;
  for (auto _ : state) benchmark::DoNotOptimize(Register(pairs, o).ok());
}
void BM_RegistrationSvdt(benchmark::State& s) { Registration(s, RegistrationMethod::kSvdt); }
void BM_RegistrationQt(benchmark::State& s) { Registration(s, RegistrationMethod::kQt); }
void BM_RegistrationQkt(benchmark::State& s) { Registration(s, RegistrationMethod::kQkt); }
void BM_RegistrationRobust(benchmark::State& s) { Registration(s, RegistrationMethod::kRobust); }
BENCHMARK(BM_RegistrationSvdt)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RegistrationQt)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RegistrationQkt)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RegistrationRobust)->Unit(benchmark::kMillisecond);

// Lossless compression of a volume for 1 GbE links (zstd, levels 1 and 3, one thread): the
// compressed size and the time each way.
void Compress(benchmark::State& state, int level) {
  const Volume& v = FullSizeFrame(false).volume;
  std::vector<char> packed(ZSTD_compressBound(v.byte_size()));
  std::size_t size = 0;
  for (auto _ : state) {
    size = ZSTD_compress(packed.data(), packed.size(), v.bytes(), v.byte_size(), level);
    if (ZSTD_isError(size)) state.SkipWithError(ZSTD_getErrorName(size));
  }
  state.counters["zstd" + std::to_string(level) + "_ratio"] =
      static_cast<double>(v.byte_size()) / static_cast<double>(size);
}
void Decompress(benchmark::State& state, int level) {
  const Volume& v = FullSizeFrame(false).volume;
  std::vector<char> packed(ZSTD_compressBound(v.byte_size())), unpacked(v.byte_size());
  packed.resize(ZSTD_compress(packed.data(), packed.size(), v.bytes(), v.byte_size(), level));
  for (auto _ : state) {
    const std::size_t n = ZSTD_decompress(unpacked.data(), unpacked.size(), packed.data(), packed.size());
    if (ZSTD_isError(n) || n != v.byte_size()) state.SkipWithError("zstd round trip failed");
  }
  if (std::memcmp(unpacked.data(), v.bytes(), v.byte_size()) != 0)
    state.SkipWithError("zstd round trip changed the volume");
}
void BM_Zstd1Compress(benchmark::State& s) { Compress(s, 1); }
void BM_Zstd3Compress(benchmark::State& s) { Compress(s, 3); }
void BM_Zstd1Decompress(benchmark::State& s) { Decompress(s, 1); }
void BM_Zstd3Decompress(benchmark::State& s) { Decompress(s, 3); }
BENCHMARK(BM_Zstd1Compress)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_Zstd3Compress)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_Zstd1Decompress)->Unit(benchmark::kMillisecond)->Iterations(5);
BENCHMARK(BM_Zstd3Decompress)->Unit(benchmark::kMillisecond)->Iterations(5);

void PrintRatios(const RatioReporter& r) {
  const auto get = [&](const char* n) { return r.seconds(n); };
  const double pass = get("BM_StreamingPass");
  for (const char* n :
       {"BM_DetectTipFast", "BM_DetectTipFast2Threads", "BM_DetectTipAxisLattice", "BM_DetectTipAxisPcl",
        "BM_DetectTipPaperPipeline", "BM_DetectBallFast", "BM_DetectBallPcl", "BM_RenderFullSize"}) {
    if (get(n) <= 0.0) continue;
    if (r.has_counter(n, "pass_s") && r.counter(n, "pass_s") > 0.0) {
      std::printf(
          "  %-28s ÷ streaming pass = %8.1f  (÷ the median pass beside its detections; %.1f ÷ BM_StreamingPass)\n", n,
          get(n) / r.counter(n, "pass_s"), pass > 0.0 ? get(n) / pass : 0.0);
    } else if (pass > 0.0) {
      std::printf("  %-28s ÷ streaming pass = %8.1f\n", n, get(n) / pass);
    }
  }
  std::printf("  (tip and ball detection ÷ streaming pass: target ≤ 3)\n");
  const auto ratio = [&](const char* label, const char* slow, const char* fast) {
    if (get(slow) > 0.0 && get(fast) > 0.0)
      std::printf("  %-40s = %8.2f  (target ≥ 30)\n", label, get(slow) / get(fast));
  };
  ratio("paper pipeline ÷ fast pipeline (tip)", "BM_DetectTipPaperPipeline", "BM_DetectTipFast");
  ratio("paper's PCL clusters ÷ fast pipeline (ball)", "BM_DetectBallPcl", "BM_DetectBallFast");
  // A 64 MiB volume over 1 GbE (~112 MiB/s of TCP payload, measured by tools/bench/netns-bench.sh):
  // raw 0.57 s; compressed: its share of the bytes plus the time to pack and unpack it.
  for (const int level : {1, 3}) {
    const std::string n = std::to_string(level), ratio_key = "zstd" + n + "_ratio";
    const std::string compress = "BM_Zstd" + n + "Compress", decompress = "BM_Zstd" + n + "Decompress";
    const double pack = r.seconds(compress), unpack = r.seconds(decompress);
    if (!r.has_counter(compress, ratio_key) || pack <= 0.0 || unpack <= 0.0) continue;
    const double wire_s = 64.0 / 112.0;
    std::printf(
        "  zstd -%d: volume ÷ compressed = %.2f; pack %.0f ms, unpack %.0f ms; over 1 GbE %.2f s instead of %.2f s\n",
        level, r.counter(compress, ratio_key), 1e3 * pack, 1e3 * unpack,
        wire_s / r.counter(compress, ratio_key) + pack + unpack, wire_s);
  }
}

}  // namespace
}  // namespace octcal

int main(int argc, char** argv) {
  // "One thread" means one: OpenCV's own pool would otherwise run the filters on every core.
  cv::setNumThreads(1);
  return octcal::RunBenchmarksWithRatios(argc, argv, octcal::PrintRatios);
}
