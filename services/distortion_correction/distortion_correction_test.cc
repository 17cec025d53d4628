// The distortion correction service in calibration mode, fed by a volume writer as the
// acquisition's: it reads each slide in place, keeps only its surface, and publishes the model
// the offline fit gives on the same slides; the tip it was sent before the model waits for it;
// afterwards it takes every volume and returns it at once, holding back neither the
// acquisition nor the tip detection's reader of the same writer.

#include "services/distortion_correction/distortion_correction.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/simulation/oct_renderer.h"
#include "common/simulation/simulated_world.h"
#include "services/dds/conversions.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;

Volume Slide(const VolumeGeometry& geometry, int index) {
  Scene scene;
  scene.slide = RandomSlide(geometry, 21, index, 1.0).slide;
  OctRealism realism;
  realism.threads = 2;
  return RenderOctVolume(scene, geometry, FanModel{1.43, 140.0, 1.21, 460.0}, realism, 100 + index);
}

TEST(DistortionCorrectionTest, CalibratesFromSlidesReadInPlaceAndCorrectsTheTipThatWaited) {
  dds::DeliverBetweenParticipantsAsBetweenProcesses();

  const fs::path model_file = fs::temp_directory_path() / ("octcal_distortion_test_" + std::to_string(::getpid()) + ".json");
  DistortionCorrectionOptions options;
  options.node.domain_id = 66;
  options.calibrate_slides = 2;
  options.model_out = model_file.string();
  DistortionCorrection service(options);
  std::thread run([&] { service.Run(); });
  struct StopAtExit {
    DistortionCorrection& service;
    std::thread& run;
    ~StopAtExit() {
      service.Stop();
      run.join();
    }
  } stop_at_exit{service, run};

  // The service's neighbours, each with its own identity (DDS Security): the acquisition writes
  // the volumes, the tip detection the raw tips and reads the volumes and the model, the
  // estimation reads the corrected tips.
  dds::NodeOptions acquisition_options;
  acquisition_options.domain_id = 66;
  acquisition_options.writes_volumes = true;
  acquisition_options.security_role = "acquisition";
  dds::Node acquisition(acquisition_options);
  dds::NodeOptions detection_options;
  detection_options.domain_id = 66;
  detection_options.security_role = "tip-detection";
  dds::Node detection(detection_options);
  dds::NodeOptions estimation_options = detection_options;
  estimation_options.security_role = "estimation";
  dds::Node estimation(estimation_options);
  dds::Writer<dds::OctVolumeTypeSupport> volumes(acquisition, dds::kVolume);
  dds::Writer<msg::TipObservationPubSubType> raw_tips(detection, dds::kTipRaw);
  dds::Reader<msg::TipObservationPubSubType> corrected_tips(estimation, dds::kTipCorrected);
  dds::Reader<msg::DistortionModelPubSubType> models(detection, dds::kDistortion);
  dds::InPlaceVolumeReader detection_volumes(detection, dds::kVolume);  // as the tip detection's
  ASSERT_TRUE(volumes.WaitForReaders(2, std::chrono::seconds(10)));
  // The tips' endpoints too, now on participants of their own (secured: each pair matches once
  // its participants have authenticated each other).
  ASSERT_TRUE(raw_tips.WaitForReaders(1, std::chrono::seconds(10)));
  for (int i = 0; i < 1000 && corrected_tips.matched_writers() < 1; ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  ASSERT_GE(corrected_tips.matched_writers(), 1);
  // The service's reader may match this writer a little after this writer matched it, and a
  // volatile volume written in between never reaches it (eProsima/Fast-DDS#2641).
  std::this_thread::sleep_for(std::chrono::seconds(1));

  // A tip before any model: held, not lost, and corrected once the model comes.
  const Eigen::Vector3d p_raw_mm(1.2, 0.9, 1.3);
  msg::TipObservation tip;
  tip.header(dds::MakeHeader(3, 0));
  tip.tip_raw_mm(dds::ToArray(p_raw_mm));
  raw_tips.Write(tip);

  const VolumeGeometry tiny = PaperGeometry(VolumeSize::kTiny);
  const std::vector<Volume> slides{Slide(tiny, 0), Slide(tiny, 1)};
  // A write waits until both readers have taken the volume before (histories of 1), so the
  // tip detection's reader takes each as it comes.
  const auto write = [&](const Volume& v, bool flat_slide, std::uint32_t move) {
    msg::OctVolume sample = dds::ToMsg(v, dds::MakeHeader(3, move, move + 1), flat_slide);
    ASSERT_TRUE(volumes.WriteWithin(sample, std::chrono::seconds(10), std::chrono::milliseconds(5)))
        << "volume " << move << " held back";
    std::optional<dds::LoanedVolume> seen = detection_volumes.TakeNext(std::chrono::seconds(10));
    ASSERT_TRUE(seen) << "the tip detection missed volume " << move;
    EXPECT_EQ(seen->fields().header().move_id(), move);
  };
  write(slides[0], false, 40);                                    // not a slide: not used
  write(slides[0], true, 41);
  write(Slide(PaperGeometry(VolumeSize::kSmall), 9), true, 42);  // another geometry: refused
  write(slides[1], true, 43);

  std::shared_ptr<msg::DistortionModel> published = models.TakeNext(std::chrono::seconds(30));
  ASSERT_TRUE(published) << "no model published";
  const SlideCalibrationSummary offline = CalibrateFromSlides({&slides[0], &slides[1]}, SlideCalibrationOptions{});
  ASSERT_TRUE(offline.ok()) << offline.message;
  // The same surfaces through the same fit: the same model, to the last bit.
  const FanModel model = dds::FromMsg(*published);
  EXPECT_EQ(model.z_xc, offline.model.z_xc);
  EXPECT_EQ(model.z_yc, offline.model.z_yc);
  std::ifstream in(model_file);
  const nlohmann::json written = nlohmann::json::parse(in);
  EXPECT_EQ(written.at("z_xc").get<double>(), offline.model.z_xc);
  EXPECT_EQ(written.at("flatness_rms_mm").get<double>(), offline.flatness_rms_after_mm);

  std::shared_ptr<msg::TipObservation> corrected = corrected_tips.TakeNext(std::chrono::seconds(10));
  ASSERT_TRUE(corrected) << "the tip sent before the model was lost";
  EXPECT_TRUE(corrected->corrected());
  EXPECT_LT((dds::ToEigen(corrected->tip_mm()) - offline.model.Correct(p_raw_mm)).norm(), 1e-12);

  // Calibrated, it keeps its reader (deleting it stalled the tip detection's reader of the
  // same writer in some runs, see distortion_correction.h) but takes every volume and returns
  // it at once: the writes go on, the tip detection gets each volume, and a slide now makes no
  // second model.
  for (std::uint32_t move = 0; move < 4; ++move) write(slides[move % 2], move == 3, move);
  EXPECT_FALSE(models.TakeNext(std::chrono::milliseconds(500))) << "a second model";
  fs::remove(model_file);
}

}  // namespace
}  // namespace octcal
