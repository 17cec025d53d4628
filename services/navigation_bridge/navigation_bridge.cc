#include "services/navigation_bridge/navigation_bridge.h"

#include <igtlTransformMessage.h>
#include <spdlog/spdlog.h>

#include "services/dds/conversions.h"
#include "services/dds/sample_checks.h"

namespace octcal {

bool NavigationBridgeOptions::IsValid(std::string* error) const {
  std::string sub;
  if (!node.IsValid(&sub)) {
    if (error) *error = sub;
    return false;
  }
  if (port < 1 || port > 65535) {
    if (error) *error = "port " + std::to_string(port) + " is outside [1, 65535]";
    return false;
  }
  return true;
}

namespace {
igtl::ServerSocket::Pointer Listen(int port) {
  igtl::ServerSocket::Pointer server = igtl::ServerSocket::New();
  if (server->CreateServer(port) < 0) {
    throw std::runtime_error("OpenIGTLink: cannot listen on port " + std::to_string(port) + " (in use?)");
  }
  return server;
}
}  // namespace

NavigationBridge::NavigationBridge(const NavigationBridgeOptions& options)
    : options_(dds::Validated(options, "navigation bridge")),
      server_(Listen(options.port)),
      node_(dds::NamedNode(options.node, "octcal navigation bridge")),
      calibration_reader_(node_, dds::kCalibration,
                          [this](std::shared_ptr<const msg::HandEyeCalibration> c) {
                            if (!c->complete() && !options_.include_online_estimates) return;
                            if (std::string why; !dds::IsValidSample(*c, &why)) {
                              spdlog::error("refused a calibration sample: {}", why);
                              return;
                            }
                            queue_.Post([this, c] {
                              calibration_ = dds::MatrixOf(*c);
                              SendToAll("OctToRobot", *calibration_);
                            });
                          }),
      tip_reader_(node_, dds::kTipCorrected, [this](std::shared_ptr<const msg::TipObservation> t) {
        if (t->status() != msg::TIP_OK) return;
        if (std::string why; !dds::IsValidSample(*t, &why)) {
          spdlog::error("refused a tip sample: {}", why);
          return;
        }
        queue_.Post([this, t] {
          if (!calibration_) return;
          Eigen::Matrix4d tip = Eigen::Matrix4d::Identity();
          tip.topRightCorner<3, 1>() =
              calibration_->topLeftCorner<3, 3>() * dds::ToEigen(t->tip_mm()) + calibration_->topRightCorner<3, 1>();
          SendToAll("NeedleTip", tip);
        });
      }) {
  spdlog::info("OpenIGTLink server on port {}", options_.port);
}

NavigationBridge::~NavigationBridge() {
  for (auto& c : clients_) c->CloseSocket();
  server_->CloseSocket();
}

bool NavigationBridge::Send(igtl::ClientSocket* client, const std::string& device, const Eigen::Matrix4d& M) {
  igtl::TransformMessage::Pointer message = igtl::TransformMessage::New();
  message->SetDeviceName(device.c_str());
  igtl::Matrix4x4 m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m[r][c] = static_cast<float>(M(r, c));
  message->SetMatrix(m);
  igtl::TimeStamp::Pointer now = igtl::TimeStamp::New();
  now->GetTime();
  message->SetTimeStamp(now);
  message->Pack();
  return client->Send(message->GetPackPointer(), message->GetPackSize()) != 0;
}

void NavigationBridge::SendToAll(const std::string& device, const Eigen::Matrix4d& M) {
  for (auto it = clients_.begin(); it != clients_.end();) {
    if (Send(*it, device, M)) {
      ++it;
    } else {
      spdlog::info("OpenIGTLink client gone");
      (*it)->CloseSocket();
      it = clients_.erase(it);
    }
  }
}

void NavigationBridge::Accept() {
  igtl::ClientSocket::Pointer client = server_->WaitForConnection(1);
  if (!client) return;
  spdlog::info("OpenIGTLink client connected");
  if (calibration_ && !Send(client, "OctToRobot", *calibration_)) return;
  clients_.push_back(client);
}

int NavigationBridge::Run() {
  queue_.Run(std::chrono::milliseconds(50), [this] { Accept(); });
  return 0;
}

void NavigationBridge::Stop() { queue_.Stop(); }

}  // namespace octcal
