#include "services/options/detector_options.h"

#include "services/options/enum_option.h"

namespace octcal::cli {

void AddDetectorOptions(CLI::App* cmd, const std::string& method_flag, NeedleDetectorOptions* o, std::string* method,
                        std::string* direction) {
  cmd->add_option(method_flag, *method,
                  "Tip method: axis (octcal: sub-slice, any needle angle), end (centroid of the needle's last "
                  "--end-window mm; scanners unlike the simulator, e.g. the real hexapod data) or paper "
                  "(first-slice centroid)")
      ->check(CLI::IsMember(Names(kTipMethodNames)))
      ->capture_default_str();
  cmd->add_option("--end-window", o->end_window_mm, "Tip method end: length of needle averaged behind its end, mm")
      ->capture_default_str();
  cmd->add_option("--insertion-direction", *direction, "+x, -x, +y or -y (needed by the paper's tip method)")
      ->check(CLI::IsMember(Names(kInsertionDirectionNames)));
  cmd->add_option("--needle-diameter", o->needle_diameter_mm, "Needle diameter, mm")->capture_default_str();
  cmd->add_option("--threshold-k", o->threshold_k, "B-scan threshold: mean + k·std")->capture_default_str();
  cmd->add_option("--cluster-tolerance", o->cluster_tolerance_mm, "Euclidean cluster tolerance t, mm (0 = automatic)")
      ->capture_default_str();
  cmd->add_option("--voxel-leaf", o->voxel_leaf_mm, "Voxel grid leaf, mm")->capture_default_str();
  AddEnumOption(cmd, "--clustering", &o->clustering, kClusteringNames,
                "Voxel grid + Euclidean clusters: grown (the clusters with votes, grown from them; reads the volume "
                "about once), grid (all clusters, as connected components) or pcl (the paper's PCL); the same "
                "clusters");
  cmd->add_option("--ellipse-max-minor", o->ellipse_max_minor_mm,
                  "m_e: largest needle-ellipse minor axis, mm (0 = 1.25 d)")
      ->capture_default_str();
}

void ApplyDetectorOptions(NeedleDetectorOptions* o, const std::string& method, const std::string& direction) {
  o->method = *Parse(kTipMethodNames, method);
  if (!direction.empty()) o->insertion_direction = Parse(kInsertionDirectionNames, direction);
}

}  // namespace octcal::cli
