#include "services/dds/detection_conversions.h"

#include "services/dds/conversions.h"

namespace octcal::dds {

msg::TipObservation ToMsg(const NeedleDetection& d, bool ball, bool fitted_with_model, std::uint64_t volume_time_ns,
                          const msg::SampleHeader& header) {
  msg::TipObservation s;
  s.header(header);
  s.status(ToMsg(d.status));
  s.message(d.message);
  s.corrected(false);
  s.fitted_with_model(fitted_with_model);
  s.tip_mm(ToArray(d.tip_raw_mm));
  s.tip_raw_mm(ToArray(d.tip_raw_mm));
  s.ball(ball);
  s.needle_votes(d.needle_votes);
  s.footprint_a_scans(d.footprint_a_scans);
  s.edge_distance_mm(d.edge_distance_mm);
  s.detection_time_s(d.timings.total_s);
  s.volume_time_ns(volume_time_ns);
  return s;
}

}  // namespace octcal::dds
