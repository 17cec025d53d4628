#include "common/simulation/oct_renderer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "common/parallel/parallel_for.h"
#include "common/simulation/random.h"

namespace octcal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

double FromDb(double db) { return std::pow(10.0, db / 10.0); }

// Retinal layers under the inner limiting membrane: start depth (mm), backscatter relative to
// the nerve fibre layer (dB), attenuation coefficient (1/mm). Values after typical SD-OCT
// B-scans of the macula; ex-vivo pig retina is similar in order and contrast.
struct Layer {
  double start_mm, relative_db, attenuation_per_mm;
};
constexpr std::array<Layer, 9> kRetinaLayers{{
    {0.000, 0.0, 2.0},     // nerve fibre layer
    {0.040, -6.0, 2.0},    // ganglion cell + inner plexiform layers
    {0.110, -14.0, 2.0},   // inner nuclear layer
    {0.140, -8.0, 2.0},    // outer plexiform layer
    {0.165, -16.0, 2.0},   // outer nuclear layer
    {0.230, -2.0, 3.0},    // photoreceptor inner/outer segments
    {0.245, 1.0, 6.0},     // retinal pigment epithelium
    {0.275, -6.0, 8.0},    // choroid
    {0.500, -10.0, 12.0},  // sclera
}};

// A ray–object hit: distance along the beam and the reflectance (linear) at the hit.
struct Hit {
  double t = kInf;
  double reflectance = 0.0;
};

// A needle's geometry in O: the tube (outer radius, lumen radius) about the axis through
// `axis_point`, cut by the bevel half-space (p − tip)·bevel_normal ≤ 0.
struct NeedleGeometry {
  Eigen::Vector3d axis, tip, bevel_normal;
  Eigen::Vector3d axis_point;  // on the axis, level with the sharp point
  double radius = 0.0;
  double inner_radius = 0.0;       // 0: solid
  double reflectance_scale = 1.0;  // the secondary line's relative reflectance
};

// Appends the needle's geometry to `metal` and its secondary line, if any, to `lines`.
void MakeNeedleGeometry(const NeedleModel& n, std::vector<NeedleGeometry>* metal, std::vector<NeedleGeometry>* lines) {
  NeedleGeometry g;
  g.axis = n.axis_O.normalized();
  g.tip = n.p_Tip_O;
  g.radius = 0.5 * n.diameter_mm;
  g.inner_radius = 0.5 * n.inner_diameter_mm;
  // u: unit normal to the axis towards the bevel face; "up" (−z) rolled about the axis.
  Eigen::Vector3d up = -Eigen::Vector3d::UnitZ();
  up -= up.dot(g.axis) * g.axis;
  if (up.norm() < 1e-9) up = Eigen::Vector3d::UnitX() - g.axis.x() * g.axis;
  up.normalize();
  const double roll = n.bevel_roll_deg * kPi / 180.0;
  const Eigen::Vector3d side = g.axis.cross(up);
  const Eigen::Vector3d u = std::cos(roll) * up + std::sin(roll) * side;
  // The bevel plane passes through the sharp point (on the surface opposite the face) and
  // makes angle β with the axis; the needle is where (p − T)·n_b ≤ 0, n_b = cos β u + sin β a.
  const double beta = n.bevel_angle_deg * kPi / 180.0;
  g.bevel_normal = std::cos(beta) * u + std::sin(beta) * g.axis;
  // The sharp point lies on the surface opposite the face, r from the axis.
  g.axis_point = g.tip + g.radius * u;
  metal->push_back(g);
  if (n.secondary_line) {
    // down = −up, and axis × down = −side.
    const Eigen::Vector3d shift = -n.secondary_line->down_mm * up - n.secondary_line->side_mm * side;
    NeedleGeometry line = g;
    line.tip += shift;
    line.axis_point += shift;
    line.inner_radius = 0.0;
    line.reflectance_scale = FromDb(n.secondary_line->reflectance_db);
    lines->push_back(line);
  }
}

bool IntersectCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& point_on_axis,
                       const Eigen::Vector3d& axis, double radius, double* t0, double* t1) {
  const Eigen::Vector3d w = o - point_on_axis;
  const Eigen::Vector3d d_perp = d - d.dot(axis) * axis;
  const Eigen::Vector3d w_perp = w - w.dot(axis) * axis;
  const double a = d_perp.squaredNorm();
  const double b = 2.0 * w_perp.dot(d_perp);
  const double c = w_perp.squaredNorm() - radius * radius;
  if (a < 1e-18) return false;
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return false;
  const double s = std::sqrt(disc);
  *t0 = (-b - s) / (2.0 * a);
  *t1 = (-b + s) / (2.0 * a);
  return true;
}

// First entry t > 0 of the ray o + t·d into the needle's metal and the surface normal there
// (facing the ray). Along the ray the metal is
//     ([a0, a1] \ (b0, b1)) ∩ H
// with [a0, a1] inside the outer cylinder, (b0, b1) inside the lumen and H the bevel's
// half-space; the entry is the start of the first non-empty piece: the outer surface at a0,
// the lumen's far wall at b1 (seen through the bevel's opening), or the bevel face.
bool EnterNeedle(const NeedleGeometry& g, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* t,
                 Eigen::Vector3d* normal) {
  double a0, a1;
  if (!IntersectCylinder(o, d, g.axis_point, g.axis, g.radius, &a0, &a1)) return false;
  double h0 = -kInf, h1 = kInf;
  const double dn = d.dot(g.bevel_normal);
  const double on = (o - g.tip).dot(g.bevel_normal);
  if (std::abs(dn) < 1e-15) {
    if (on > 0.0) return false;
  } else if (dn > 0.0) {
    h1 = -on / dn;
  } else {
    h0 = -on / dn;
  }
  double piece_start[2] = {a0, a1}, piece_end[2] = {a1, a1};
  bool inner_wall[2] = {false, false};
  int pieces = 1;
  double b0, b1;
  if (g.inner_radius > 0.0 && IntersectCylinder(o, d, g.axis_point, g.axis, g.inner_radius, &b0, &b1)) {
    piece_end[0] = b0;
    piece_start[1] = b1;
    inner_wall[1] = true;
    pieces = 2;
  }
  for (int p = 0; p < pieces; ++p) {
    const double lo = std::max(piece_start[p], h0), hi = std::min(piece_end[p], h1);
    if (!(lo < hi) || !(lo > 0.0)) continue;
    *t = lo;
    if (h0 > piece_start[p]) {
      *normal = g.bevel_normal;
    } else {
      const Eigen::Vector3d r = o + lo * d - g.axis_point;
      const Eigen::Vector3d radial = (r - r.dot(g.axis) * g.axis).normalized();
      *normal = inner_wall[p] ? -radial : radial;
    }
    return true;
  }
  return false;
}

class Renderer {
 public:
  Renderer(const Scene& scene, const VolumeGeometry& geometry, const FanModel& distortion, const OctRealism& realism,
           std::uint64_t seed)
      : scene_(scene), g_(geometry), fan_(distortion), r_(realism), seed_(seed) {
    psf_sigma_mm_ = realism.axial_resolution_fwhm_mm / 2.3548200450309493;
    grey_per_db_ = (255.0 - realism.noise_floor_grey) / realism.dynamic_range_db;
    metal_spec_ = FromDb(realism.metal_specular_db);
    metal_diff_ = FromDb(realism.metal_diffuse_db);
    glass_ = FromDb(realism.glass_surface_db);
    tissue_ = FromDb(realism.tissue_db);
    saturation_ = realism.saturation_db ? FromDb(*realism.saturation_db) : 0.0;
    for (const NeedleModel& model : scene.needles) MakeNeedleGeometry(model, &needles_, &lines_);
    // Sub-rays of the Gaussian beam: a 5 × 5 grid at ±2σ, weights ∝ exp(−ρ²/2σ²).
    const double sigma = 0.5 * realism.beam_waist_mm;
    double total = 0.0;
    for (int a = -2; a <= 2; ++a) {
      for (int b = -2; b <= 2; ++b) {
        const double w = std::exp(-0.5 * (a * a + b * b) * 0.64);  // grid step 0.8σ
        sub_rays_.push_back({0.8 * sigma * a, 0.8 * sigma * b, w});
        total += w;
      }
    }
    for (SubRay& s : sub_rays_) s.weight /= total;
    beam_margin_mm_ = 3.0 * sigma;
    // Grey level of a pure noise-floor sample for each exponential draw.
    floor_grey_.resize(RandomTables::kSize);
    for (std::size_t n = 0; n < floor_grey_.size(); ++n) {
      const double e = realism.speckle ? RandomTables::Get().exponential[n] : 1.0;
      floor_grey_[n] = static_cast<float>(Grey(e));
    }
  }

  Volume Render() {
    Volume volume(VoxelType::kUint8, g_);
    ParallelFor(g_.ny, r_.threads, [&](int j) {
      std::vector<float> specular(static_cast<std::size_t>(g_.nz));
      std::vector<float> tissue(static_cast<std::size_t>(g_.nz));
      for (int i = 0; i < g_.nx; ++i) {
        RenderAScan(i, j, specular.data(), tissue.data(), volume.bytes() + volume.Offset(i, j, 0));
      }
    });
    return volume;
  }

 private:
  struct SubRay {
    double du, dv, weight;
  };

  double Grey(double intensity) const { return r_.noise_floor_grey + grey_per_db_ * 10.0 * std::log10(intensity); }

  // Adds R · (bin-averaged, peak-normalised Gaussian PSF centred at t) to the profile.
  void AddSurface(float* profile, double t, double reflectance) const {
    if (!(t > 0.0) || reflectance <= 0.0) return;
    const double dz = g_.dz_mm;
    const double reach = 4.0 * psf_sigma_mm_ + dz;
    const int k0 = std::max(0, static_cast<int>(std::floor((t - reach) / dz)));
    const int k1 = std::min(g_.nz - 1, static_cast<int>(std::ceil((t + reach) / dz)));
    const double inv = 1.0 / (std::sqrt(2.0) * psf_sigma_mm_);
    const double norm = psf_sigma_mm_ * std::sqrt(2.0 * kPi) / dz;
    for (int k = k0; k <= k1; ++k) {
      const double a = ((k - 0.5) * dz - t) * inv;
      const double b = ((k + 0.5) * dz - t) * inv;
      // Bin average of the peak-normalised PSF: never above 1, the point value for fine bins.
      const double bin = std::min(1.0, norm * 0.5 * (std::erf(b) - std::erf(a)));
      profile[k] += static_cast<float>(reflectance * bin);
    }
  }

  // The nearest metal the ray meets (needles, ball), or with `lines` the nearest secondary
  // line. With margin > 0 only "is it near?": a hit on the cylinders and sphere padded by margin.
  Hit MetalHit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double margin, bool lines = false) const {
    Hit best;
    for (const NeedleGeometry& needle : lines ? lines_ : needles_) {
      if (margin > 0.0) {
        double t0, t1;
        if (IntersectCylinder(o, d, needle.axis_point, needle.axis, needle.radius + margin, &t0, &t1)) {
          best.t = std::min(best.t, std::max(t0, 0.0));
        }
        continue;
      }
      double t;
      Eigen::Vector3d normal;
      if (EnterNeedle(needle, o, d, &t, &normal) && t < best.t) {
        best.t = t;
        best.reflectance = needle.reflectance_scale * MetalReflectance(normal, d);
      }
    }
    if (scene_.ball && !lines) {
      const Eigen::Vector3d w = o - scene_.ball->p_Centre_O;
      const double radius = scene_.ball->radius_mm + margin;
      const double b = w.dot(d);
      const double c = w.squaredNorm() - radius * radius;
      const double disc = b * b - c;
      if (disc >= 0.0) {
        const double t = -b - std::sqrt(disc);
        if (t > 0.0 && t < best.t) {
          best.t = t;
          best.reflectance = margin > 0.0 ? 0.0 : MetalReflectance((w + t * d).normalized(), d);
        }
      }
    }
    return best;
  }

  double MetalReflectance(const Eigen::Vector3d& normal, const Eigen::Vector3d& d) const {
    const double c = std::max(0.0, -normal.dot(d));
    return metal_spec_ * std::pow(c, r_.metal_specular_exponent) + metal_diff_ * c;
  }

  void RenderAScan(int i, int j, float* specular, float* tissue, std::uint8_t* out) const {
    const int nz = g_.nz;
    std::fill(specular, specular + nz, 0.0f);
    std::fill(tissue, tissue + nz, 0.0f);
    const double x = i * g_.dx_mm, y = j * g_.dy_mm;
    const Eigen::Vector3d o = fan_.Correct(Eigen::Vector3d(x, y, 0.0));
    const Eigen::Vector3d d = fan_.BeamDirection(x, y);

    // Metal: trace the beam as sub-rays only where it passes near metal.
    std::array<std::pair<double, double>, 25> blocked{};  // (depth, weight)
    std::size_t n_blocked = 0;
    const bool near_metal = (!scene_.needles.empty() || scene_.ball) && MetalHit(o, d, beam_margin_mm_).t < kInf;
    const bool near_line = !lines_.empty() && MetalHit(o, d, beam_margin_mm_, true).t < kInf;
    if (near_metal || near_line) {
      Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - d.x() * d;
      e1.normalize();
      const Eigen::Vector3d e2 = d.cross(e1);
      for (const SubRay& s : sub_rays_) {
        const Eigen::Vector3d o_s = o + s.du * e1 + s.dv * e2;
        const Hit h = near_metal ? MetalHit(o_s, d, 0.0) : Hit{};
        if (h.t < kInf) {
          AddSurface(specular, h.t, s.weight * h.reflectance);
          blocked[n_blocked++] = {h.t, s.weight};
        }
        if (near_line) {
          const Hit line = MetalHit(o_s, d, 0.0, true);
          if (line.t < h.t) AddSurface(specular, line.t, s.weight * line.reflectance);
        }
      }
      std::sort(blocked.begin(), blocked.begin() + static_cast<long>(n_blocked));
    }
    // Fraction of the beam still unblocked at depth t.
    auto visible_at = [&](double t, std::size_t* cursor, double* stopped) {
      while (*cursor < n_blocked && blocked[*cursor].first <= t) *stopped += blocked[(*cursor)++].second;
      return 1.0 - *stopped;
    };

    if (scene_.slide) {
      const SlideModel& s = *scene_.slide;
      const double dn = d.dot(s.normal_O);
      if (dn > 1e-6) {
        const double t_top = (s.p_Point_O - o).dot(s.normal_O) / dn;
        const double tilt_factor = std::pow(dn, 200.0);  // a polished surface: narrow lobe
        std::size_t cursor = 0;
        double stopped = 0.0;
        const double v_top = visible_at(t_top, &cursor, &stopped);
        AddSurface(specular, t_top, glass_ * tilt_factor * v_top);
        const double t_bottom = t_top + s.refractive_index * s.thickness_mm / dn;
        AddSurface(specular, t_bottom, 0.8 * glass_ * tilt_factor * v_top);
      }
    }

    // Vitreous haze: uniform speckled backscatter down to the retina (attenuation negligible).
    auto haze_above = [&](double t_end) {
      std::size_t cursor = 0;
      double stopped = 0.0;
      const double level = tissue_ * FromDb(*scene_.vitreous_haze_db);
      for (int k = 0; k < nz && k * g_.dz_mm < t_end; ++k) {
        tissue[k] += static_cast<float>(level * visible_at(k * g_.dz_mm, &cursor, &stopped));
      }
    };

    // Floaters in the vitreous: speckled clouds that attenuate what lies below them.
    double floater_transmission = 1.0;  // exp(−2 Σ μ_f L_f) of the floaters the beam crosses
    for (const FloaterModel& f : scene_.floaters) {
      // The ellipsoid |(p − c) ⊘ radii| ≤ 1 in the scaled space: |w + t·e| = 1.
      const Eigen::Vector3d w = (o - f.p_Centre_O).cwiseQuotient(f.radii_mm);
      const Eigen::Vector3d e = d.cwiseQuotient(f.radii_mm);
      const double qa = e.squaredNorm(), qb = w.dot(e), qc = w.squaredNorm() - 1.0;
      const double disc = qb * qb - qa * qc;
      if (disc <= 0.0) continue;
      const double t0 = std::max(0.0, (-qb - std::sqrt(disc)) / qa), t1 = (-qb + std::sqrt(disc)) / qa;
      if (!(t1 > t0)) continue;
      std::size_t cursor = 0;
      double stopped = 0.0;
      const double level = tissue_ * FromDb(f.relative_db) * floater_transmission;
      for (int k = std::max(0, static_cast<int>(std::ceil(t0 / g_.dz_mm))); k < nz && k * g_.dz_mm <= t1; ++k) {
        const double t = k * g_.dz_mm;
        tissue[k] += static_cast<float>(level * std::exp(-2.0 * f.attenuation_per_mm * (t - t0)) *
                                        visible_at(t, &cursor, &stopped));
      }
      floater_transmission *= std::exp(-2.0 * f.attenuation_per_mm * (t1 - t0));
    }

    if (scene_.retina) {
      const RetinaModel& rm = *scene_.retina;
      const Eigen::Vector3d centre = rm.p_Apex_O - rm.eye_radius_mm * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d w = o - centre;
      const double b = w.dot(d);
      const double c = w.squaredNorm() - rm.eye_radius_mm * rm.eye_radius_mm;
      const double disc = b * b - c;
      if (disc >= 0.0) {
        const double t_surface = -b + std::sqrt(disc);  // leaving the eye's interior
        const Eigen::Vector3d n = (w + t_surface * d).normalized();
        const double cos_incidence = std::max(0.2, n.dot(d));
        const int k_start = std::max(0, static_cast<int>(std::ceil(t_surface / g_.dz_mm)));
        if (scene_.vitreous_haze_db) haze_above(t_surface);
        // Vessels: the depth interval under the surface that each one occupies in this A-scan.
        const Eigen::Vector3d p_surface = o + t_surface * d;
        std::array<std::pair<double, double>, 8> vessel_span{};  // (top, bottom) depth below the surface
        std::array<const VesselModel*, 8> vessel{};
        std::size_t n_vessels = 0;
        for (const VesselModel& v : scene_.vessels) {
          const double angle = v.direction_deg * kPi / 180.0;
          const Eigen::Vector2d across(-std::sin(angle), std::cos(angle));
          const double lateral = across.dot(p_surface.head<2>() - v.p_Point_O);
          if (std::abs(lateral) >= v.radius_mm || n_vessels == vessel.size()) continue;
          const double half = std::sqrt(v.radius_mm * v.radius_mm - lateral * lateral);
          vessel_span[n_vessels] = {v.depth_mm - half, v.depth_mm + half};
          vessel[n_vessels++] = &v;
        }
        std::size_t cursor = 0;
        double stopped = 0.0;
        std::size_t layer = 0;
        double optical_depth = 0.0;  // ∫ μ_t along the beam inside tissue
        double previous_depth = 0.0;
        for (int k = k_start; k < nz; ++k) {
          const double t = k * g_.dz_mm;
          const double depth = (t - t_surface) * cos_incidence;
          while (layer + 1 < kRetinaLayers.size() && depth >= kRetinaLayers[layer + 1].start_mm) {
            ++layer;
          }
          double mu = kRetinaLayers[layer].attenuation_per_mm;
          double relative_db = kRetinaLayers[layer].relative_db;
          for (std::size_t m = 0; m < n_vessels; ++m) {
            if (depth >= vessel_span[m].first && depth <= vessel_span[m].second) {
              mu = vessel[m]->attenuation_per_mm;
              relative_db = vessel[m]->relative_db;
            }
          }
          optical_depth += mu * (depth - previous_depth) / cos_incidence;
          previous_depth = depth;
          const double attenuation = std::exp(-2.0 * optical_depth);
          if (attenuation < 1e-4) break;
          const double v = visible_at(t, &cursor, &stopped);
          tissue[k] += static_cast<float>(tissue_ * FromDb(relative_db) * attenuation * v * floater_transmission);
        }
      }
    } else if (scene_.vitreous_haze_db) {
      haze_above(kInf);
    }

    if (saturation_ > 0.0) Bloom(specular);
    for (const OctRealism::FixedReflection& f : r_.fixed_reflections) AddSurface(specular, f.depth_mm, FromDb(f.db));

    // Speckle, noise floor, log compression; the test noise is added afterwards.
    SplitMix64 rng(MixSeed(
        seed_, static_cast<std::uint64_t>(j) * static_cast<std::uint64_t>(g_.nx) + static_cast<std::uint64_t>(i)));
    const RandomTables& tables = RandomTables::Get();
    for (int k = 0; k < nz; ++k) {
      const std::uint64_t bits = rng.Next();
      double grey;
      if (specular[k] == 0.0f && tissue[k] == 0.0f) {
        grey = floor_grey_[bits & RandomTables::kMask];
      } else {
        const double e_floor = r_.speckle ? tables.exponential[bits & RandomTables::kMask] : 1.0;
        const double e_speckle = r_.speckle ? tables.exponential[(bits >> 16) & RandomTables::kMask] : 1.0;
        grey = Grey(specular[k] + tissue[k] * e_speckle + e_floor);
      }
      if (r_.zero_below_grey > 0.0) {
        // The scanner writes its grey levels with the background zeroed; the test noise comes after.
        grey = std::clamp(std::round(grey), 0.0, 255.0);
        if (grey < r_.zero_below_grey) grey = 0.0;
      }
      if (r_.added_noise_sigma > 0.0) {
        grey += r_.added_noise_sigma * tables.gaussian[(bits >> 32) & RandomTables::kMask];
      }
      out[k] = static_cast<std::uint8_t>(std::clamp(std::lround(grey), 0L, 255L));
    }
  }

  // Saturation: an A-scan whose strongest specular echo P (at z_P) exceeds the detector's
  // saturation level I_sat clips its interferogram; the clipped power spreads along the A-scan,
  // thickening the echo and streaking the rest (oct_renderer.h):
  //     I_bloom(z) = (P − I_sat) · (η_n · exp(−|z − z_P| / ℓ_n) + η_s · exp(−|z − z_P| / ℓ_s)).
  void Bloom(float* specular) const {
    const int nz = g_.nz;
    const float* peak = std::max_element(specular, specular + nz);
    const double excess = *peak - saturation_;
    if (!(excess > 0.0)) return;
    const double k_peak = static_cast<double>(peak - specular);
    const double near = r_.blooming_fraction * excess, streak = r_.streak_fraction * excess;
    const double near_decay = g_.dz_mm / r_.blooming_length_mm, streak_decay = g_.dz_mm / r_.streak_length_mm;
    for (int k = 0; k < nz; ++k) {
      const double distance = std::abs(k - k_peak);
      specular[k] +=
          static_cast<float>(near * std::exp(-distance * near_decay) + streak * std::exp(-distance * streak_decay));
    }
  }

  const Scene& scene_;
  const VolumeGeometry g_;
  const FanModel fan_;
  const OctRealism r_;
  const std::uint64_t seed_;
  double psf_sigma_mm_ = 0.0, grey_per_db_ = 0.0;
  double metal_spec_ = 0.0, metal_diff_ = 0.0, glass_ = 0.0, tissue_ = 0.0;
  double saturation_ = 0.0;  // linear I_sat; 0 = no saturation modelled
  std::vector<NeedleGeometry> needles_;
  std::vector<NeedleGeometry> lines_;  // secondary lines: reflect, do not block
  std::vector<SubRay> sub_rays_;
  double beam_margin_mm_ = 0.0;
  std::vector<float> floor_grey_;
};

}  // namespace

bool NeedleModel::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!p_Tip_O.allFinite() || !axis_O.allFinite() || axis_O.norm() < 1e-9) {
    why << "needle tip and axis must be finite and the axis non-zero";
  } else if (!(diameter_mm > 0.0 && diameter_mm < 5.0)) {
    why << "needle diameter " << diameter_mm << " mm is outside (0, 5)";
  } else if (!(bevel_angle_deg > 5.0 && bevel_angle_deg <= 90.0)) {
    why << "bevel angle " << bevel_angle_deg << "° is outside (5, 90]";
  } else if (!(inner_diameter_mm >= 0.0 && inner_diameter_mm < diameter_mm)) {
    why << "lumen diameter " << inner_diameter_mm << " mm is outside [0, " << diameter_mm << ")";
  } else if (!std::isfinite(bevel_roll_deg)) {
    why << "bevel roll must be finite";
  } else if (secondary_line && (!std::isfinite(secondary_line->down_mm) || !std::isfinite(secondary_line->side_mm) ||
                                !std::isfinite(secondary_line->reflectance_db))) {
    why << "secondary line offsets and level must be finite";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

bool OctRealism::IsValid(std::string* error) const {
  std::ostringstream why;
  if (!(axial_resolution_fwhm_mm > 0.0 && axial_resolution_fwhm_mm < 0.1)) {
    why << "axial_resolution_fwhm_mm = " << axial_resolution_fwhm_mm << " is outside (0, 0.1)";
  } else if (!(beam_waist_mm > 0.0 && beam_waist_mm < 0.2)) {
    why << "beam_waist_mm = " << beam_waist_mm << " is outside (0, 0.2)";
  } else if (!(noise_floor_grey > -1000.0 && noise_floor_grey < 200.0)) {
    why << "noise_floor_grey = " << noise_floor_grey << " is outside (−1000, 200)";
  } else if (!(dynamic_range_db > 1.0 && dynamic_range_db < 200.0)) {
    why << "dynamic_range_db = " << dynamic_range_db << " is outside (1, 200)";
  } else if (!(added_noise_sigma >= 0.0 && added_noise_sigma <= 255.0)) {
    why << "added_noise_sigma = " << added_noise_sigma << " is outside [0, 255]";
  } else if (!(metal_specular_exponent >= 1.0) || !std::isfinite(metal_specular_db) ||
             !std::isfinite(metal_diffuse_db) || !std::isfinite(glass_surface_db) || !std::isfinite(tissue_db)) {
    why << "reflectivities must be finite and the specular exponent ≥ 1";
  } else if (saturation_db && !std::isfinite(*saturation_db)) {
    why << "saturation_db must be finite";
  } else if (!(blooming_fraction >= 0.0 && blooming_fraction <= 1.0)) {
    why << "blooming_fraction = " << blooming_fraction << " is outside [0, 1]";
  } else if (!(blooming_length_mm > 0.0 && blooming_length_mm < 100.0)) {
    why << "blooming_length_mm = " << blooming_length_mm << " is outside (0, 100)";
  } else if (!(streak_fraction >= 0.0 && streak_fraction <= 1.0)) {
    why << "streak_fraction = " << streak_fraction << " is outside [0, 1]";
  } else if (!(streak_length_mm > 0.0 && streak_length_mm < 100.0)) {
    why << "streak_length_mm = " << streak_length_mm << " is outside (0, 100)";
  } else if (!(zero_below_grey >= 0.0 && zero_below_grey <= 255.0)) {
    why << "zero_below_grey = " << zero_below_grey << " is outside [0, 255]";
  } else if (std::any_of(fixed_reflections.begin(), fixed_reflections.end(),
                         [](const FixedReflection& f) { return !std::isfinite(f.depth_mm) || !std::isfinite(f.db); })) {
    why << "fixed reflections must have finite depths and levels";
  } else if (threads < 1 || threads > 256) {
    why << "threads = " << threads << " is outside [1, 256]";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

Volume RenderOctVolume(const Scene& scene, const VolumeGeometry& geometry, const FanModel& distortion,
                       const OctRealism& realism, std::uint64_t seed) {
  std::string error;
  if (!geometry.IsValid(&error)) throw std::invalid_argument("volume geometry: " + error);
  if (!distortion.IsValid(&error)) throw std::invalid_argument("distortion: " + error);
  if (!realism.IsValid(&error)) throw std::invalid_argument("OCT realism: " + error);
  for (const NeedleModel& n : scene.needles) {
    if (!n.IsValid(&error)) throw std::invalid_argument(error);
  }
  for (const VesselModel& v : scene.vessels) {
    if (!(v.radius_mm > 0.0 && v.radius_mm < 1.0) || !std::isfinite(v.depth_mm) || !(v.attenuation_per_mm >= 0.0) ||
        !v.p_Point_O.allFinite() || !std::isfinite(v.direction_deg) || !std::isfinite(v.relative_db)) {
      throw std::invalid_argument("vessel: radius must be in (0, 1) mm, every field finite and μ_t ≥ 0");
    }
  }
  for (const FloaterModel& f : scene.floaters) {
    if (!(f.radii_mm.minCoeff() > 0.0) || !f.radii_mm.allFinite() || !f.p_Centre_O.allFinite() ||
        !(f.attenuation_per_mm >= 0.0) || !std::isfinite(f.relative_db)) {
      throw std::invalid_argument("floater: half-axes must be positive, every field finite and μ_t ≥ 0");
    }
  }
  if (scene.vitreous_haze_db && !std::isfinite(*scene.vitreous_haze_db)) {
    throw std::invalid_argument("vitreous haze must be finite");
  }
  return Renderer(scene, geometry, distortion, realism, seed).Render();
}

void AddGaussianNoise(Volume* volume, double sigma, std::uint64_t seed) {
  if (!(sigma >= 0.0)) throw std::invalid_argument("noise sigma must be ≥ 0");
  std::uint8_t* v = volume->data<std::uint8_t>();
  const RandomTables& tables = RandomTables::Get();
  SplitMix64 rng(seed);
  for (std::size_t n = 0; n < volume->voxel_count(); ++n) {
    const double g = v[n] + sigma * tables.gaussian[rng.Next() & RandomTables::kMask];
    v[n] = static_cast<std::uint8_t>(std::clamp(std::lround(g), 0L, 255L));
  }
}

}  // namespace octcal
