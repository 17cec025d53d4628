// Each kind of hostile tip and calibration sample is refused with its reason; good ones pass.

#include "services/dds/sample_checks.h"

#include <cmath>
#include <functional>
#include <limits>

#include <gtest/gtest.h>

#include "services/dds/conversions.h"

namespace octcal {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

msg::TipObservation GoodTip() {
  msg::TipObservation t;
  t.header(dds::MakeHeader(5, 3, 4));
  t.status(msg::TIP_OK);
  t.tip_mm({1.2, 0.8, 1.5});
  t.tip_raw_mm({1.2, 0.8, 1.49});
  return t;
}

msg::HandEyeCalibration GoodCalibration() {
  msg::HandEyeCalibration c;
  c.header(dds::MakeHeader(5, 0));
  // A rotation of 90° about z and a translation: row-major 4×4.
  c.matrix({0, -1, 0, 10.5, 1, 0, 0, -3.25, 0, 0, 1, 42.0, 0, 0, 0, 1});
  c.quaternion_wxyz({std::sqrt(0.5), 0, 0, std::sqrt(0.5)});
  c.translation_mm({10.5, -3.25, 42.0});
  c.scale({1, 1, 1});
  return c;
}

template <typename Sample>
void ExpectRefused(const Sample& s, const std::string& reason_part) {
  std::string why;
  EXPECT_FALSE(dds::IsValidSample(s, &why)) << "accepted; expected a refusal about " << reason_part;
  EXPECT_NE(why.find(reason_part), std::string::npos) << why;
}

TEST(SampleChecksTest, GoodTipsPassAndEachBadKindIsRefused) {
  std::string why;
  EXPECT_TRUE(dds::IsValidSample(GoodTip(), &why)) << why;
  msg::TipObservation none = GoodTip();
  none.status(msg::TIP_NO_NEEDLE);
  none.tip_mm({kNan, kNan, kNan});  // no tip: its coordinates are not used
  EXPECT_TRUE(dds::IsValidSample(none, &why)) << why;

  msg::TipObservation t = GoodTip();
  t.header().run_id(0);
  ExpectRefused(t, "run id");
  t = GoodTip();
  t.status(static_cast<msg::TipStatus>(977));
  ExpectRefused(t, "unknown status 977");
  for (double bad : {kNan, kInf, -kInf}) {
    t = GoodTip();
    t.tip_mm({1.0, bad, 1.0});
    ExpectRefused(t, "not finite");
    t = GoodTip();
    t.tip_raw_mm({bad, 1.0, 1.0});
    ExpectRefused(t, "not finite");
  }
  t = GoodTip();
  t.tip_mm({1.0, 1.0, 2e4});
  ExpectRefused(t, "farther than");
}

TEST(SampleChecksTest, GoodCalibrationsPassAndEachBadKindIsRefused) {
  std::string why;
  EXPECT_TRUE(dds::IsValidSample(GoodCalibration(), &why)) << why;
  msg::HandEyeCalibration mirrored = GoodCalibration();
  mirrored.scale({1.01, -0.99, 1.0});  // a per-axis scale with a mirrored axis is a calibration
  EXPECT_TRUE(dds::IsValidSample(mirrored, &why)) << why;

  const std::vector<std::pair<std::function<void(msg::HandEyeCalibration&)>, std::string>> cases{
      {[](msg::HandEyeCalibration& c) { c.header().run_id(0); }, "run id"},
      {[](msg::HandEyeCalibration& c) { c.matrix()[5] = kNan; }, "not finite"},
      {[](msg::HandEyeCalibration& c) { c.quaternion_wxyz()[0] = kInf; }, "not finite"},
      {[](msg::HandEyeCalibration& c) { c.translation_mm()[2] = kNan; }, "not finite"},
      {[](msg::HandEyeCalibration& c) { c.scale()[1] = kNan; }, "not finite"},
      {[](msg::HandEyeCalibration& c) { c.matrix()[14] = 0.5; }, "last row"},
      {[](msg::HandEyeCalibration& c) { c.matrix()[15] = 2.0; }, "last row"},
      {[](msg::HandEyeCalibration& c) {
         c.quaternion_wxyz() = {1, 1, 0, 0};
       },
       "unit quaternion"},
      {[](msg::HandEyeCalibration& c) {
         c.quaternion_wxyz() = {0, 0, 0, 0};
       },
       "unit quaternion"},
      {[](msg::HandEyeCalibration& c) { c.scale()[0] = 0.0; }, "scale"},
      {[](msg::HandEyeCalibration& c) { c.scale()[2] = 5e3; }, "scale"},
      {[](msg::HandEyeCalibration& c) { c.translation_mm()[0] = 3e4; }, "translation"},
      {[](msg::HandEyeCalibration& c) { c.matrix()[3] = -3e4; }, "translation"},
  };
  for (const auto& [spoil, reason] : cases) {
    msg::HandEyeCalibration c = GoodCalibration();
    spoil(c);
    ExpectRefused(c, reason);
  }
}

}  // namespace
}  // namespace octcal
