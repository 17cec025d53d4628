#include "common/evaluation/variety_sweep.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "common/parallel/parallel_for.h"
#include "common/random/splitmix64.h"
#include "common/registration/registration.h"
#include "common/simulation/oct_renderer.h"
#include "common/simulation/scene_variety.h"

namespace octcal {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string SizeName(VolumeSize size) {
  return size == VolumeSize::kFull ? "full" : size == VolumeSize::kSmall ? "small" : "tiny";
}

nlohmann::json Vec(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Vector3d Vec(const nlohmann::json& j) {
  return {j.at(0).get<double>(), j.at(1).get<double>(), j.at(2).get<double>()};
}

// Scores one (σ, method) from the per-frame detections (scatter and QKT e_i, see the header).
void Score(const std::vector<NeedleDetection>& detections, const std::vector<SimulatedFrame>& frames,
           SweepScore* score) {
  std::vector<Eigen::Vector3d> errors;
  std::vector<PointPair> pairs;
  Eigen::Vector3d axis_sum = Eigen::Vector3d::Zero();
  score->frames = static_cast<int>(frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) {
    const NeedleDetection& d = detections[f];
    SweepFrame pf;
    pf.status = ToString(d.status);
    pf.needle_ellipses = d.needle_ellipses;
    pf.needle_votes = d.needle_votes;
    pf.footprint_a_scans = d.footprint_a_scans;
    pf.clusters = d.clusters;
    pf.taper_slope = d.taper_slope;
    pf.taper_rms_um = 1000.0 * d.taper_rms_residual_mm;
    pf.axis_rms_um = 1000.0 * d.axis_rms_residual_mm;
    if (d.ok()) {
      pf.error_um = 1000.0 * (d.tip_mm - frames[f].truth.p_Tip_O);
      errors.push_back(pf.error_um);
      pairs.push_back({d.tip_mm, frames[f].reported_position_mm, std::nullopt});
      axis_sum += frames[f].truth.axis_O;
    } else {
      ++score->refusals[ToString(d.status)];
    }
    score->per_frame.push_back(pf);
  }
  score->detected = static_cast<int>(errors.size());
  if (errors.empty()) return;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& e : errors) mean += e;
  mean /= static_cast<double>(errors.size());
  score->offset_um = mean;
  const Eigen::Vector3d a = axis_sum.normalized();
  const Eigen::Vector3d b = a.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d c = a.cross(b);
  std::vector<double> xyz[3], abc[3];
  for (const Eigen::Vector3d& e : errors) {
    const Eigen::Vector3d s = e - mean;
    for (int k = 0; k < 3; ++k) xyz[k].push_back(std::abs(s[k]));
    abc[0].push_back(std::abs(s.dot(a)));
    abc[1].push_back(std::abs(s.dot(b)));
    abc[2].push_back(std::abs(s.dot(c)));
  }
  for (int k = 0; k < 3; ++k) {
    score->scatter_median_um[k] = Median(xyz[k]);
    score->scatter_needle_um[k] = Median(abc[k]);
  }
  RegistrationOptions ro;
  ro.method = RegistrationMethod::kQkt;
  if (pairs.size() >= 4) {
    const RegistrationSummary r = Register(pairs, ro);
    if (r.ok()) {
      double sum = 0.0;
      for (double e : r.residuals_mm) sum += e;
      score->mean_ei_um = 1000.0 * sum / static_cast<double>(r.residuals_mm.size());
    }
  }
}

}  // namespace

std::string SweepScene::Key() const {
  char key[96];
  std::snprintf(key, sizeof(key), "%s_roll%03d_bevel%02d_seed%llu", SizeName(size).c_str(),
                static_cast<int>(std::lround(bevel_roll_deg)), static_cast<int>(std::lround(bevel_angle_deg)),
                static_cast<unsigned long long>(seed));
  return gauge == 30 ? key : std::string(key) + "_g" + std::to_string(gauge);
}

SimulatedWorldOptions SweepWorld(const SweepScene& scene) {
  SimulatedWorldOptions o;
  o.geometry = PaperGeometry(scene.size);
  o.seed = scene.seed;
  o.realism.threads = 1;  // frames run in parallel instead
  NeedleVariety v;
  v.bevel_roll_deg = scene.bevel_roll_deg;
  v.bevel_angle_deg = scene.bevel_angle_deg;
  v.gauge = scene.gauge;
  o.needle = FixNeedle(o.needle, v);
  return o;
}

SweepSceneResult RunSweepScene(const SweepScene& scene, const SweepOptions& options) {
  if (options.sigmas.empty() || options.methods.empty() || options.threads < 1) {
    throw std::invalid_argument("variety sweep: give at least one σ, one method and one thread");
  }
  for (double sigma : options.sigmas) {
    if (!(sigma >= 0.0 && sigma <= 255.0)) throw std::invalid_argument("variety sweep: σ outside [0, 255]");
  }
  const SimulatedWorldOptions world_options = SweepWorld(scene);
  const SimulatedWorld world(world_options);
  const std::vector<Eigen::Vector3d> trajectory = PaperTrajectory1();
  const int n = static_cast<int>(trajectory.size());
  const std::size_t combos = options.sigmas.size() * options.methods.size();
  std::vector<SimulatedFrame> frames(static_cast<std::size_t>(n));
  std::vector<std::vector<NeedleDetection>> detections(combos,
                                                       std::vector<NeedleDetection>(static_cast<std::size_t>(n)));
  std::vector<double> render_s(static_cast<std::size_t>(n)), detect_s(static_cast<std::size_t>(n));
  ParallelFor(n, options.threads, [&](int index) {
    const auto f = static_cast<std::size_t>(index);
    const auto t0 = std::chrono::steady_clock::now();
    SimulatedFrame frame = world.Acquire(trajectory[f], index);
    render_s[f] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    for (std::size_t s = 0; s < options.sigmas.size(); ++s) {
      Volume noisy;
      const Volume* volume = &frame.volume;
      if (options.sigmas[s] > 0.0) {
        noisy = frame.volume;
        AddGaussianNoise(&noisy, options.sigmas[s], MixSeed(scene.seed, 7000 + 100 * s + f));
        volume = &noisy;
      }
      for (std::size_t m = 0; m < options.methods.size(); ++m) {
        NeedleDetectorOptions o;
        o.method = options.methods[m];
        o.needle_diameter_mm = world_options.needle.diameter_mm;
        if (o.method == TipMethod::kPaper) o.insertion_direction = InsertionDirection::kPlusY;
        detections[s * options.methods.size() + m][f] = DetectNeedle(*volume, world_options.distortion, o);
        detect_s[f] += detections[s * options.methods.size() + m][f].timings.total_s;
      }
    }
    frame.volume = Volume();  // keep only the truth and the report
    frames[f] = std::move(frame);
  });
  SweepSceneResult result;
  result.scene = scene;
  for (int f = 0; f < n; ++f) {
    result.render_s += render_s[static_cast<std::size_t>(f)];
    result.detect_s += detect_s[static_cast<std::size_t>(f)];
  }
  for (std::size_t s = 0; s < options.sigmas.size(); ++s) {
    for (std::size_t m = 0; m < options.methods.size(); ++m) {
      SweepScore score;
      score.method = ToString(options.methods[m]);
      score.sigma = options.sigmas[s];
      Score(detections[s * options.methods.size() + m], frames, &score);
      result.scores.push_back(std::move(score));
    }
  }
  return result;
}

nlohmann::json ToJson(const SweepSceneResult& r) {
  nlohmann::json scores = nlohmann::json::array();
  for (const SweepScore& s : r.scores) {
    nlohmann::json frames = nlohmann::json::array();
    for (const SweepFrame& f : s.per_frame) {
      frames.push_back({{"status", f.status},
                        {"error_um", Vec(f.error_um)},
                        {"needle_ellipses", f.needle_ellipses},
                        {"needle_votes", f.needle_votes},
                        {"footprint_a_scans", f.footprint_a_scans},
                        {"clusters", f.clusters},
                        {"taper_slope", f.taper_slope},
                        {"taper_rms_um", f.taper_rms_um},
                        {"axis_rms_um", f.axis_rms_um}});
    }
    scores.push_back({{"method", s.method},
                      {"sigma", s.sigma},
                      {"frames", s.frames},
                      {"detected", s.detected},
                      {"refusals", s.refusals},
                      {"scatter_median_um", Vec(s.scatter_median_um)},
                      {"scatter_needle_um", Vec(s.scatter_needle_um)},
                      {"offset_um", Vec(s.offset_um)},
                      {"mean_ei_um", s.mean_ei_um ? nlohmann::json(*s.mean_ei_um) : nlohmann::json(nullptr)},
                      {"per_frame", frames}});
  }
  return {{"scene",
           {{"key", r.scene.Key()},
            {"bevel_roll_deg", r.scene.bevel_roll_deg},
            {"bevel_angle_deg", r.scene.bevel_angle_deg},
            {"seed", r.scene.seed},
            {"size", SizeName(r.scene.size)},
            {"gauge", r.scene.gauge}}},
          {"render_s", r.render_s},
          {"detect_s", r.detect_s},
          {"scores", scores}};
}

SweepSceneResult SweepSceneResultFromJson(const nlohmann::json& j) {
  try {
    SweepSceneResult r;
    const nlohmann::json& sc = j.at("scene");
    r.scene.bevel_roll_deg = sc.at("bevel_roll_deg").get<double>();
    r.scene.bevel_angle_deg = sc.at("bevel_angle_deg").get<double>();
    r.scene.seed = sc.at("seed").get<std::uint64_t>();
    const std::optional<VolumeSize> size = Parse(kVolumeSizeNames, sc.at("size").get<std::string>());
    if (!size) throw std::runtime_error("scene.size is not full, small or tiny");
    r.scene.size = *size;
    r.scene.gauge = sc.at("gauge").get<int>();
    r.render_s = j.at("render_s").get<double>();
    r.detect_s = j.at("detect_s").get<double>();
    for (const nlohmann::json& js : j.at("scores")) {
      SweepScore s;
      s.method = js.at("method").get<std::string>();
      s.sigma = js.at("sigma").get<double>();
      s.frames = js.at("frames").get<int>();
      s.detected = js.at("detected").get<int>();
      s.refusals = js.at("refusals").get<std::map<std::string, int>>();
      s.scatter_median_um = Vec(js.at("scatter_median_um"));
      s.scatter_needle_um = Vec(js.at("scatter_needle_um"));
      s.offset_um = Vec(js.at("offset_um"));
      if (!js.at("mean_ei_um").is_null()) s.mean_ei_um = js.at("mean_ei_um").get<double>();
      for (const nlohmann::json& jf : js.at("per_frame")) {
        SweepFrame f;
        f.status = jf.at("status").get<std::string>();
        f.error_um = Vec(jf.at("error_um"));
        f.needle_ellipses = jf.at("needle_ellipses").get<int>();
        f.needle_votes = jf.at("needle_votes").get<int>();
        f.footprint_a_scans = jf.at("footprint_a_scans").get<int>();
        f.clusters = jf.at("clusters").get<int>();
        f.taper_slope = jf.at("taper_slope").get<double>();
        f.taper_rms_um = jf.at("taper_rms_um").get<double>();
        f.axis_rms_um = jf.at("axis_rms_um").get<double>();
        s.per_frame.push_back(f);
      }
      r.scores.push_back(std::move(s));
    }
    return r;
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(std::string("variety sweep result: ") + e.what());
  }
}

}  // namespace octcal
