// octcal experiment --part sweep: the variety sweep (common/evaluation/variety_sweep.h)
// — bevel roll × bevel angle × seed scenes, each scored at several noise σ by several detectors —
// resumable: every scene's result is its own file under OUT/sweep/, a run skips the scenes already
// there and stops starting new ones after --sweep-budget-min, so the sweep runs in pieces of a
// few minutes; every run then writes the table of all scenes found (sweep.md, sweep.json).

#include "tools/octcal/experiment_sweep.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include "common/io/dataset.h"
#include "tools/octcal/cli_common.h"

namespace octcal::cli {
namespace {

namespace fs = std::filesystem;

// "a:b:c" (a to b by c) or "a,b,c".
std::vector<double> ParseNumbers(const std::string& text, const std::string& what) {
  std::vector<double> out;
  try {
    if (text.find(':') != std::string::npos) {
      std::stringstream in(text);
      std::string a, b, c;
      std::getline(in, a, ':');
      std::getline(in, b, ':');
      std::getline(in, c, ':');
      const double from = std::stod(a), to = std::stod(b), step = c.empty() ? 1.0 : std::stod(c);
      if (!(step > 0.0) || to < from || (to - from) / step > 10000) throw std::invalid_argument("range");
      for (double v = from; v <= to + 1e-9; v += step) out.push_back(v);
    } else {
      std::stringstream in(text);
      std::string item;
      while (std::getline(in, item, ',')) out.push_back(std::stod(item));
    }
  } catch (const std::exception&) {
    throw std::invalid_argument(what + " '" + text + "' is not a list a,b,c or a range from:to:step");
  }
  if (out.empty()) throw std::invalid_argument(what + " is empty");
  return out;
}

std::vector<std::string> ParseWords(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) out.push_back(item);
  return out;
}

std::string Fixed(double v, int digits) {
  std::ostringstream s;
  s << std::fixed << std::setprecision(digits) << v;
  return s.str();
}

SweepSceneResult Load(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot read");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(file.string() + ": not JSON (" + e.what() + ")");
  }
  return SweepSceneResultFromJson(j);
}

bool Has(const SweepSceneResult& r, double sigma, const std::string& method) {
  return std::any_of(r.scores.begin(), r.scores.end(),
                     [&](const SweepScore& s) { return s.sigma == sigma && s.method == method; });
}

// One table cell: the scores of one (size, roll, bevel, σ, method) over the seeds found.
struct Cell {
  int seeds = 0, frames = 0, detected = 0;
  std::map<std::string, int> refusals;
  Eigen::Vector3d scatter_sum = Eigen::Vector3d::Zero(), scatter_worst = Eigen::Vector3d::Zero();
  Eigen::Vector3d needle_sum = Eigen::Vector3d::Zero();
  double ei_sum = 0.0, ei_worst = 0.0;
  int ei_count = 0;
  Eigen::Vector3d Scatter() const { return seeds > 0 ? Eigen::Vector3d(scatter_sum / seeds) : Eigen::Vector3d::Zero(); }
  Eigen::Vector3d Needle() const { return seeds > 0 ? Eigen::Vector3d(needle_sum / seeds) : Eigen::Vector3d::Zero(); }
  std::optional<double> Ei() const { return ei_count > 0 ? std::optional<double>(ei_sum / ei_count) : std::nullopt; }
  // Issue #23's targets for a cell: scatter medians ≤ 1 µm in x and z, ≤ 2 µm in y, mean e_i ≤ 2.5 µm,
  // and a tip on every frame.
  bool Passes() const {
    const Eigen::Vector3d s = Scatter();
    return seeds > 0 && detected == frames && s.x() <= 1.0 && s.y() <= 2.0 && s.z() <= 1.0 && Ei() && *Ei() <= 2.5;
  }
};

using CellKey = std::tuple<std::string, double, double, double, std::string>;  // size, roll, bevel, σ, method

std::string SizeName(VolumeSize size) {
  return size == VolumeSize::kFull ? "full" : size == VolumeSize::kSmall ? "small" : "tiny";
}

}  // namespace

void AddSweepOptions(CLI::App* cmd, SweepArgs* a) {
  cmd->add_option("--sweep-rolls", a->rolls, "Sweep: bevel rolls (deg), a,b,c or from:to:step")->capture_default_str();
  cmd->add_option("--sweep-bevels", a->bevels, "Sweep: bevel angles (deg)")->capture_default_str();
  cmd->add_option("--sweep-sigmas", a->sigmas, "Sweep: added noise σ (grey levels)")->capture_default_str();
  cmd->add_option("--sweep-seeds", a->seeds, "Sweep: world seeds")->capture_default_str();
  cmd->add_option("--sweep-sizes", a->sizes, "Sweep: volume sizes (full, small, tiny)")->capture_default_str();
  cmd->add_option("--sweep-methods", a->methods, "Sweep: detectors (axis, end, paper)")->capture_default_str();
  cmd->add_option("--sweep-budget-min", a->budget_min,
                  "Sweep: start no new scene after this many minutes (the rest on the next run)")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str();
}

int RunSweep(const SweepArgs& a, const std::string& out, int threads, bool json) {
  const auto start = std::chrono::steady_clock::now();
  const std::vector<double> rolls = ParseNumbers(a.rolls, "--sweep-rolls");
  const std::vector<double> bevels = ParseNumbers(a.bevels, "--sweep-bevels");
  const std::vector<double> sigmas = ParseNumbers(a.sigmas, "--sweep-sigmas");
  const std::vector<double> seeds = ParseNumbers(a.seeds, "--sweep-seeds");
  std::vector<VolumeSize> sizes;
  for (const std::string& s : ParseWords(a.sizes)) {
    const std::optional<VolumeSize> size = Parse(kVolumeSizeNames, s);
    if (!size) throw std::invalid_argument("--sweep-sizes: '" + s + "' is not full, small or tiny");
    sizes.push_back(*size);
  }
  SweepOptions options;
  options.sigmas = sigmas;
  options.threads = threads;
  options.methods.clear();
  for (const std::string& m : ParseWords(a.methods)) {
    const std::optional<TipMethod> method = Parse(kTipMethodNames, m);
    if (!method) throw std::invalid_argument("--sweep-methods: '" + m + "' is not axis, end or paper");
    options.methods.push_back(*method);
  }
  for (double s : seeds) {
    if (!(s >= 1.0) || s != std::floor(s)) throw std::invalid_argument("--sweep-seeds: seeds are positive integers");
  }
  const fs::path folder = fs::path(out) / "sweep";
  fs::create_directories(folder);

  std::vector<SweepScene> scenes;
  for (VolumeSize size : sizes) {
    for (double seed : seeds) {
      for (double bevel : bevels) {
        for (double roll : rolls) {
          SweepScene s;
          s.size = size;
          s.seed = static_cast<std::uint64_t>(seed);
          s.bevel_angle_deg = bevel;
          s.bevel_roll_deg = roll;
          scenes.push_back(s);
        }
      }
    }
  }
  int ran = 0, skipped = 0, left = 0;
  Progress progress("sweep", static_cast<int>(scenes.size()));
  for (std::size_t n = 0; n < scenes.size(); ++n) {
    const SweepScene& scene = scenes[n];
    const fs::path file = folder / (scene.Key() + ".json");
    std::optional<SweepSceneResult> have;
    if (fs::exists(file)) have = Load(file);
    SweepOptions missing = options;
    missing.methods.clear();
    std::vector<double> missing_sigmas;
    for (double sigma : options.sigmas) {
      for (TipMethod m : options.methods) {
        if (have && Has(*have, sigma, ToString(m))) continue;
        if (std::find(missing_sigmas.begin(), missing_sigmas.end(), sigma) == missing_sigmas.end()) {
          missing_sigmas.push_back(sigma);
        }
        if (std::find(missing.methods.begin(), missing.methods.end(), m) == missing.methods.end()) {
          missing.methods.push_back(m);
        }
      }
    }
    if (missing_sigmas.empty()) {
      ++skipped;
      progress.Update(static_cast<int>(n + 1));
      continue;
    }
    const double minutes = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / 60.0;
    if (minutes >= a.budget_min) {
      ++left;
      continue;
    }
    missing.sigmas = missing_sigmas;
    SweepSceneResult r = RunSweepScene(scene, missing);
    if (have) {  // keep what was measured before (the renders are the same for a seed)
      for (const SweepScore& s : have->scores) {
        if (!Has(r, s.sigma, s.method)) r.scores.push_back(s);
      }
      r.render_s += have->render_s;
      r.detect_s += have->detect_s;
    }
    const fs::path tmp = file.string() + ".tmp";
    WriteJsonFile(ToJson(r), tmp);
    fs::rename(tmp, file);
    ++ran;
    progress.Update(static_cast<int>(n + 1));
  }

  // Every scene file in the folder counts in the table, so pieces run with other grids add up.
  std::vector<SweepSceneResult> results;
  for (const fs::directory_entry& e : fs::directory_iterator(folder)) {
    if (e.path().extension() == ".json" && e.path().filename() != "sweep.json") results.push_back(Load(e.path()));
  }
  std::map<CellKey, Cell> cells;
  for (const SweepSceneResult& r : results) {
    for (const SweepScore& s : r.scores) {
      Cell& c = cells[{SizeName(r.scene.size), r.scene.bevel_roll_deg, r.scene.bevel_angle_deg, s.sigma, s.method}];
      ++c.seeds;
      c.frames += s.frames;
      c.detected += s.detected;
      for (const auto& [status, count] : s.refusals) c.refusals[status] += count;
      c.scatter_sum += s.scatter_median_um;
      c.scatter_worst = c.scatter_worst.cwiseMax(s.scatter_median_um);
      c.needle_sum += s.scatter_needle_um;
      if (s.mean_ei_um) {
        c.ei_sum += *s.mean_ei_um;
        c.ei_worst = std::max(c.ei_worst, *s.mean_ei_um);
        ++c.ei_count;
      }
    }
  }
  std::ostringstream md;
  md << "# Variety sweep\n\n"
     << "Trajectory #1, 30G needle with its lumen, Zeiss profile with retina; per cell the mean over its seeds of the "
        "per-seed figures. Scatter: median |e − ē| per axis (µm), e = detected − true tip; along / across / vertical: "
        "the same in the needle's frame. e_i: mean QKT residual (µm). Target: x, z ≤ 1, y ≤ 2, e_i ≤ 2.5, no "
        "refusal.\n\n"
     << "| size | roll ° | bevel ° | σ | method | seeds | scatter x / y / z | along / across / vertical | mean e_i | "
        "refused | target | small ÷ full e_i | σ40 ÷ σ0 e_i |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  nlohmann::json jcells = nlohmann::json::array();
  int passing = 0, judged_cells = 0;
  for (const auto& [key, c] : cells) {
    const auto& [size, roll, bevel, sigma, method] = key;
    const Eigen::Vector3d s = c.Scatter(), nd = c.Needle();
    std::string refused;
    for (const auto& [status, count] : c.refusals)
      refused += (refused.empty() ? "" : ", ") + std::to_string(count) + " " + status;
    std::optional<double> size_ratio, scatter_ratio, noise_ratio;
    if (size == "small" && c.Ei()) {
      const auto full = cells.find({"full", roll, bevel, sigma, method});
      if (full != cells.end() && full->second.Ei()) {
        size_ratio = *c.Ei() / *full->second.Ei();
        scatter_ratio = s.cwiseQuotient(full->second.Scatter().cwiseMax(1e-9)).maxCoeff();
      }
    }
    if (sigma == 40.0 && c.Ei()) {
      const auto zero = cells.find({size, roll, bevel, 0.0, method});
      if (zero != cells.end() && zero->second.Ei()) noise_ratio = *c.Ei() / *zero->second.Ei();
    }
    // The absolute targets are full size's; other sizes are judged by their ratio to it.
    const bool judged = size == "full";
    passing += judged && c.Passes() ? 1 : 0;
    judged_cells += judged ? 1 : 0;
    md << "| " << size << " | " << roll << " | " << bevel << " | " << sigma << " | " << method << " | " << c.seeds
       << " | " << Fixed(s.x(), 2) << " / " << Fixed(s.y(), 2) << " / " << Fixed(s.z(), 2) << " | " << Fixed(nd.x(), 2)
       << " / " << Fixed(nd.y(), 2) << " / " << Fixed(nd.z(), 2) << " | " << (c.Ei() ? Fixed(*c.Ei(), 2) : "—") << " | "
       << (refused.empty() ? "0" : std::to_string(c.frames - c.detected) + " (" + refused + ")") << " | "
       << (!judged      ? "—"
           : c.Passes() ? "met"
                        : "**missed**")
       << " | " << (size_ratio ? Fixed(*size_ratio, 2) + " (scatter ≤ " + Fixed(*scatter_ratio, 2) + ")" : "") << " | "
       << (noise_ratio ? Fixed(*noise_ratio, 2) : "") << " |\n";
    jcells.push_back(
        {{"size", size},
         {"bevel_roll_deg", roll},
         {"bevel_angle_deg", bevel},
         {"sigma", sigma},
         {"method", method},
         {"seeds", c.seeds},
         {"frames", c.frames},
         {"detected", c.detected},
         {"refusals", c.refusals},
         {"scatter_median_um", {s.x(), s.y(), s.z()}},
         {"scatter_worst_seed_um", {c.scatter_worst.x(), c.scatter_worst.y(), c.scatter_worst.z()}},
         {"scatter_needle_um", {nd.x(), nd.y(), nd.z()}},
         {"mean_ei_um", c.Ei() ? nlohmann::json(*c.Ei()) : nlohmann::json(nullptr)},
         {"mean_ei_worst_seed_um", c.ei_count > 0 ? nlohmann::json(c.ei_worst) : nlohmann::json(nullptr)},
         {"meets_target", judged ? nlohmann::json(c.Passes()) : nlohmann::json(nullptr)},
         {"small_over_full_scatter_max", scatter_ratio ? nlohmann::json(*scatter_ratio) : nlohmann::json(nullptr)},
         {"small_over_full_ei", size_ratio ? nlohmann::json(*size_ratio) : nlohmann::json(nullptr)},
         {"sigma40_over_sigma0_ei", noise_ratio ? nlohmann::json(*noise_ratio) : nlohmann::json(nullptr)}});
  }
  md << "\n"
     << passing << " of " << judged_cells << " full-size cells meet the target (small ÷ full: target ≤ 2.5; "
     << "σ40 ÷ σ0: target ≤ 1.5).\n";
  WriteJsonFile({{"status", "ok"}, {"cells", jcells}}, folder / "sweep.json");
  {
    std::ofstream f(folder / "sweep.md");
    f << md.str();
    if (!f) throw std::runtime_error((folder / "sweep.md").string() + ": cannot write");
  }
  const bool complete = left == 0;
  std::ostringstream human;
  human << "sweep: " << ran << " scenes run, " << skipped << " already done, " << left << " left"
        << (complete ? "" : " (budget reached: run again to continue)") << "; " << passing << " of " << judged_cells
        << " full-size cells meet the target; table in " << (folder / "sweep.md").string() << "\n";
  Emit({{"status", "ok"},
        {"scenes_run", ran},
        {"scenes_done_before", skipped},
        {"scenes_left", left},
        {"complete", complete},
        {"cells", cells.size()},
        {"full_size_cells", judged_cells},
        {"cells_meeting_target", passing},
        {"table", (folder / "sweep.md").string()}},
       human.str(), json);
  return kExitOk;
}

}  // namespace octcal::cli
