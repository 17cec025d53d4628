#include "services/navigation_bridge/navigation_bridge.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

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
  in_addr address{};
  if (inet_pton(AF_INET, bind_address.c_str(), &address) != 1) {
    if (error) *error = "bind address \"" + bind_address + "\" is not an IPv4 address";
    return false;
  }
  return true;
}

namespace {

// OpenIGTLink's ServerSocket::CreateServer listens on every interface; this one listens on one
// address (loopback by default: nothing off this host can connect unless configured to).
class AddressedServerSocket : public igtl::ServerSocket {
 public:
  typedef AddressedServerSocket Self;
  typedef igtl::ServerSocket Superclass;
  typedef igtl::SmartPointer<Self> Pointer;
  igtlTypeMacro(AddressedServerSocket, igtl::ServerSocket);
  igtlNewMacro(AddressedServerSocket);

  /// Listens on address:port; returns where the kernel bound it. Throws std::runtime_error.
  std::string Listen(const std::string& address, int port) {
    const std::string where = address + ":" + std::to_string(port);
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) throw std::runtime_error("OpenIGTLink: cannot make a socket: " + std::string(std::strerror(errno)));
    const int yes = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    inet_pton(AF_INET, address.c_str(), &a.sin_addr);
    if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || listen(fd, 5) != 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      throw std::runtime_error("OpenIGTLink: cannot listen on " + where + ": " + why);
    }
    m_SocketDescriptor = fd;  // what WaitForConnection accepts on
    socklen_t size = sizeof a;
    getsockname(fd, reinterpret_cast<sockaddr*>(&a), &size);
    char text[INET_ADDRSTRLEN] = {};
    inet_ntop(AF_INET, &a.sin_addr, text, sizeof text);
    return std::string(text) + ":" + std::to_string(ntohs(a.sin_port));
  }

 protected:
  AddressedServerSocket() = default;
  ~AddressedServerSocket() override = default;
};

}  // namespace

NavigationBridge::NavigationBridge(const NavigationBridgeOptions& options)
    : options_(dds::Validated(options, "navigation bridge")),
      server_([&] {
        AddressedServerSocket::Pointer server = AddressedServerSocket::New();
        listening_on_ = server->Listen(options.bind_address, options.port);
        return igtl::ServerSocket::Pointer(server.GetPointer());
      }()),
      node_(dds::NamedNode(options.node, "octcal navigation bridge", "bridge")),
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
  spdlog::info("OpenIGTLink server listening on {}{}", listening_on_,
               options_.bind_address == "127.0.0.1" ? " (loopback only: --bind ADDRESS to serve another host)" : "");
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
