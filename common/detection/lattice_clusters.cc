#include "common/detection/lattice_clusters.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace octcal::detection {

// The voxel lattices index their cells with 4-byte ids.
void RequireLatticeFits(std::size_t cells, double leaf_mm) {
  if (cells > std::size_t{1} << 31) {
    throw std::invalid_argument("needle detector: a voxel grid of " + std::to_string(cells) +
                                " cells; the voxel leaf " + std::to_string(leaf_mm) +
                                " mm is too small for this volume");
  }
}

double ClusterTolerance(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  return o.cluster_tolerance_mm > 0.0 ? o.cluster_tolerance_mm : std::max(0.05, 1.6 * std::max(g.dx_mm, g.dy_mm));
}

// Centroids of cells d cells apart are at least (d − 1)·leaf apart, so only cells within
// r = ⌊t / leaf⌋ + 1 of each other can connect. Throws std::invalid_argument when a leaf far
// below the tolerance would make every cell search (2r + 1)³ others.
int NeighbourReach(const NeedleDetectorOptions& o, const VolumeGeometry& g) {
  constexpr int kMaxReach = 16;
  const double tolerance = ClusterTolerance(o, g);
  const int r = static_cast<int>(std::floor(tolerance / o.voxel_leaf_mm)) + 1;
  if (r > kMaxReach) {
    throw std::invalid_argument("needle detector: the voxel leaf " + std::to_string(o.voxel_leaf_mm) +
                                " mm is too small for the cluster tolerance " + std::to_string(tolerance) +
                                " mm (it must exceed 1/" + std::to_string(kMaxReach) + " of it)");
  }
  return r;
}

// The same two steps without PCL, as connected components on the voxel lattice (octcal's
// default, ~50× faster, same clusters):
// - voxel grid: cell = ⌊p / leaf⌋ per axis (computed in float, as PCL does), the centroid and
//   the vote (any voted pixel) of each occupied cell, cells in PCL's order (x fastest);
// - Euclidean clusters: two cells connect when their centroids are within the tolerance t.
//   Centroids of cells d cells apart are at least (d − 1)·leaf apart, so only cells within
//   r = ⌊t / leaf⌋ + 1 of each other need testing: a dense lattice of cell ids makes every test
//   one array read, and a union–find joins them. Clusters smaller than min_cluster_points are
//   dropped; the rest are ordered by size, largest first (as PCL orders them).
void ClusterPixelsGrid(const Volume& volume, const NeedleDetectorOptions& o, Segmentation* seg, DetectionTimings* t) {
  const VolumeGeometry& g = volume.geometry();
  NeighbourReach(o, g);  // before anything is allocated
  const auto t0 = Clock::now();
  const float inverse_leaf = 1.0f / static_cast<float>(o.voxel_leaf_mm);
  auto cell_of = [&](int i, int j, int k) {
    return Eigen::Vector3i(static_cast<int>(std::floor(static_cast<float>(i * g.dx_mm) * inverse_leaf)),
                           static_cast<int>(std::floor(static_cast<float>(j * g.dy_mm) * inverse_leaf)),
                           static_cast<int>(std::floor(static_cast<float>(k * g.dz_mm) * inverse_leaf)));
  };
  Eigen::Vector3i lo = Eigen::Vector3i::Constant(std::numeric_limits<int>::max()), hi = -lo;
  for (const ForegroundPixel& p : seg->pixels) {
    const Eigen::Vector3i c = cell_of(p.i, p.j, p.k);
    lo = lo.cwiseMin(c);
    hi = hi.cwiseMax(c);
  }
  const Eigen::Vector3i size = hi - lo + Eigen::Vector3i::Ones();
  // The dense lattice spans the foreground's box at the leaf; 4-byte ids index it.
  const std::size_t lattice_cells =
      static_cast<std::size_t>(size.x()) * static_cast<std::size_t>(size.y()) * static_cast<std::size_t>(size.z());
  RequireLatticeFits(lattice_cells, o.voxel_leaf_mm);
  auto linear = [&](const Eigen::Vector3i& c) {
    return static_cast<std::uint32_t>((static_cast<std::size_t>(c.z() - lo.z()) * static_cast<std::size_t>(size.y()) +
                                       static_cast<std::size_t>(c.y() - lo.y())) *
                                          static_cast<std::size_t>(size.x()) +
                                      static_cast<std::size_t>(c.x() - lo.x()));
  };
  // Occupied cells in lattice order (x fastest).
  std::vector<std::uint32_t> pixel_cell(seg->pixels.size());
  std::vector<std::int32_t> lattice(lattice_cells, -1);
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    const ForegroundPixel& p = seg->pixels[n];
    pixel_cell[n] = linear(cell_of(p.i, p.j, p.k));
    lattice[pixel_cell[n]] = 0;
  }
  std::int32_t cells = 0;
  for (std::int32_t& id : lattice) {
    if (id == 0) id = cells++;
  }
  std::vector<Eigen::Vector4d> sums(static_cast<std::size_t>(cells), Eigen::Vector4d::Zero());  // x, y, z, n
  std::vector<bool> voted(static_cast<std::size_t>(cells), false);
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    const ForegroundPixel& p = seg->pixels[n];
    const auto c = static_cast<std::size_t>(lattice[pixel_cell[n]]);
    sums[c] += Eigen::Vector4d(p.i * g.dx_mm, p.j * g.dy_mm, p.k * g.dz_mm, 1.0);
    voted[c] = voted[c] || p.voted;
  }
  seg->grid.resize(static_cast<std::size_t>(cells));
  std::vector<Eigen::Vector3i> cell_coord(static_cast<std::size_t>(cells));
  for (std::size_t idx = 0; idx < lattice.size(); ++idx) {
    if (lattice[idx] < 0) continue;
    const auto c = static_cast<std::size_t>(lattice[idx]);
    const auto sx = static_cast<std::size_t>(size.x()), sy = static_cast<std::size_t>(size.y());
    cell_coord[c] = Eigen::Vector3i(static_cast<int>(idx % sx), static_cast<int>((idx / sx) % sy),
                                    static_cast<int>(idx / (sx * sy)));
    GridPoint& q = seg->grid[c];
    const Eigen::Vector3d centroid = sums[c].head<3>() / sums[c].w();
    q.x = static_cast<float>(centroid.x());
    q.y = static_cast<float>(centroid.y());
    q.z = static_cast<float>(centroid.z());
    q.voted = voted[c];
  }
  const auto t1 = Clock::now();

  const double tolerance = ClusterTolerance(o, g);
  const float tolerance_sq = static_cast<float>(tolerance * tolerance);
  const int r = NeighbourReach(o, g);
  std::vector<std::int32_t> parent(static_cast<std::size_t>(cells));
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](std::int32_t a) {
    while (parent[static_cast<std::size_t>(a)] != a) {
      parent[static_cast<std::size_t>(a)] = parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(a)])];
      a = parent[static_cast<std::size_t>(a)];
    }
    return a;
  };
  for (std::int32_t a = 0; a < cells; ++a) {
    const Eigen::Vector3i& ca = cell_coord[static_cast<std::size_t>(a)];
    const GridPoint& pa = seg->grid[static_cast<std::size_t>(a)];
    // The forward half of the (2r+1)³ neighbourhood: every pair is tested once.
    for (int dz = 0; dz <= r; ++dz) {
      if (ca.z() + dz >= size.z()) break;
      for (int dy = (dz == 0 ? 0 : -r); dy <= r; ++dy) {
        const int y = ca.y() + dy;
        if (y < 0 || y >= size.y()) continue;
        for (int dx = (dz == 0 && dy == 0 ? 1 : -r); dx <= r; ++dx) {
          const int x = ca.x() + dx;
          if (x < 0 || x >= size.x()) continue;
          const std::int32_t b = lattice[(static_cast<std::size_t>(ca.z() + dz) * static_cast<std::size_t>(size.y()) +
                                          static_cast<std::size_t>(y)) *
                                             static_cast<std::size_t>(size.x()) +
                                         static_cast<std::size_t>(x)];
          if (b < 0) continue;
          const GridPoint& pb = seg->grid[static_cast<std::size_t>(b)];
          const float ex = pa.x - pb.x, ey = pa.y - pb.y, ez = pa.z - pb.z;
          if (ex * ex + ey * ey + ez * ez > tolerance_sq) continue;
          const std::int32_t ra = find(a), rb = find(b);
          if (ra != rb) parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
        }
      }
    }
  }
  // Components → clusters (size ≥ min_cluster_points), largest first; ties by first cell.
  std::vector<std::int32_t> component_size(static_cast<std::size_t>(cells), 0);
  for (std::int32_t a = 0; a < cells; ++a) ++component_size[static_cast<std::size_t>(find(a))];
  std::vector<std::int32_t> roots;
  for (std::int32_t a = 0; a < cells; ++a) {
    if (find(a) == a && component_size[static_cast<std::size_t>(a)] >= o.min_cluster_points) roots.push_back(a);
  }
  std::stable_sort(roots.begin(), roots.end(), [&](std::int32_t x, std::int32_t y) {
    return component_size[static_cast<std::size_t>(x)] > component_size[static_cast<std::size_t>(y)];
  });
  std::vector<int> cluster_of_root(static_cast<std::size_t>(cells), -1);
  for (std::size_t c = 0; c < roots.size(); ++c)
    cluster_of_root[static_cast<std::size_t>(roots[c])] = static_cast<int>(c);
  seg->grid_cluster.assign(static_cast<std::size_t>(cells), -1);
  seg->cluster_votes.assign(roots.size(), 0);
  seg->cluster_points.assign(roots.size(), 0);
  for (std::int32_t a = 0; a < cells; ++a) {
    const int c = cluster_of_root[static_cast<std::size_t>(find(a))];
    seg->grid_cluster[static_cast<std::size_t>(a)] = c;
    if (c < 0) continue;
    ++seg->cluster_points[static_cast<std::size_t>(c)];
    if (voted[static_cast<std::size_t>(a)]) ++seg->cluster_votes[static_cast<std::size_t>(c)];
  }
  seg->pixel_cluster.resize(seg->pixels.size());
  for (std::size_t n = 0; n < seg->pixels.size(); ++n) {
    seg->pixel_cluster[n] = seg->grid_cluster[static_cast<std::size_t>(lattice[pixel_cell[n]])];
  }
  t->cloud_voxel_grid_s += Seconds(t0, t1);
  t->clustering_s += Seconds(t1, Clock::now());
}

}  // namespace octcal::detection
