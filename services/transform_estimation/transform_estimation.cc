#include "services/transform_estimation/transform_estimation.h"

#include <filesystem>

#include <spdlog/spdlog.h>

#include "common/io/dataset.h"
#include "services/dds/conversions.h"
#include "services/dds/estimation_conversions.h"

namespace octcal {

bool TransformEstimationOptions::IsValid(std::string* error) const {
  std::string why;
  if (!node.IsValid(&why)) {
  } else if (!runs.IsValid(&why)) {
  } else {
    return true;
  }
  if (error) *error = why;
  return false;
}

TransformEstimation::TransformEstimation(const TransformEstimationOptions& options)
    : options_(dds::Validated(options, "transform estimation")),
      runs_(options_.runs),
      node_(dds::NamedNode(options.node, "octcal transform estimation", "estimation")),
      calibration_writer_(node_, dds::kCalibration),
      progress_writer_(node_, dds::kProgress),
      health_writer_(node_, dds::kHealth),
      control_reader_(node_, dds::kControl,
                      [this](std::shared_ptr<const msg::CalibrationControl> c) {
                        std::string why;
                        if (const auto command = dds::FromMsg(*c, &why)) {
                          queue_.Post([this, command = *command] { Publish(runs_.OnCommand(command)); });
                        } else if (!why.empty()) {
                          spdlog::warn("refused: {}", why);
                        }
                      }),
      robot_reader_(node_, dds::kRobotState,
                    [this](std::shared_ptr<const msg::RobotState> s) {
                      std::string why;
                      if (const auto report = dds::FromMsg(*s, &why)) {
                        queue_.Post([this, report = *report] { Publish(runs_.OnRobot(report)); });
                      } else {
                        spdlog::warn("refused: {}", why);
                      }
                    }),
      tip_reader_(node_, dds::kTipCorrected, [this](std::shared_ptr<const msg::TipObservation> t) {
        std::string why;
        const auto tip = dds::FromMsg(*t, &why);
        if (!tip) {
          spdlog::warn("refused: {}", why);
          return;
        }
        if (!t->corrected()) spdlog::warn("move {}: the tip is not distortion-corrected", t->header().move_id());
        // The pipeline's latency: from the volume's acquisition to its tip's use here.
        const std::uint64_t volume_time_ns = t->volume_time_ns();
        queue_.Post([this, tip = *tip, volume_time_ns] {
          Publish(runs_.OnTip(tip));
          if (volume_time_ns > 0) {
            spdlog::info("run {} move {}: tip used {:.3f} s after its volume", tip.run_id, tip.move_id,
                         dds::SecondsBetween(volume_time_ns, dds::NowNs()));
          }
        });
      }) {
  // Restore before any sample is handled: samples wait in the queue until Run.
  if (options_.state_file.empty() || !std::filesystem::exists(options_.state_file)) return;
  try {
    for (const RunUpdate& update : runs_.Restore(ReadJsonFile(options_.state_file))) Publish(update);
  } catch (const std::exception& e) {
    throw std::runtime_error(options_.state_file + ": " + e.what());
  }
  spdlog::info("restored {}", options_.state_file);
}

void TransformEstimation::Publish(const RunUpdate& update) {
  if (!update.ignored.empty()) spdlog::warn("{}", update.ignored);
  if (update.calibration) {
    msg::HandEyeCalibration c = dds::ToMsg(*update.calibration);
    calibration_writer_.Write(c);
    if (update.calibration->complete) {
      spdlog::info("run {}: complete, {} pairs, mean e_i {:.2f} µm", update.calibration->run_id,
                   update.calibration->summary.residuals_mm.size(), 1000 * c.mean_residual_mm());
    }
  }
  if (update.progress) {
    msg::CalibrationProgress p = dds::ToMsg(*update.progress);
    progress_writer_.Write(p);
  }
  if (update.health) {
    msg::CalibrationHealth h = dds::ToMsg(*update.health);
    health_writer_.Write(h);
    if (h.alarm()) {
      spdlog::warn("calibration health: running error {:.1f} µm exceeds {:.1f} µm", 1000 * h.running_error_mm(),
                   1000 * h.threshold_mm());
    }
  }
  if (update.calibration || update.progress) Save();
}

void TransformEstimation::Save() const {
  if (options_.state_file.empty()) return;
  // Atomic: a crash mid-write leaves the previous state.
  const std::string tmp = options_.state_file + ".tmp";
  WriteJsonFile(runs_.State(), tmp);
  std::filesystem::rename(tmp, options_.state_file);
}

int TransformEstimation::Run() {
  queue_.Run();
  return 0;
}

void TransformEstimation::Stop() { queue_.Stop(); }

}  // namespace octcal
