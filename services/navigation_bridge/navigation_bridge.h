#pragma once

/// @file
/// The navigation bridge: an OpenIGTLink server (the protocol of 3D Slicer and most navigation
/// software) that sends
/// - TRANSFORM "OctToRobot": the complete hand-eye calibration (OCT mm → robot mm), to every
///   client at once when it connects and again whenever the calibration changes;
/// - TRANSFORM "NeedleTip": the live tip (identity rotation; translation = the corrected OCT
///   tip mapped into the robot frame by the calibration), after every detection with a tip.
/// OpenIGTLink carries float32: the matrix arrives to ~1e-7 relative (sub-nm over the field).
///
/// Subscribes: octcal/calibration/result, octcal/tip/corrected.

#include <optional>
#include <string>
#include <vector>

#include <igtlServerSocket.h>
#include <Eigen/Core>

#include "octcalPubSubTypes.h"
#include "services/dds/node.h"
#include "services/dds/service_main.h"

namespace octcal {

struct NavigationBridgeOptions {
  dds::NodeOptions node;
  /// The IPv4 address the OpenIGTLink server listens on: loopback unless the navigation software
  /// runs on another host (then this host's address on the navigation link; 0.0.0.0 for all).
  std::string bind_address = "127.0.0.1";
  int port = 18944;                       ///< OpenIGTLink's registered port.
  bool include_online_estimates = false;  ///< Also send calibrations that are not complete.

  bool IsValid(std::string* error) const;
};

class NavigationBridge {
 public:
  /// Throws std::runtime_error when the address and port cannot be bound.
  explicit NavigationBridge(const NavigationBridgeOptions& options);
  ~NavigationBridge();
  /// Where the server listens, as the kernel has it bound ("127.0.0.1:18944").
  const std::string& listening_on() const { return listening_on_; }
  int Run();
  void Stop();

 private:
  void Accept();
  void SendToAll(const std::string& device, const Eigen::Matrix4d& M);
  static bool Send(igtl::ClientSocket* client, const std::string& device, const Eigen::Matrix4d& M);

  NavigationBridgeOptions options_;
  dds::WorkQueue queue_;
  std::string listening_on_;  // before server_, which sets it
  igtl::ServerSocket::Pointer server_;
  std::vector<igtl::ClientSocket::Pointer> clients_;
  std::optional<Eigen::Matrix4d> calibration_;

  dds::Node node_;
  dds::Reader<msg::HandEyeCalibrationPubSubType> calibration_reader_;
  dds::Reader<msg::TipObservationPubSubType> tip_reader_;
};

}  // namespace octcal
