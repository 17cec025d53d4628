// What the estimator takes from the network: every kind of bad sample is refused with its
// reason, good ones pass with their values.

#include "services/dds/estimation_conversions.h"

#include <limits>

#include <gtest/gtest.h>

#include "services/dds/conversions.h"

namespace octcal {
namespace {

msg::RobotState GoodRobot() {
  msg::RobotState s;
  s.header(dds::MakeHeader(5, 3));
  s.position_mm({1.0, 2.0, 3.0});
  s.move_count(31);
  return s;
}

msg::TipObservation GoodTip() {
  msg::TipObservation t;
  t.header(dds::MakeHeader(5, 3));
  t.status(msg::TIP_OK);
  t.tip_mm({1.5, 1.6, 1.0});
  t.corrected(true);
  return t;
}

void ExpectRefused(const msg::RobotState& s, const std::string& reason) {
  std::string why;
  EXPECT_FALSE(dds::FromMsg(s, &why));
  EXPECT_NE(why.find(reason), std::string::npos) << why;
}

TEST(EstimationConversionsTest, RobotStates) {
  std::string why;
  const auto good = dds::FromMsg(GoodRobot(), &why);
  ASSERT_TRUE(good) << why;
  EXPECT_EQ(good->move_id, 3u);
  EXPECT_EQ(good->position_mm, Eigen::Vector3d(1.0, 2.0, 3.0));
  EXPECT_FALSE(good->q_flange);

  msg::RobotState s = GoodRobot();
  s.position_mm()[1] = std::numeric_limits<double>::quiet_NaN();
  ExpectRefused(s, "not finite");
  s = GoodRobot();
  s.position_mm()[0] = std::numeric_limits<double>::infinity();
  ExpectRefused(s, "not finite");
  s = GoodRobot();
  s.move_count(0);
  ExpectRefused(s, "0 moves");
  s.move_count(dds::kMaxRunMoves + 1);
  ExpectRefused(s, "moves");
  s = GoodRobot();
  s.header().move_id(31);
  ExpectRefused(s, "move 31 in a run of 31");
  s = GoodRobot();
  s.header().run_id(0);
  ExpectRefused(s, "run id");
  s = GoodRobot();
  s.has_rotation(true);
  s.quaternion_wxyz({2.0, 0.0, 0.0, 0.0});
  ExpectRefused(s, "unit quaternion");
  s.quaternion_wxyz({std::numeric_limits<double>::quiet_NaN(), 0.0, 0.0, 1.0});
  ExpectRefused(s, "unit quaternion");
  s.quaternion_wxyz({0.5, 0.5, 0.5, 0.5});
  const auto pose = dds::FromMsg(s, &why);
  ASSERT_TRUE(pose) << why;
  EXPECT_TRUE(pose->q_flange);
}

TEST(EstimationConversionsTest, Tips) {
  std::string why;
  const auto good = dds::FromMsg(GoodTip(), &why);
  ASSERT_TRUE(good) << why;
  EXPECT_EQ(good->status, DetectionStatus::kOk);

  msg::TipObservation t = GoodTip();
  t.tip_mm()[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(dds::FromMsg(t, &why));
  EXPECT_NE(why.find("not finite"), std::string::npos) << why;
  // A refusal carries no point: its position is not looked at.
  t.status(msg::TIP_OUT_OF_VIEW);
  const auto refusal = dds::FromMsg(t, &why);
  ASSERT_TRUE(refusal) << why;
  EXPECT_EQ(refusal->status, DetectionStatus::kTipOutOfView);
  t = GoodTip();
  t.status(static_cast<msg::TipStatus>(77));
  EXPECT_FALSE(dds::FromMsg(t, &why));
  EXPECT_NE(why.find("unknown status 77"), std::string::npos) << why;
  t = GoodTip();
  t.header().run_id(0);
  EXPECT_FALSE(dds::FromMsg(t, &why));
}

TEST(EstimationConversionsTest, Controls) {
  msg::CalibrationControl c;
  c.header(dds::MakeHeader(9, 0));
  c.command(msg::CONTROL_WATCH);
  c.method("qkt");
  std::string why;
  const auto watch = dds::FromMsg(c, &why);
  ASSERT_TRUE(watch) << why;
  EXPECT_TRUE(watch->watch);
  EXPECT_EQ(watch->method, RegistrationMethod::kQkt);
  EXPECT_FALSE(watch->scale);
  c.method("magic");
  EXPECT_FALSE(dds::FromMsg(c, &why));
  EXPECT_NE(why.find("unknown method \"magic\""), std::string::npos) << why;
  c.method("");
  c.scale_model("wobbly");
  EXPECT_FALSE(dds::FromMsg(c, &why));
  EXPECT_NE(why.find("scale model"), std::string::npos) << why;
  c.scale_model("");
  c.command(static_cast<msg::ControlCommand>(9));
  EXPECT_FALSE(dds::FromMsg(c, &why));
  EXPECT_NE(why.find("unknown command"), std::string::npos) << why;
  c.command(msg::CONTROL_STOP);  // the robot's, not the estimator's: nothing to refuse
  EXPECT_FALSE(dds::FromMsg(c, &why));
  EXPECT_TRUE(why.empty()) << why;
}

}  // namespace
}  // namespace octcal
