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

// Entry of the ray o + t·d into a needle (infinite cylinder ∩ bevel half-space), t > 0.
struct NeedleGeometry {
  Eigen::Vector3d axis, tip, bevel_normal;
  Eigen::Vector3d axis_point;  // on the axis, level with the sharp point
  double radius = 0.0;
};

NeedleGeometry MakeNeedleGeometry(const NeedleModel& n) {
  NeedleGeometry g;
  g.axis = n.axis_O.normalized();
  g.tip = n.p_Tip_O;
  g.radius = 0.5 * n.diameter_mm;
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
  return g;
}

bool IntersectCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                       const Eigen::Vector3d& point_on_axis, const Eigen::Vector3d& axis,
                       double radius, double* t0, double* t1) {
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

class Renderer {
 public:
  Renderer(const Scene& scene, const VolumeGeometry& geometry, const FanModel& distortion,
           const OctRealism& realism, std::uint64_t seed)
      : scene_(scene), g_(geometry), fan_(distortion), r_(realism), seed_(seed) {
    psf_sigma_mm_ = realism.axial_resolution_fwhm_mm / 2.3548200450309493;
    grey_per_db_ = (255.0 - realism.noise_floor_grey) / realism.dynamic_range_db;
    metal_spec_ = FromDb(realism.metal_specular_db);
    metal_diff_ = FromDb(realism.metal_diffuse_db);
    glass_ = FromDb(realism.glass_surface_db);
    tissue_ = FromDb(realism.tissue_db);
    for (const NeedleModel& model : scene.needles) needles_.push_back(MakeNeedleGeometry(model));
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

  double Grey(double intensity) const {
    return r_.noise_floor_grey + grey_per_db_ * 10.0 * std::log10(intensity);
  }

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

  Hit MetalHit(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double margin) const {
    Hit best;
    for (const NeedleGeometry& needle : needles_) {
      double t0, t1;
      if (IntersectCylinder(o, d, needle.axis_point, needle.axis, needle.radius + margin, &t0,
                            &t1)) {
        if (margin > 0.0) {
          best.t = std::min(best.t, std::max(t0, 0.0));  // only "is it near?": the padded hit
        } else {
          Eigen::Vector3d normal = Eigen::Vector3d::Zero();
          double entry = t0;
          double exit = t1;
          const double dn = d.dot(needle.bevel_normal);
          const double on = (o - needle.tip).dot(needle.bevel_normal);
          bool inside = true;
          bool enters_by_bevel = false;
          if (std::abs(dn) < 1e-15) {
            inside = on <= 0.0;
          } else {
            const double tb = -on / dn;
            if (dn > 0.0) {
              exit = std::min(exit, tb);
            } else if (tb > entry) {
              entry = tb;
              enters_by_bevel = true;
            }
          }
          if (inside && entry < exit && entry > 0.0 && entry < best.t) {
            if (enters_by_bevel) {
              normal = needle.bevel_normal;
            } else {
              const Eigen::Vector3d p = o + entry * d - needle.axis_point;
              normal = (p - p.dot(needle.axis) * needle.axis).normalized();
            }
            best.t = entry;
            best.reflectance = MetalReflectance(normal, d);
          }
        }
      }
    }
    if (scene_.ball) {
      const Eigen::Vector3d w = o - scene_.ball->p_Centre_O;
      const double radius = scene_.ball->radius_mm + margin;
      const double b = w.dot(d);
      const double c = w.squaredNorm() - radius * radius;
      const double disc = b * b - c;
      if (disc >= 0.0) {
        const double t = -b - std::sqrt(disc);
        if (t > 0.0 && t < best.t) {
          best.t = t;
          best.reflectance =
              margin > 0.0 ? 0.0 : MetalReflectance((w + t * d).normalized(), d);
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
    if ((!scene_.needles.empty() || scene_.ball) && MetalHit(o, d, beam_margin_mm_).t < kInf) {
      Eigen::Vector3d e1 = Eigen::Vector3d::UnitX() - d.x() * d;
      e1.normalize();
      const Eigen::Vector3d e2 = d.cross(e1);
      for (const SubRay& s : sub_rays_) {
        const Hit h = MetalHit(o + s.du * e1 + s.dv * e2, d, 0.0);
        if (h.t < kInf) {
          AddSurface(specular, h.t, s.weight * h.reflectance);
          blocked[n_blocked++] = {h.t, s.weight};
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
          optical_depth += kRetinaLayers[layer].attenuation_per_mm * (depth - previous_depth) /
                           cos_incidence;
          previous_depth = depth;
          const double attenuation = std::exp(-2.0 * optical_depth);
          if (attenuation < 1e-4) break;
          const double v = visible_at(t, &cursor, &stopped);
          tissue[k] = static_cast<float>(tissue_ * FromDb(kRetinaLayers[layer].relative_db) *
                                         attenuation * v);
        }
      }
    }

    // Speckle, noise floor, log compression; the test noise is added afterwards.
    SplitMix64 rng(MixSeed(seed_, static_cast<std::uint64_t>(j) * static_cast<std::uint64_t>(g_.nx) + static_cast<std::uint64_t>(i)));
    const RandomTables& tables = RandomTables::Get();
    for (int k = 0; k < nz; ++k) {
      const std::uint64_t bits = rng.Next();
      double grey;
      if (specular[k] == 0.0f && tissue[k] == 0.0f) {
        grey = floor_grey_[bits & RandomTables::kMask];
      } else {
        const double e_floor = r_.speckle ? tables.exponential[bits & RandomTables::kMask] : 1.0;
        const double e_speckle =
            r_.speckle ? tables.exponential[(bits >> 16) & RandomTables::kMask] : 1.0;
        grey = Grey(specular[k] + tissue[k] * e_speckle + e_floor);
      }
      if (r_.added_noise_sigma > 0.0) {
        grey += r_.added_noise_sigma * tables.gaussian[(bits >> 32) & RandomTables::kMask];
      }
      out[k] = static_cast<std::uint8_t>(std::clamp(std::lround(grey), 0L, 255L));
    }
  }

  const Scene& scene_;
  const VolumeGeometry g_;
  const FanModel fan_;
  const OctRealism r_;
  const std::uint64_t seed_;
  double psf_sigma_mm_ = 0.0, grey_per_db_ = 0.0;
  double metal_spec_ = 0.0, metal_diff_ = 0.0, glass_ = 0.0, tissue_ = 0.0;
  std::vector<NeedleGeometry> needles_;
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
  } else if (!(noise_floor_grey >= 0.0 && noise_floor_grey < 200.0)) {
    why << "noise_floor_grey = " << noise_floor_grey << " is outside [0, 200)";
  } else if (!(dynamic_range_db > 1.0 && dynamic_range_db < 200.0)) {
    why << "dynamic_range_db = " << dynamic_range_db << " is outside (1, 200)";
  } else if (!(added_noise_sigma >= 0.0 && added_noise_sigma <= 255.0)) {
    why << "added_noise_sigma = " << added_noise_sigma << " is outside [0, 255]";
  } else if (!(metal_specular_exponent >= 1.0) || !std::isfinite(metal_specular_db) ||
             !std::isfinite(metal_diffuse_db) || !std::isfinite(glass_surface_db) ||
             !std::isfinite(tissue_db)) {
    why << "reflectivities must be finite and the specular exponent ≥ 1";
  } else if (threads < 1 || threads > 256) {
    why << "threads = " << threads << " is outside [1, 256]";
  } else {
    return true;
  }
  if (error) *error = why.str();
  return false;
}

Volume RenderOctVolume(const Scene& scene, const VolumeGeometry& geometry,
                       const FanModel& distortion, const OctRealism& realism, std::uint64_t seed) {
  std::string error;
  if (!geometry.IsValid(&error)) throw std::invalid_argument("volume geometry: " + error);
  if (!distortion.IsValid(&error)) throw std::invalid_argument("distortion: " + error);
  if (!realism.IsValid(&error)) throw std::invalid_argument("OCT realism: " + error);
  for (const NeedleModel& n : scene.needles) {
    if (!n.IsValid(&error)) throw std::invalid_argument(error);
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
