// The distortion correction service in calibration mode, fed by slide and volume writers as the
// acquisition's: it reads each slide in place, keeps only its surface, and publishes the model
// the offline fit gives on the same slides; the tip it was sent before the model waits for it;
// afterwards it takes every slide and returns it at once, holding back neither the acquisition
// nor the tip detection's reader of the trajectory's volumes.

#include "services/distortion_correction/distortion_correction.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <limits>
#include <thread>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/simulation/oct_renderer.h"
#include "common/simulation/simulated_world.h"
#include "services/dds/conversions.h"
#include "tests/domains.h"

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

  const fs::path model_file =
      fs::temp_directory_path() / ("octcal_distortion_test_" + std::to_string(::getpid()) + ".json");
  DistortionCorrectionOptions options;
  options.node.domain_id = testing::domains::kDistortionCorrection;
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
  // the slides and the volumes, the tip detection the raw tips and reads the volumes and the
  // model, the estimation reads the corrected tips.
  dds::NodeOptions acquisition_options;
  acquisition_options.domain_id = testing::domains::kDistortionCorrection;
  acquisition_options.security_role = "acquisition";
  dds::Node acquisition(acquisition_options);
  dds::NodeOptions detection_options;
  detection_options.domain_id = testing::domains::kDistortionCorrection;
  detection_options.security_role = "tip-detection";
  dds::Node detection(detection_options);
  dds::NodeOptions estimation_options = detection_options;
  estimation_options.security_role = "estimation";
  dds::Node estimation(estimation_options);
  dds::Writer<dds::OctVolumeTypeSupport> slide_writer(acquisition, dds::kSlide);
  dds::Writer<dds::OctVolumeTypeSupport> volume_writer(acquisition, dds::kVolume);
  dds::Writer<msg::TipObservationPubSubType> raw_tips(detection, dds::kTipRaw);
  dds::Reader<msg::TipObservationPubSubType> corrected_tips(estimation, dds::kTipCorrected);
  dds::Reader<msg::DistortionModelPubSubType> models(detection, dds::kDistortion);
  dds::InPlaceVolumeReader detection_volumes(detection, dds::kVolume);  // as the tip detection's
  ASSERT_TRUE(slide_writer.WaitForReaders(1, std::chrono::seconds(10)));
  ASSERT_TRUE(volume_writer.WaitForReaders(1, std::chrono::seconds(10)));
  // The tips' endpoints too, on participants of their own (secured: each pair matches once its
  // participants have authenticated each other).
  ASSERT_TRUE(raw_tips.WaitForReaders(1, std::chrono::seconds(10)));
  for (int i = 0; i < 1000 && corrected_tips.matched_writers() < 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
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
  // Slides on their own topic (the service is its one reader), trajectory volumes on theirs (the
  // tip detection's), written in turn: each writer has one in-place reader, and a write waits
  // until it has taken the volume before (histories of 1).
  const auto write_slide = [&](const Volume& v, bool flat_slide, std::uint32_t move) {
    msg::OctVolume sample = dds::ToMsg(v, dds::MakeHeader(3, move, move + 1), flat_slide);
    ASSERT_TRUE(slide_writer.WriteWithin(sample, std::chrono::seconds(10), std::chrono::milliseconds(5)))
        << "slide " << move << " held back";
  };
  const auto write_volume = [&](const Volume& v, std::uint32_t move) {
    msg::OctVolume sample = dds::ToMsg(v, dds::MakeHeader(3, move, move + 1), false);
    ASSERT_TRUE(volume_writer.WriteWithin(sample, std::chrono::seconds(10), std::chrono::milliseconds(5)))
        << "volume " << move << " held back";
    std::optional<dds::LoanedVolume> seen = detection_volumes.TakeNext(std::chrono::seconds(10));
    ASSERT_TRUE(seen) << "the tip detection missed volume " << move;
    EXPECT_EQ(seen->fields().header().move_id(), move);
  };
  write_slide(slides[0], false, 40);  // not flagged a slide: not used
  write_volume(slides[0], 40);
  write_slide(slides[0], true, 41);
  write_slide(Slide(PaperGeometry(VolumeSize::kSmall), 9), true, 42);  // another geometry: refused
  write_volume(slides[1], 42);
  write_slide(slides[1], true, 43);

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

  // Calibrated, it keeps its reader but takes every slide and returns it at once: the writes go
  // on, the tip detection gets each of its volumes, and a slide now makes no second model.
  for (std::uint32_t move = 0; move < 4; ++move) {
    write_slide(slides[move % 2], true, move);
    write_volume(slides[move % 2], move);
  }
  EXPECT_FALSE(models.TakeNext(std::chrono::milliseconds(500))) << "a second model";
  fs::remove(model_file);
}

// Hostile raw tips (docs/faults.md), each from a raw writer of its own: refused and logged,
// never corrected and passed on; the service goes on and corrects the next good one.
TEST(DistortionCorrectionTest, RefusesHostileRawTipsAndGoesOn) {
  DistortionCorrectionOptions options;
  options.node.domain_id = testing::domains::kDistortionCorrection + 1;
  options.model = FanModel{1.5, 150.0, 1.5, 400.0};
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

  // The raw tips' writers with the tip detection's identity, the reader with the estimation's.
  dds::NodeOptions node_options;
  node_options.domain_id = testing::domains::kDistortionCorrection + 1;
  node_options.security_role = "tip-detection";
  dds::Node node(node_options);
  dds::NodeOptions estimation_options = node_options;
  estimation_options.security_role = "estimation";
  dds::Node estimation(estimation_options);
  dds::Reader<msg::TipObservationPubSubType> corrected_tips(estimation, dds::kTipCorrected);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto good = [](std::uint32_t move) {
    msg::TipObservation t;
    t.header(dds::MakeHeader(3, move));
    t.status(msg::TIP_OK);
    t.tip_raw_mm({1.2, 0.9, 1.3});
    t.tip_mm({1.2, 0.9, 1.3});
    return t;
  };
  std::vector<msg::TipObservation> hostile;
  hostile.push_back(good(1));
  hostile.back().header().run_id(0);
  hostile.push_back(good(2));
  hostile.back().tip_raw_mm({nan, 0.9, 1.3});
  hostile.push_back(good(3));
  hostile.back().tip_mm({1.2, std::numeric_limits<double>::infinity(), 1.3});
  hostile.push_back(good(4));
  hostile.back().status(static_cast<msg::TipStatus>(1234));
  hostile.push_back(good(5));
  hostile.back().tip_raw_mm({1.2, 0.9, 5e6});
  for (msg::TipObservation& t : hostile) {
    dds::Writer<msg::TipObservationPubSubType> raw(node, dds::kTipRaw);
    ASSERT_TRUE(raw.WaitForReaders(1, std::chrono::seconds(10)));
    raw.Write(t);
    ASSERT_TRUE(raw.WaitForAcknowledgments(std::chrono::milliseconds(5000)));
  }
  dds::Writer<msg::TipObservationPubSubType> raw(node, dds::kTipRaw);
  ASSERT_TRUE(raw.WaitForReaders(1, std::chrono::seconds(10)));
  msg::TipObservation tip = good(9);
  raw.Write(tip);
  std::shared_ptr<msg::TipObservation> corrected = corrected_tips.TakeNext(std::chrono::seconds(10));
  ASSERT_TRUE(corrected) << "the good tip after the hostile ones was not corrected";
  EXPECT_EQ(corrected->header().move_id(), 9u) << "a hostile tip was passed on";
  EXPECT_LT((dds::ToEigen(corrected->tip_mm()) - options.model->Correct(Eigen::Vector3d(1.2, 0.9, 1.3))).norm(), 1e-12);
  EXPECT_FALSE(corrected_tips.TakeNext(std::chrono::milliseconds(300))) << "a hostile tip was passed on";
}

}  // namespace
}  // namespace octcal
