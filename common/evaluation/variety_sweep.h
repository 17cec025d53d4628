#pragma once

/// @file
/// The variety sweep (docs/simulation.md): how the tip detectors hold across needles rolled and bevelled
/// any way. One sweep scene is the default simulated world (Zeiss profile, retina, trajectory #1)
/// with a 30G needle with its lumen at a given bevel roll and bevel angle, under a given seed;
/// every one of its 31 volumes is rendered once, and for each test noise σ a copy gets the
/// paper's Gaussian noise before each detector looks at it.
///
/// Per (scene, σ, detector), against the simulator's truth (this is an evaluation harness: it
/// reads the truth to score the estimates, never to make them):
///   - scatter: with e_f = p̂_f − p_f (detected minus true tip, corrected frame) and ē their
///     mean over the detected frames (the constant offset the hand-eye translation absorbs),
///     the per-axis median of |e_f − ē| (µm); also along the needle (a), across it in the
///     horizontal (b = a × z normalised) and across it in the vertical (a × b);
///   - mean e_i of the QKT calibration of the detected frames (µm), as `octcal experiment`;
///   - refusals by status, and per frame the tip error and the stage figures the detector
///     reports (needle ellipses, votes, footprint A-scans, taper slope), for diagnosis.

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "common/detection/needle_detector.h"
#include "common/simulation/simulated_world.h"

namespace octcal {

struct SweepScene {
  double bevel_roll_deg = 0.0;
  double bevel_angle_deg = 20.0;
  std::uint64_t seed = 1;
  VolumeSize size = VolumeSize::kFull;
  int gauge = 30;  ///< With its lumen.

  /// A stable name: "full_roll030_bevel20_seed1" (the gauge is added when it is not 30).
  std::string Key() const;
};

/// The simulated world of a sweep scene (frames rendered on one thread each).
SimulatedWorldOptions SweepWorld(const SweepScene& scene);

struct SweepOptions {
  std::vector<double> sigmas{0.0, 20.0};
  std::vector<TipMethod> methods{TipMethod::kAxis, TipMethod::kEnd, TipMethod::kPaper};
  int threads = 2;  ///< Frames rendered and detected in parallel.
};

/// What the detector reported on one frame, with its error against the truth.
struct SweepFrame {
  std::string status;
  Eigen::Vector3d error_um = Eigen::Vector3d::Zero();  ///< p̂ − p (corrected frame), when ok.
  int needle_ellipses = 0, needle_votes = 0, footprint_a_scans = 0, clusters = 0;
  double taper_slope = 0.0, taper_rms_um = 0.0, axis_rms_um = 0.0;
};

struct SweepScore {
  std::string method;
  double sigma = 0.0;
  int frames = 0, detected = 0;
  std::map<std::string, int> refusals;
  Eigen::Vector3d scatter_median_um = Eigen::Vector3d::Zero();  ///< x, y, z
  Eigen::Vector3d scatter_needle_um = Eigen::Vector3d::Zero();  ///< along, across, vertical
  Eigen::Vector3d offset_um = Eigen::Vector3d::Zero();          ///< ē
  std::optional<double> mean_ei_um;                             ///< nullopt: not registered
  std::vector<SweepFrame> per_frame;
};

struct SweepSceneResult {
  SweepScene scene;
  double render_s = 0.0, detect_s = 0.0;
  std::vector<SweepScore> scores;  ///< One per (σ, method), σ-major.
};

/// Renders the scene's trajectory #1 and scores every (σ, method). Throws std::invalid_argument
/// for invalid options.
SweepSceneResult RunSweepScene(const SweepScene& scene, const SweepOptions& options);

nlohmann::json ToJson(const SweepSceneResult& result);
/// Throws std::runtime_error naming the field when the JSON is not one ToJson wrote.
SweepSceneResult SweepSceneResultFromJson(const nlohmann::json& j);

}  // namespace octcal
