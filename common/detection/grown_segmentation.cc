#include "common/detection/grown_segmentation.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <tuple>

#include <Eigen/Core>

#include "common/detection/lattice_clusters.h"
#include "common/detection/section_ellipses.h"
#include "common/parallel/parallel_for.h"

namespace octcal::detection {

bool GrownPipelineApplies(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  return o.median_kernel_px == 3 && o.gaussian_kernel_px == 3 && g.nx >= 2 && g.nz >= 2;
}

namespace {

// Steps 1–3 up to the first filtered foreground sample of every A-scan (top[j·Nx + i], −1:
// none), fused with the pass over the volume: B-scan j's tops are found as soon as it is
// scanned, while its bytes and their pages are in the caches (found afterwards, most of their
// time went to fetching them again). Its level needs its statistics without the artefact rows,
// which are only known once the whole volume is scanned, so the pass takes them to be the
// previous volume's (fixed-pattern rows stay from volume to volume); when this volume's rows
// come out different, the tops are found again at the right levels. Returns the foreground at
// the right levels: *speculative, or *refound.
LazyForeground& ScanAndFindTops(const Volume& volume, const NeedleDetectorOptions& o, GrownWorkspace* ws,
                                std::optional<LazyForeground>* speculative, std::optional<LazyForeground>* refound,
                                Segmentation* seg, std::vector<int>* top) {
  const VolumeGeometry& g = volume.geometry();
  const auto nx = static_cast<std::size_t>(g.nx), ny = static_cast<std::size_t>(g.ny);
  VolumeScan& scan = ws->scan;
  if (ws->artifact_rows.size() != static_cast<std::size_t>(g.nz))
    ws->artifact_rows.assign(static_cast<std::size_t>(g.nz), false);
  ShapeScan(g, &scan);
  scan.artifact_row = ws->artifact_rows;  // the speculative foreground's mask
  speculative->emplace(volume, scan, std::vector<int>(ny, 255), &ws->foreground);
  top->assign(nx * ny, -1);
  auto find_tops = [&](LazyForeground& foreground, int j) {
    foreground.FirstForegroundOfBScan(j, top->data() + static_cast<std::size_t>(j) * nx);
  };
  const bool held = ScanVolume(volume, o.artifact_row_fraction, kArtifactLevel, o.threads, &scan, ws->artifact_rows,
                               [&](int j, double mean, double stddev) {
                                 (*speculative)->SetLevel(j, ThresholdLevel(BScanThreshold(o, mean, stddev)));
                                 find_tops(**speculative, j);
                               });
  ThresholdsFromScan(scan, o, seg);
  ws->artifact_rows = scan.artifact_row;
  if (held) return **speculative;
  std::vector<int> level;
  for (double threshold : seg->bscan_threshold) level.push_back(ThresholdLevel(threshold));
  refound->emplace(volume, scan, std::move(level), &ws->foreground);  // starts from no words
  ParallelFor(g.ny, o.threads, [&](int j) { find_tops(**refound, j); });
  return **refound;
}

}  // namespace

void SegmentAndGrow(const Volume& volume, const NeedleDetectorOptions& o, GrownWorkspace* workspace, Segmentation* seg,
                    DetectionTimings* t) {
  const VolumeGeometry& g = volume.geometry();
  NeighbourReach(o, g);  // before anything is allocated
  const auto t0 = Clock::now();
  std::vector<int> top;
  std::optional<LazyForeground> speculative, refound;
  LazyForeground& foreground = ScanAndFindTops(volume, o, workspace, &speculative, &refound, seg, &top);
  const auto t1 = Clock::now();

  const SectionEllipses ellipses = FindNeedleEllipses(top, g, o, &seg->ellipses);
  // Voted pixels: every foreground pixel in the box of a needle ellipse that passes its test,
  // as its memory offset (j·Nx + i)·Nz + k, so that sorting orders them (j, i, k).
  std::vector<std::size_t> voted;
  auto collect = [&](int i0, int i1, int j0, int j1, double z_lo, double z_hi, auto&& passes) {
    const int k0 = static_cast<int>(std::floor(z_lo / g.dz_mm)), k1 = static_cast<int>(std::ceil(z_hi / g.dz_mm));
    for (int j = std::max(0, j0); j <= std::min(g.ny - 1, j1); ++j) {
      for (int i = std::max(0, i0); i <= std::min(g.nx - 1, i1); ++i) {
        foreground.ForEachForeground(i, j, k0, k1 + 1, [&](int k) {
          if (passes(i, j, k)) voted.push_back(volume.Offset(i, j, k));
        });
      }
    }
  };
  for (int j = 0; j < g.ny; ++j) {
    for (const VoteEllipse& e : ellipses.x[static_cast<std::size_t>(j)]) {
      collect(static_cast<int>(std::floor((e.cx - e.half_x) / g.dx_mm)),
              static_cast<int>(std::ceil((e.cx + e.half_x) / g.dx_mm)), j, j, e.cz - e.half_z, e.cz + e.half_z,
              [&](int i, int, int k) { return e.Votes(i * g.dx_mm, k * g.dz_mm); });
    }
  }
  for (int i = 0; i < g.nx; ++i) {
    for (const VoteEllipse& e : ellipses.y[static_cast<std::size_t>(i)]) {
      collect(i, i, static_cast<int>(std::floor((e.cx - e.half_x) / g.dy_mm)),
              static_cast<int>(std::ceil((e.cx + e.half_x) / g.dy_mm)), e.cz - e.half_z, e.cz + e.half_z,
              [&](int, int j, int k) { return e.Votes(j * g.dy_mm, k * g.dz_mm); });
    }
  }
  std::sort(voted.begin(), voted.end());
  voted.erase(std::unique(voted.begin(), voted.end()), voted.end());
  const auto t2 = Clock::now();

  // The voxel grid: cell = ⌊p / leaf⌋ per axis in float (as ClusterPixelsGrid and PCL), with the
  // pixel range of every cell per axis.
  const float inverse_leaf = 1.0f / static_cast<float>(o.voxel_leaf_mm);
  struct Axis {
    std::vector<int> cell_of;  // per pixel index
    std::vector<int> first;    // per cell: first pixel index; first[c + 1] ends it
    int cells() const { return static_cast<int>(first.size()) - 1; }
  };
  auto make_axis = [&](int n, double spacing) {
    Axis a;
    for (int p = 0; p < n; ++p)
      a.cell_of.push_back(static_cast<int>(std::floor(static_cast<float>(p * spacing) * inverse_leaf)));
    a.first.assign(static_cast<std::size_t>(a.cell_of.back()) + 2, n);
    for (int p = n - 1; p >= 0; --p) a.first[static_cast<std::size_t>(a.cell_of[static_cast<std::size_t>(p)])] = p;
    for (int c = a.cells() - 1; c >= 0; --c)
      a.first[static_cast<std::size_t>(c)] =
          std::min(a.first[static_cast<std::size_t>(c)], a.first[static_cast<std::size_t>(c) + 1]);
    return a;
  };
  const Axis ax = make_axis(g.nx, g.dx_mm), ay = make_axis(g.ny, g.dy_mm), az = make_axis(g.nz, g.dz_mm);
  const std::size_t sx = static_cast<std::size_t>(ax.cells()), sy = static_cast<std::size_t>(ay.cells()),
                    sz = static_cast<std::size_t>(az.cells());
  RequireLatticeFits(sx * sy * sz, o.voxel_leaf_mm);
  // Lattice of cell states: 0 = not yet computed, −1 = no foreground pixel, n + 1 = cell n,
  // kInComponent = a cell the growth below has already put in a component (it skips such a cell
  // as it skips an empty one, without reading the cell). Only the cells around the clusters are
  // touched, and set back to 0 at the end.
  constexpr std::int32_t kInComponent = -2;
  std::vector<std::int32_t>& lattice = workspace->lattice;
  if (lattice.size() < sx * sy * sz) lattice.resize(sx * sy * sz, 0);
  std::vector<std::size_t> touched;
  const struct ResetTouched {  // also when something throws: the next volume needs a clean lattice
    std::vector<std::int32_t>& lattice;
    const std::vector<std::size_t>& touched;
    ~ResetTouched() {
      for (std::size_t linear : touched) lattice[linear] = 0;
    }
  } reset_touched{lattice, touched};
  struct Cell {
    Eigen::Vector3i c;
    std::size_t linear;
    GridPoint centroid;
    int component = -1;
  };
  std::vector<Cell> cells;
  // fn(i, j, k) for the foreground pixels of cell c in (j, i, k) order.
  auto for_each_pixel = [&](const Eigen::Vector3i& c, auto&& fn) {
    const int k_begin = az.first[static_cast<std::size_t>(c.z())],
              k_end = az.first[static_cast<std::size_t>(c.z()) + 1];
    for (int j = ay.first[static_cast<std::size_t>(c.y())]; j < ay.first[static_cast<std::size_t>(c.y()) + 1]; ++j) {
      for (int i = ax.first[static_cast<std::size_t>(c.x())]; i < ax.first[static_cast<std::size_t>(c.x()) + 1]; ++i) {
        foreground.ForEachForeground(i, j, k_begin, k_end, [&](int k) { fn(i, j, k); });
      }
    }
  };
  auto cell_at = [&](const Eigen::Vector3i& c) -> int {  // index into cells; −1: empty, or already in a component
    const std::size_t linear =
        (static_cast<std::size_t>(c.z()) * sy + static_cast<std::size_t>(c.y())) * sx + static_cast<std::size_t>(c.x());
    std::int32_t& state = lattice[linear];
    if (state != 0) return state < 0 ? -1 : state - 1;
    Eigen::Vector4d sum = Eigen::Vector4d::Zero();  // x, y, z, n in (j, i, k) order, as ClusterPixelsGrid adds them
    for_each_pixel(c, [&](int i, int j, int k) { sum += Eigen::Vector4d(i * g.dx_mm, j * g.dy_mm, k * g.dz_mm, 1.0); });
    touched.push_back(linear);
    if (sum.w() == 0.0) {
      state = -1;
      return -1;
    }
    const Eigen::Vector3d centroid = sum.head<3>() / sum.w();
    GridPoint q;
    q.x = static_cast<float>(centroid.x());
    q.y = static_cast<float>(centroid.y());
    q.z = static_cast<float>(centroid.z());
    q.voted = false;
    cells.push_back({c, linear, q, -1});
    state = static_cast<std::int32_t>(cells.size());
    return static_cast<int>(cells.size()) - 1;
  };
  std::vector<int> seeds;
  const std::size_t nx = static_cast<std::size_t>(g.nx), nz = static_cast<std::size_t>(g.nz);
  for (const std::size_t offset : voted) {
    const std::size_t a_scan = offset / nz;
    const int n = cell_at(Eigen::Vector3i(ax.cell_of[a_scan % nx], ay.cell_of[a_scan / nx], az.cell_of[offset % nz]));
    cells[static_cast<std::size_t>(n)].centroid.voted = true;  // Algorithm 1: a voxel votes if it holds a voted pixel
    seeds.push_back(n);
  }
  const double tolerance = ClusterTolerance(o, g);
  const float tolerance_sq = static_cast<float>(tolerance * tolerance);
  const int r = NeighbourReach(o, g);
  const Eigen::Vector3i lattice_size(static_cast<int>(sx), static_cast<int>(sy), static_cast<int>(sz));
  // The offsets to search: along an axis, the centroids of cells d apart are at least the gap
  // between their pixel ranges apart, never less than g(d) = the smallest such gap over the
  // axis's occupied cells; offsets whose gaps alone exceed the tolerance are never tested
  // (only cells they could not connect are skipped: the components stay those of the lattice).
  auto smallest_gaps = [&](const Axis& a, double spacing) {  // g(d) for d = 0 … r
    std::vector<double> gaps(static_cast<std::size_t>(r) + 1, std::numeric_limits<double>::infinity());
    gaps[0] = 0.0;
    for (int d = 1; d <= r; ++d) {
      for (int c = 0; c + d < a.cells(); ++c) {
        const int last = a.first[static_cast<std::size_t>(c) + 1] - 1, next = a.first[static_cast<std::size_t>(c + d)];
        const bool occupied =
            last >= a.first[static_cast<std::size_t>(c)] && a.first[static_cast<std::size_t>(c + d) + 1] > next;
        if (occupied)
          gaps[static_cast<std::size_t>(d)] = std::min(gaps[static_cast<std::size_t>(d)], (next - last) * spacing);
      }
    }
    return gaps;
  };
  const std::vector<double> gap_x = smallest_gaps(ax, g.dx_mm), gap_y = smallest_gaps(ay, g.dy_mm),
                            gap_z = smallest_gaps(az, g.dz_mm);
  std::vector<Eigen::Vector3i> reach;
  for (int dz = -r; dz <= r; ++dz) {
    for (int dy = -r; dy <= r; ++dy) {
      for (int dx = -r; dx <= r; ++dx) {
        if (dx == 0 && dy == 0 && dz == 0) continue;
        const double gx = gap_x[static_cast<std::size_t>(std::abs(dx))],
                     gy = gap_y[static_cast<std::size_t>(std::abs(dy))],
                     gz = gap_z[static_cast<std::size_t>(std::abs(dz))];
        // A margin of 10⁻⁴ for the centroids' rounding to float.
        if (gx * gx + gy * gy + gz * gz <= tolerance * tolerance * (1.0 + 1e-4)) reach.emplace_back(dx, dy, dz);
      }
    }
  }
  std::vector<std::ptrdiff_t> reach_step;  // each offset as a step of the lattice's linear index
  for (const Eigen::Vector3i& d : reach) {
    reach_step.push_back((static_cast<std::ptrdiff_t>(d.z()) * static_cast<std::ptrdiff_t>(sy) + d.y()) *
                             static_cast<std::ptrdiff_t>(sx) +
                         d.x());
  }
  std::vector<int> component_size;
  std::vector<std::size_t> component_first;  // smallest linear index, PCL's tie order
  for (int seed : seeds) {
    if (cells[static_cast<std::size_t>(seed)].component >= 0) continue;
    const int id = static_cast<int>(component_size.size());
    component_size.push_back(0);
    component_first.push_back(std::numeric_limits<std::size_t>::max());
    std::vector<int> queue{seed};
    cells[static_cast<std::size_t>(seed)].component = id;
    lattice[cells[static_cast<std::size_t>(seed)].linear] = kInComponent;
    for (std::size_t head = 0; head < queue.size(); ++head) {
      const int a = queue[head];
      const Eigen::Vector3i ca = cells[static_cast<std::size_t>(a)].c;
      const std::size_t a_linear = cells[static_cast<std::size_t>(a)].linear;
      ++component_size.back();
      component_first.back() = std::min(component_first.back(), a_linear);
      // A cell at least r cells from every face reaches its neighbours by a step of the linear
      // index, without bounds checks; most are already known (empty or a cell).
      const bool interior = (ca.array() >= r).all() && (ca.array() < lattice_size.array() - r).all();
      for (std::size_t n = 0; n < reach.size(); ++n) {
        int b = -1;
        if (interior) {
          const std::int32_t state =
              lattice[static_cast<std::size_t>(static_cast<std::ptrdiff_t>(a_linear) + reach_step[n])];
          if (state < 0) continue;  // empty, or already in a component
          b = state > 0 ? state - 1 : cell_at(ca + reach[n]);
        } else {
          const Eigen::Vector3i cb = ca + reach[n];
          if ((cb.array() < 0).any() || (cb.array() >= lattice_size.array()).any()) continue;
          b = cell_at(cb);
        }
        if (b < 0 || cells[static_cast<std::size_t>(b)].component >= 0) continue;
        const GridPoint& pa = cells[static_cast<std::size_t>(a)].centroid;
        const GridPoint& pb = cells[static_cast<std::size_t>(b)].centroid;
        const float ex = pa.x - pb.x, ey = pa.y - pb.y, ez = pa.z - pb.z;
        if (ex * ex + ey * ey + ez * ez > tolerance_sq) continue;
        cells[static_cast<std::size_t>(b)].component = id;
        lattice[cells[static_cast<std::size_t>(b)].linear] = kInComponent;
        queue.push_back(b);
      }
    }
  }
  const auto t3 = Clock::now();

  // Components → clusters (size ≥ min_cluster_points), largest first, ties by first cell; the
  // cells of every component in lattice order; the pixels of the clusters in (j, i, k) order.
  std::vector<int> order;
  for (int c = 0; c < static_cast<int>(component_size.size()); ++c) {
    if (component_size[static_cast<std::size_t>(c)] >= o.min_cluster_points) order.push_back(c);
  }
  std::sort(order.begin(), order.end(), [&](int x, int y) {
    if (component_size[static_cast<std::size_t>(x)] != component_size[static_cast<std::size_t>(y)]) {
      return component_size[static_cast<std::size_t>(x)] > component_size[static_cast<std::size_t>(y)];
    }
    return component_first[static_cast<std::size_t>(x)] < component_first[static_cast<std::size_t>(y)];
  });
  std::vector<int> cluster_of(component_size.size(), -1);
  for (std::size_t n = 0; n < order.size(); ++n) cluster_of[static_cast<std::size_t>(order[n])] = static_cast<int>(n);
  std::vector<int> grown;
  for (int n = 0; n < static_cast<int>(cells.size()); ++n) {
    if (cells[static_cast<std::size_t>(n)].component >= 0) grown.push_back(n);
  }
  std::sort(grown.begin(), grown.end(), [&](int x, int y) {
    return cells[static_cast<std::size_t>(x)].linear < cells[static_cast<std::size_t>(y)].linear;
  });
  seg->grid.clear();
  seg->grid_cluster.clear();
  seg->cluster_votes.assign(order.size(), 0);
  seg->cluster_points.assign(order.size(), 0);
  // A cell's pixels in one A-scan are a depth range, and the ranges of different cells never
  // overlap: sorting the ranges orders the pixels, and the voted list (same order) merges in.
  struct Range {
    int j, i, k_begin, k_end, cluster;
    bool operator<(const Range& other) const {
      return std::tie(j, i, k_begin) < std::tie(other.j, other.i, other.k_begin);
    }
  };
  std::vector<Range> ranges;
  for (int n : grown) {
    const Cell& cell = cells[static_cast<std::size_t>(n)];
    const int cluster = cluster_of[static_cast<std::size_t>(cell.component)];
    seg->grid.push_back(cell.centroid);
    seg->grid_cluster.push_back(cluster);
    if (cluster < 0) continue;
    ++seg->cluster_points[static_cast<std::size_t>(cluster)];
    if (cell.centroid.voted) ++seg->cluster_votes[static_cast<std::size_t>(cluster)];
    for (int j = ay.first[static_cast<std::size_t>(cell.c.y())]; j < ay.first[static_cast<std::size_t>(cell.c.y()) + 1];
         ++j) {
      for (int i = ax.first[static_cast<std::size_t>(cell.c.x())];
           i < ax.first[static_cast<std::size_t>(cell.c.x()) + 1]; ++i) {
        ranges.push_back({j, i, az.first[static_cast<std::size_t>(cell.c.z())],
                          az.first[static_cast<std::size_t>(cell.c.z()) + 1], cluster});
      }
    }
  }
  std::sort(ranges.begin(), ranges.end());
  seg->pixels.clear();
  seg->pixel_cluster.clear();
  auto next_voted = voted.begin();
  for (const Range& range : ranges) {
    foreground.ForEachForeground(range.i, range.j, range.k_begin, range.k_end, [&](int k) {
      const std::size_t pixel = volume.Offset(range.i, range.j, k);
      while (next_voted != voted.end() && *next_voted < pixel) ++next_voted;
      const bool is_voted = next_voted != voted.end() && *next_voted == pixel;
      seg->pixels.push_back({static_cast<std::uint16_t>(range.i), static_cast<std::uint16_t>(range.j),
                             static_cast<std::uint16_t>(k), is_voted});
      seg->pixel_cluster.push_back(range.cluster);
    });
  }
  t->threshold_filter_s += Seconds(t0, t1);
  t->contours_ellipses_s += Seconds(t1, t2);
  t->clustering_s += Seconds(t2, t3);
  t->cloud_voxel_grid_s += Seconds(t3, Clock::now());
}

}  // namespace octcal::detection
