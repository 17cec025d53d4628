// The navigation bridge seen from an OpenIGTLink client written on the OpenIGTLink library, as
// 3D Slicer would connect: the calibration arrives at once, the live tip follows detections.

#include "services/navigation_bridge/navigation_bridge.h"

#include <cstring>
#include <limits>
#include <thread>

#include <gtest/gtest.h>
#include <igtlClientSocket.h>
#include <igtlMessageHeader.h>
#include <igtlTransformMessage.h>

#include "services/dds/conversions.h"
#include "services/dds/registration_conversions.h"
#include "tests/domains.h"

namespace octcal {
namespace {

// Receives the next TRANSFORM message; false on timeout or another message type.
bool ReceiveTransform(igtl::ClientSocket* socket, std::string* device, Eigen::Matrix4d* M) {
  igtl::MessageHeader::Pointer header = igtl::MessageHeader::New();
  header->InitPack();
  if (socket->Receive(header->GetPackPointer(), header->GetPackSize()) != header->GetPackSize()) return false;
  header->Unpack();
  if (std::strcmp(header->GetDeviceType(), "TRANSFORM") != 0) return false;
  igtl::TransformMessage::Pointer t = igtl::TransformMessage::New();
  t->SetMessageHeader(header);
  t->AllocatePack();
  if (socket->Receive(t->GetPackBodyPointer(), t->GetPackBodySize()) != t->GetPackBodySize()) return false;
  if (!(t->Unpack(1) & igtl::MessageHeader::UNPACK_BODY)) return false;
  igtl::Matrix4x4 m;
  t->GetMatrix(m);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) (*M)(r, c) = m[r][c];
  *device = t->GetDeviceName();
  return true;
}

TEST(NavigationBridgeTest, SendsTheCalibrationAtOnceAndThenTheLiveTip) {
  // The estimation's and the distortion service's sides, each with its own identity (DDS
  // Security: only they may write the calibration and the corrected tips).
  dds::NodeOptions node_options;
  node_options.domain_id = testing::domains::kNavigationBridge;
  node_options.security_role = "estimation";
  dds::Node estimation(node_options);
  dds::NodeOptions distortion_options = node_options;
  distortion_options.security_role = "distortion";
  dds::Node distortion(distortion_options);
  dds::Writer<msg::HandEyeCalibrationPubSubType> calibration_writer(estimation, dds::kCalibration);
  dds::Writer<msg::TipObservationPubSubType> tip_writer(distortion, dds::kTipCorrected);

  RegistrationSummary r;
  r.R = Eigen::AngleAxisd(0.3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  r.T = Eigen::Vector3d(-23.5, 10.25, 31.0);
  r.status = RegistrationStatus::kOk;
  msg::HandEyeCalibration calibration = dds::ToMsg(r, true, dds::MakeHeader(1, 0));
  calibration_writer.Write(calibration);

  NavigationBridgeOptions options;
  options.node = node_options;
  options.port = 18990;
  NavigationBridge bridge(options);
  // Loopback unless configured otherwise: nothing off this host can reach the transform.
  EXPECT_EQ(bridge.listening_on(), "127.0.0.1:18990");
  std::thread service([&] { bridge.Run(); });

  igtl::ClientSocket::Pointer client = igtl::ClientSocket::New();
  ASSERT_EQ(client->ConnectToServer("127.0.0.1", options.port), 0);
  client->SetReceiveTimeout(10000);
  std::string device;
  Eigen::Matrix4d M;
  ASSERT_TRUE(ReceiveTransform(client, &device, &M));
  EXPECT_EQ(device, "OctToRobot");
  // float32 on the wire: 3e-6 mm at 30 mm, 1e-7 in the rotation.
  EXPECT_LT((M - r.Matrix()).cwiseAbs().maxCoeff(), 1e-5);

  msg::TipObservation tip;
  tip.header(dds::MakeHeader(1, 3));
  tip.status(msg::TIP_OK);
  tip.corrected(true);
  const Eigen::Vector3d p_Tip_O(1.5, 1.2, 0.8);
  tip.tip_mm(dds::ToArray(p_Tip_O));
  // Until the bridge has matched this writer, a tip could be missed: publish until one arrives.
  bool got_tip = false;
  for (int attempt = 0; attempt < 50 && !got_tip; ++attempt) {
    tip_writer.Write(tip);
    client->SetReceiveTimeout(200);
    while (ReceiveTransform(client, &device, &M)) {
      if (device == "NeedleTip") {
        got_tip = true;
        break;
      }
    }
  }
  ASSERT_TRUE(got_tip);
  EXPECT_LT((M.topRightCorner<3, 1>() - r.Apply(p_Tip_O)).norm(), 1e-5);
  EXPECT_TRUE((M.topLeftCorner<3, 3>().isIdentity(1e-7)));

  // Hostile samples (docs/faults.md): a calibration with a NaN in its matrix and a tip at NaN
  // are refused. Nothing that is not the good calibration goes out, and the next tip is mapped
  // by the good one.
  const double nan = std::numeric_limits<double>::quiet_NaN();
  msg::HandEyeCalibration bad_calibration = calibration;
  bad_calibration.matrix()[5] = nan;
  calibration_writer.Write(bad_calibration);
  msg::TipObservation bad_tip = tip;
  bad_tip.tip_mm({nan, 1.0, 1.0});
  tip_writer.Write(bad_tip);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const Eigen::Vector3d p_Next_O(0.5, 0.4, 1.1);
  tip.tip_mm(dds::ToArray(p_Next_O));
  got_tip = false;
  for (int attempt = 0; attempt < 50 && !got_tip; ++attempt) {
    tip_writer.Write(tip);
    client->SetReceiveTimeout(200);
    while (ReceiveTransform(client, &device, &M)) {
      ASSERT_TRUE(M.allFinite()) << device << " sent with a value that is not finite";
      if (device == "OctToRobot") EXPECT_LT((M - r.Matrix()).cwiseAbs().maxCoeff(), 1e-5) << "the calibration changed";
      if (device == "NeedleTip") {
        got_tip = true;
        break;
      }
    }
  }
  ASSERT_TRUE(got_tip);
  EXPECT_LT((M.topRightCorner<3, 1>() - r.Apply(p_Next_O)).norm(), 1e-5);

  bridge.Stop();
  service.join();
  client->CloseSocket();
}

TEST(NavigationBridgeTest, RefusesAPortOutOfRange) {
  NavigationBridgeOptions options;
  options.port = 70000;
  std::string error;
  EXPECT_FALSE(options.IsValid(&error));
  EXPECT_NE(error.find("70000"), std::string::npos);
}

}  // namespace
}  // namespace octcal
