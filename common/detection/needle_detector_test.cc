#include "common/detection/needle_detector.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include <gtest/gtest.h>

#include "common/detection/foreground.h"
#include "common/io/dataset.h"
#include "common/io/nrrd.h"
#include "common/simulation/oct_renderer.h"
#include "common/simulation/simulated_world.h"
#include "tests/real_data.h"

namespace octcal {
namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct TrackErrors {
  int detected = 0, failed = 0;
  Eigen::Vector3d displacement_median_um = Eigen::Vector3d::Zero();  // per axis
  Eigen::Vector3d scatter_rms_um = Eigen::Vector3d::Zero();          // after the mean offset
  Eigen::Vector3d offset_um = Eigen::Vector3d::Zero();
};

// Robot steps are pure translations, so a constant offset between detected and true tip
// cancels in calibration: what matters is the error of frame-to-frame displacements and the
// scatter about the mean offset.
TrackErrors Track(const SimulatedWorldOptions& world_options, const std::vector<Eigen::Vector3d>& trajectory,
                  const NeedleDetectorOptions& options) {
  const SimulatedWorld world(world_options);
  std::vector<Eigen::Vector3d> estimated, truth;
  TrackErrors e;
  for (std::size_t f = 0; f < trajectory.size(); ++f) {
    const SimulatedFrame frame = world.Acquire(trajectory[f], static_cast<int>(f));
    const NeedleDetection d = DetectNeedle(frame.volume, world_options.distortion, options);
    if (!d.ok()) {
      ++e.failed;
      std::printf("  frame %zu refused: %s (%s)\n", f, ToString(d.status).c_str(), d.message.c_str());
      continue;
    }
    ++e.detected;
    estimated.push_back(d.tip_mm);
    truth.push_back(options.ball ? *frame.truth.p_Ball_O : frame.truth.p_Tip_O);
  }
  std::vector<double> axis[3];
  for (std::size_t n = 1; n < estimated.size(); ++n) {
    const Eigen::Vector3d err = (estimated[n] - estimated[n - 1]) - (truth[n] - truth[n - 1]);
    for (int a = 0; a < 3; ++a) axis[a].push_back(1000.0 * std::abs(err[a]));
  }
  for (int a = 0; a < 3; ++a) e.displacement_median_um[a] = Median(axis[a]);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (std::size_t n = 0; n < estimated.size(); ++n) mean += estimated[n] - truth[n];
  mean /= std::max<std::size_t>(1, estimated.size());
  Eigen::Vector3d sq = Eigen::Vector3d::Zero();
  for (std::size_t n = 0; n < estimated.size(); ++n) sq += (1000.0 * (estimated[n] - truth[n] - mean)).cwiseAbs2();
  e.scatter_rms_um = (sq / std::max<std::size_t>(1, estimated.size())).cwiseSqrt();
  e.offset_um = 1000.0 * mean;
  return e;
}

void Print(const char* label, const TrackErrors& e) {
  std::printf(
      "[%s] %d detected, %d refused; displacement error median (x, y, z) = (%.2f, %.2f, %.2f) um; "
      "scatter (%.2f, %.2f, %.2f) um; mean offset (%.1f, %.1f, %.1f) um\n",
      label, e.detected, e.failed, e.displacement_median_um.x(), e.displacement_median_um.y(),
      e.displacement_median_um.z(), e.scatter_rms_um.x(), e.scatter_rms_um.y(), e.scatter_rms_um.z(), e.offset_um.x(),
      e.offset_um.y(), e.offset_um.z());
}

SimulatedWorldOptions World(VolumeSize size, double sigma, bool ball = false) {
  SimulatedWorldOptions o;
  o.geometry = PaperGeometry(size);
  o.realism.added_noise_sigma = sigma;
  o.realism.threads = 2;
  o.ball = ball;
  return o;
}

// Issue #3 acceptance, at the paper's full size (512 × 128 × 1024, B-scans 24 µm apart):
// displacement error medians ≤ 2 µm in X and Z and ≤ 4 µm in Y with the sub-slice method.
TEST(NeedleDetectorAccuracyTest, SubSliceTipOnTrajectory1AtFullSize) {
  NeedleDetectorOptions options;
  const TrackErrors e = Track(World(VolumeSize::kFull, 0.0), PaperTrajectory1(), options);
  Print("axis, full size, sigma 0, trajectory 1", e);
  EXPECT_EQ(e.failed, 0);
  EXPECT_LE(e.displacement_median_um.x(), 2.0);
  EXPECT_LE(e.displacement_median_um.y(), 4.0);
  EXPECT_LE(e.displacement_median_um.z(), 2.0);
}

// The paper's method on the same kind of data, for comparison: its tip is quantised to the
// B-scan spacing along Y (49 µm at small size), so only a loose bound holds.
TEST(NeedleDetectorAccuracyTest, PaperMethodIsQuantisedToTheSliceSpacing) {
  NeedleDetectorOptions options;
  options.method = TipMethod::kPaper;
  options.insertion_direction = InsertionDirection::kPlusY;
  const TrackErrors paper = Track(World(VolumeSize::kSmall, 0.0), PaperTrajectory1(), options);
  Print("paper, small size, sigma 0, trajectory 1", paper);
  const TrackErrors axis = Track(World(VolumeSize::kSmall, 0.0), PaperTrajectory1(), NeedleDetectorOptions{});
  Print("axis, small size, sigma 0, trajectory 1", axis);
  EXPECT_EQ(paper.failed, 0);
  const double slice_um = 1000.0 * PaperGeometry(VolumeSize::kSmall).dy_mm;
  EXPECT_LE(paper.scatter_rms_um.y(), slice_um);                 // within a slice
  EXPECT_LT(axis.scatter_rms_um.y(), paper.scatter_rms_um.y());  // sub-slice beats first-slice
}

// Threads split the per-B-scan steps only: the result is the same to the last bit.
TEST(NeedleDetectorTest, ThreadsDoNotChangeTheResult) {
  SimulatedWorldOptions w = World(VolumeSize::kSmall, 20.0);
  const SimulatedFrame frame = SimulatedWorld(w).Acquire(Eigen::Vector3d::Zero(), 0);
  NeedleDetectorOptions one, two;
  two.threads = 2;
  const NeedleDetection a = DetectNeedle(frame.volume, w.distortion, one),
                        b = DetectNeedle(frame.volume, w.distortion, two);
  ASSERT_TRUE(a.ok()) << a.status;
  EXPECT_EQ(a.status, b.status);
  EXPECT_EQ(a.tip_mm, b.tip_mm);
  EXPECT_EQ(a.needle_votes, b.needle_votes);
  EXPECT_EQ(a.cloud.size(), b.cloud.size());
  NeedleDetectorOptions bad;
  bad.threads = 0;
  EXPECT_THROW(DetectNeedle(frame.volume, w.distortion, bad), std::invalid_argument);
}

// The end method follows the needle on simulated volumes too: its point is fixed on the
// needle, so frame-to-frame displacements match the robot's. It averages whole voxels (no
// sub-sample surface, no sub-slice footprint), so its bounds are a quarter of the small size's
// pitch: 12 µm in Y (B-scans 49 µm apart), 3 µm in X (11.8 µm) and in Z (5.1 µm samples).
TEST(NeedleDetectorAccuracyTest, EndMethodFollowsTheNeedleOnTrajectory1) {
  NeedleDetectorOptions options;
  options.method = TipMethod::kEnd;
  const TrackErrors e = Track(World(VolumeSize::kSmall, 0.0), PaperTrajectory1(), options);
  Print("end, small size, sigma 0, trajectory 1", e);
  EXPECT_EQ(e.failed, 0);
  EXPECT_LE(e.displacement_median_um.x(), 3.0);
  EXPECT_LE(e.displacement_median_um.y(), 0.25 * 1000.0 * PaperGeometry(VolumeSize::kSmall).dy_mm);
  EXPECT_LE(e.displacement_median_um.z(), 3.0);
}

// Issue #3: success ≥ 99 % for σ up to 40, with the accuracy that calibration needs. Small
// volumes keep CI short; the bound is that of full size with the small size's coarser pixels
// (2 × the sampling).
TEST(NeedleDetectorAccuracyTest, RobustToThePapersNoiseSigma40OnTrajectory2) {
  const TrackErrors e = Track(World(VolumeSize::kSmall, 40.0), PaperTrajectory2(), NeedleDetectorOptions{});
  Print("axis, small size, sigma 40, trajectory 2", e);
  EXPECT_EQ(e.failed, 0);
  EXPECT_LE(e.displacement_median_um.x(), 4.0);
  EXPECT_LE(e.displacement_median_um.y(), 8.0);
  EXPECT_LE(e.displacement_median_um.z(), 4.0);
}

// Issue #3: ball centre error ≤ 2 µm without noise — absolute, against the true centre.
TEST(NeedleDetectorAccuracyTest, BallCentreWithin2um) {
  NeedleDetectorOptions options;
  options.ball = true;
  const SimulatedWorldOptions w = World(VolumeSize::kSmall, 0.0, true);
  const SimulatedWorld world(w);
  const auto trajectory = PaperTrajectory2();
  for (std::size_t f = 0; f < trajectory.size(); f += 6) {
    const SimulatedFrame frame = world.Acquire(trajectory[f], static_cast<int>(f));
    const NeedleDetection d = DetectNeedle(frame.volume, w.distortion, options);
    ASSERT_TRUE(d.ok()) << d.status << ": " << d.message;
    const double error_um = 1000.0 * (d.tip_mm - *frame.truth.p_Ball_O).norm();
    std::printf("  ball frame %zu: centre error %.2f um, radius %.4f mm, inliers %.2f\n", f, error_um, d.ball_radius_mm,
                d.ball_inlier_ratio);
    EXPECT_LE(error_um, 2.0);
    EXPECT_NEAR(d.ball_radius_mm, 0.25, 0.005);
  }
}

// --- Honest failure: a status, never a point. ------------------------------------------------

Volume Render(const Scene& scene) {
  OctRealism realism;
  realism.threads = 2;
  return RenderOctVolume(scene, PaperGeometry(VolumeSize::kSmall), FanModel::Paper(), realism, 77);
}

NeedleModel DefaultNeedle() { return NeedleModel{}; }

TEST(NeedleDetectorFailureTest, NoNeedle) {
  Scene scene;
  scene.retina = RetinaModel{};
  const NeedleDetection d = DetectNeedle(Render(scene), FanModel::Paper(), NeedleDetectorOptions{});
  EXPECT_EQ(d.status, DetectionStatus::kNoNeedle) << d.message;
}

TEST(NeedleDetectorFailureTest, TipOutOfView) {
  Scene scene;
  scene.retina = RetinaModel{};
  NeedleModel n = DefaultNeedle();
  n.p_Tip_O = Eigen::Vector3d(1.5, 3.4, 1.0);  // past the last B-scan (y = 3.1 mm)
  scene.needles = {n};
  const NeedleDetection d = DetectNeedle(Render(scene), FanModel::Paper(), NeedleDetectorOptions{});
  EXPECT_EQ(d.status, DetectionStatus::kTipOutOfView) << d.message;
}

Scene TwoNeedlesScene() {
  Scene scene;
  scene.retina = RetinaModel{};
  NeedleModel a = DefaultNeedle(), b = DefaultNeedle();
  a.p_Tip_O = Eigen::Vector3d(0.9, 1.8, 1.0);
  b.p_Tip_O = Eigen::Vector3d(2.1, 1.8, 1.0);
  scene.needles = {a, b};
  return scene;
}

Scene NeedleInRetinaScene() {
  Scene scene;
  scene.retina = RetinaModel{};
  NeedleModel n = DefaultNeedle();
  n.p_Tip_O = Eigen::Vector3d(1.5, 1.55, 1.72);  // 20 µm into the retina at its apex
  scene.needles = {n};
  return scene;
}

TEST(NeedleDetectorFailureTest, TwoNeedles) {
  const NeedleDetection d = DetectNeedle(Render(TwoNeedlesScene()), FanModel::Paper(), NeedleDetectorOptions{});
  EXPECT_EQ(d.status, DetectionStatus::kTwoNeedles) << d.message;
}

TEST(NeedleDetectorFailureTest, NeedleTouchingTissue) {
  const NeedleDetection d = DetectNeedle(Render(NeedleInRetinaScene()), FanModel::Paper(), NeedleDetectorOptions{});
  EXPECT_EQ(d.status, DetectionStatus::kTouchesTissue) << d.message;
}

TEST(NeedleDetectorFailureTest, NoBall) {
  Scene scene;
  scene.retina = RetinaModel{};
  scene.needles = {DefaultNeedle()};
  NeedleDetectorOptions options;
  options.ball = true;
  const NeedleDetection d = DetectNeedle(Render(scene), FanModel::Paper(), options);
  EXPECT_EQ(d.status, DetectionStatus::kNoBall) << d.message << " centre " << d.tip_mm.transpose() << " r "
                                                << d.ball_radius_mm << " inliers " << d.ball_inlier_ratio;
}

TEST(NeedleDetectorFailureTest, RejectsBadInputs) {
  NeedleDetectorOptions options;
  options.method = TipMethod::kPaper;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("insertion direction"), std::string::npos);
  Volume floats(VoxelType::kFloat32, PaperGeometry(VolumeSize::kTiny));
  EXPECT_THROW(DetectNeedle(floats, std::nullopt, NeedleDetectorOptions{}), std::invalid_argument);
  NeedleDetectorOptions bad;
  bad.median_kernel_px = 4;
  EXPECT_THROW(DetectNeedle(Render(Scene{}), std::nullopt, bad), std::invalid_argument);
  // A leaf far below the cluster tolerance: refused before any lattice is allocated, by both
  // lattice clusterings, with the reason.
  Scene scene;
  scene.needles = {DefaultNeedle()};
  const Volume v = Render(scene);
  for (const Clustering c : {Clustering::kGrown, Clustering::kGrid}) {
    NeedleDetectorOptions tiny_leaf;
    tiny_leaf.clustering = c;
    tiny_leaf.voxel_leaf_mm = 0.001;
    try {
      DetectNeedle(v, std::nullopt, tiny_leaf);
      ADD_FAILURE() << ToString(c) << ": a 1 µm leaf was accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("voxel leaf"), std::string::npos) << e.what();
    }
  }
}

// --- Real volumes (shared/data): a tip or an honest refusal on every frame. ----------------

// The repository's 35 real frames (tests/data/hexapod): a tip where the needle's end is in view,
// and on the others the refusal their pictures show: the tip out of view (frames 20 and 22),
// two needle-like clusters (221), and a needle whose image breaks before its end (1437, 1523),
// where the end method used to report the break as the tip, 0.7–0.8 mm from where it is.
TEST(NeedleDetectorRealDataTest, HexapodFixturesGetTheirTipOrTheirRefusal) {
  const Dataset dataset = ReadDataset(testing::TestDataDir() / "hexapod");
  ASSERT_EQ(dataset.frames.size(), 35u);
  const std::map<int, DetectionStatus> refusals{{20, DetectionStatus::kTipOutOfView},
                                                {22, DetectionStatus::kTipOutOfView},
                                                {221, DetectionStatus::kTwoNeedles},
                                                {1437, DetectionStatus::kTipNotAtNeedleEnd},
                                                {1523, DetectionStatus::kTipNotAtNeedleEnd}};
  NeedleDetectorOptions end;
  end.method = TipMethod::kEnd;
  for (std::size_t f = 0; f < dataset.frames.size(); ++f) {
    const int recording_frame = dataset.frames[f].extra.at("recording_frame").get<int>();
    const NeedleDetection d = DetectNeedle(ReadNrrd(dataset.VolumePath(f)), std::nullopt, end);
    std::printf("  frame %d: %s, end distance %.3f mm, axis RMS %.3f mm%s%s\n", recording_frame,
                ToString(d.status).c_str(), d.end_distance_mm, d.axis_rms_residual_mm, d.ok() ? "" : ": ",
                d.message.c_str());
    const auto refusal = refusals.find(recording_frame);
    if (refusal == refusals.end()) {
      EXPECT_TRUE(d.ok()) << "frame " << recording_frame << ": " << d.status << " (" << d.message << ")";
      // The window's centroid lies about half the window behind the end; more is a doubtful tip.
      EXPECT_LT(d.end_distance_mm, end.end_window_mm) << "frame " << recording_frame;
      EXPECT_GE(d.edge_distance_mm, end.edge_margin_mm);
    } else {
      EXPECT_EQ(d.status, refusal->second) << "frame " << recording_frame << ": " << d.message;
      EXPECT_FALSE(d.message.empty());
    }
  }
}

TEST(NeedleDetectorRealDataTest, HexapodVolumesGetATipOrARefusal) {
  const std::filesystem::path folder = testing::SharedDataDir() / "hexapod-needle-oct";
  OCTCAL_REQUIRE_SHARED_DATA(folder);
  const Dataset dataset = ReadDataset(folder);
  std::map<std::string, int> statuses;
  int ok = 0;
  for (std::size_t f = 0; f < dataset.frames.size(); ++f) {
    const NeedleDetection d = DetectNeedle(ReadNrrd(dataset.VolumePath(f)), std::nullopt, NeedleDetectorOptions{});
    ++statuses[ToString(d.status)];
    if (d.ok()) {
      ++ok;
      EXPECT_TRUE(d.tip_mm.allFinite());
      EXPECT_GE(d.edge_distance_mm, NeedleDetectorOptions{}.edge_margin_mm);
    } else {
      EXPECT_FALSE(d.message.empty()) << "frame " << f << ": a refusal says why";
    }
  }
  for (const auto& [status, count] : statuses) std::printf("  %s: %d\n", status.c_str(), count);
  // Issue #3: a tip on ≥ 92 % of the frames (in some the tip has left the field of view).
  EXPECT_GE(ok, static_cast<int>(0.92 * static_cast<double>(dataset.frames.size())));
}

// The lattice's connected components are PCL's Euclidean clusters (same connectivity graph):
// same statuses, clusters, votes and tips — on simulated volumes with tissue, noise and a ball,
// and on real ones. (Centroids are summed in double here, in float by PCL: 1e-6 mm apart at
// most, far below any tolerance test's margin, so every decision and tip is the same.) And the
// grown clusters are the lattice's that hold votes, from the lazily filtered foreground: the
// same numbers in the same order, so the same tip to the last bit (1e-12 mm).
// `stream`, when given, is a grown detector that has seen the volumes before this one.
void ExpectSameClusters(const Volume& volume, const std::optional<FanModel>& model, NeedleDetectorOptions o,
                        const std::string& what, NeedleDetector* stream = nullptr) {
  o.clustering = Clustering::kPcl;
  const NeedleDetection pcl = DetectNeedle(volume, model, o);
  o.clustering = Clustering::kGrid;
  const NeedleDetection grid = DetectNeedle(volume, model, o);
  o.clustering = Clustering::kGrown;
  const NeedleDetection grown = stream ? stream->Detect(volume, model) : DetectNeedle(volume, model, o);
  EXPECT_EQ(grid.status, pcl.status) << what;
  EXPECT_EQ(grid.clusters, pcl.clusters) << what;
  EXPECT_EQ(grid.needle_votes, pcl.needle_votes) << what;
  EXPECT_EQ(grid.needle_cluster_points, pcl.needle_cluster_points) << what;
  EXPECT_EQ(grid.cloud.size(), pcl.cloud.size()) << what;
  if (grid.ok() && pcl.ok()) {
    EXPECT_LT((grid.tip_mm - pcl.tip_mm).norm(), 1e-6) << what;
  }
  EXPECT_EQ(grown.status, grid.status) << what << " (grown)";
  EXPECT_EQ(grown.ellipses_fitted, grid.ellipses_fitted) << what << " (grown)";
  EXPECT_EQ(grown.needle_ellipses, grid.needle_ellipses) << what << " (grown)";
  EXPECT_EQ(grown.needle_votes, grid.needle_votes) << what << " (grown)";
  EXPECT_EQ(grown.second_cluster_votes, grid.second_cluster_votes) << what << " (grown)";
  EXPECT_EQ(grown.needle_cluster_points, grid.needle_cluster_points) << what << " (grown)";
  EXPECT_LE(grown.clusters, grid.clusters) << what << " (grown)";
  EXPECT_LE(grown.cloud.size(), grid.cloud.size()) << what << " (grown)";
  if (grown.ok() && grid.ok()) {
    EXPECT_LT((grown.tip_mm - grid.tip_mm).norm(), 1e-12) << what << " (grown)";
  }
}

TEST(NeedleDetectorClusteringTest, SameClustersAsPclOnSimulatedVolumes) {
  SimulatedWorldOptions w;
  w.geometry = PaperGeometry(VolumeSize::kSmall);
  w.realism.added_noise_sigma = 20.0;
  w.ball = true;
  const SimulatedWorld world(w);
  const std::vector<Eigen::Vector3d> trajectory = PaperTrajectory2();
  for (int f : {0, 9, 17, 30}) {
    const Volume v = world.Acquire(trajectory[static_cast<std::size_t>(f)], f).volume;
    NeedleDetectorOptions o;
    ExpectSameClusters(v, w.distortion, o, "tip, frame " + std::to_string(f));
    o.ball = true;
    ExpectSameClusters(v, w.distortion, o, "ball, frame " + std::to_string(f));
  }
}

// The refusals too: two needles (two voted clusters) and a needle grown into the retina.
TEST(NeedleDetectorClusteringTest, SameClustersAsPclWhenDetectionFails) {
  ExpectSameClusters(Render(TwoNeedlesScene()), FanModel::Paper(), NeedleDetectorOptions{}, "two needles");
  ExpectSameClusters(Render(NeedleInRetinaScene()), FanModel::Paper(), NeedleDetectorOptions{}, "needle in the retina");
}

// The fused pass finds each B-scan's tops at levels taken with the previous volume's artefact
// rows; a stream whose rows come and go must still give the lattice's clusters every time
// (rows appear: found again; stay: kept; go or move: found again).
TEST(NeedleDetectorClusteringTest, SameClustersWhenTheArtefactRowsChangeBetweenVolumes) {
  SimulatedWorldOptions w;
  w.geometry = PaperGeometry(VolumeSize::kSmall);
  const SimulatedWorld world(w);
  const Volume clean = world.Acquire(Eigen::Vector3d::Zero(), 0).volume;
  auto with_rows = [&](int k0) {
    Volume v = clean;
    const VolumeGeometry& g = v.geometry();
    for (int j = 0; j < g.ny; ++j) {
      for (int i = 0; i < g.nx; ++i) {
        for (int k = k0; k < k0 + 2; ++k) v.data<std::uint8_t>()[v.Offset(i, j, k)] = 200;
      }
    }
    return v;
  };
  const Volume rows_a = with_rows(40), rows_b = with_rows(70);
  ASSERT_TRUE(ScanVolume(rows_a, NeedleDetectorOptions{}.artifact_row_fraction, 128.0, 1).artifact_row[40]);
  int n = 0;
  NeedleDetector stream{NeedleDetectorOptions{}};
  for (const Volume* v : {&clean, &rows_a, &rows_a, &clean, &rows_b, &rows_a}) {
    ExpectSameClusters(*v, w.distortion, NeedleDetectorOptions{}, "volume " + std::to_string(n++) + " of the stream",
                       &stream);
  }
}

TEST(NeedleDetectorClusteringTest, SameClustersAsPclOnRealVolumes) {
  const Dataset dataset = ReadDataset(testing::TestDataDir() / "hexapod");
  for (std::size_t f = 0; f < dataset.frames.size(); f += 3) {
    ExpectSameClusters(ReadNrrd(dataset.VolumePath(f)), std::nullopt, NeedleDetectorOptions{},
                       "real frame " + std::to_string(f));
  }
}

}  // namespace
}  // namespace octcal
