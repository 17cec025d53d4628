// DDS volume transport between two hosts (docs/performance.md): full-size
// volumes (64 MiB) through the volume profile over the network, and, as its yardstick, the raw
// TCP throughput of the same link measured by this same program. One process sends, another
// receives; the receiver prints one JSON line. tools/bench/netns-bench.sh runs the four in two
// network namespaces joined by a veth pair.
//
//   octcal_net_bench tcp-receive --port 7411 --volumes 20
//   octcal_net_bench tcp-send --peer 10.77.0.2 --port 7411 --volumes 20
//   octcal_net_bench dds-receive --profile P.xml --volumes 20
//   octcal_net_bench dds-send --profile P.xml --volumes 20
//
// Throughput is measured at the receiver from the first volume's arrival to the last's, so
// connection set-up and discovery are left out of both.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "octcalPubSubTypes.h"
#include "services/dds/in_place_volume.h"
#include "services/dds/node.h"
#include "services/dds/topic_types.h"
#include "services/dds/topics.h"
#include "tools/bench/volume_sample.h"

namespace octcal {
namespace {

using Clock = std::chrono::steady_clock;

struct Args {
  std::string peer = "127.0.0.1";
  int port = 7411;
  int volumes = 20;
  double timeout_s = 120.0;
  dds::NodeOptions node;
};

void Report(const std::string& mode, int received, int expected, Clock::time_point first, Clock::time_point last) {
  const double seconds = std::chrono::duration<double>(last - first).count();
  // Between the first arrival and the last, received − 1 volumes came in.
  const double mib_per_s = received > 1 && seconds > 0 ? (received - 1) * (kVolumeBytes / 1048576.0) / seconds : 0.0;
  std::printf("%s\n", nlohmann::json{{"mode", mode},
                                     {"volumes", received},
                                     {"lost", expected - received},
                                     {"seconds", seconds},
                                     {"MiB_per_s", mib_per_s},
                                     {"volumes_per_s", seconds > 0 ? (received - 1) / seconds : 0.0}}
                          .dump()
                          .c_str());
}

int Check(int result, const char* what) {
  if (result < 0) throw std::runtime_error(std::string(what) + ": " + std::strerror(errno));
  return result;
}

void TcpReceive(const Args& a) {
  const int listener = Check(socket(AF_INET, SOCK_STREAM, 0), "socket");
  const int yes = 1;
  setsockopt(listener, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(a.port));
  address.sin_addr.s_addr = INADDR_ANY;
  Check(bind(listener, reinterpret_cast<sockaddr*>(&address), sizeof address), "bind");
  Check(listen(listener, 1), "listen");
  const int s = Check(accept(listener, nullptr, nullptr), "accept");
  std::vector<char> volume(kVolumeBytes);
  int received = 0;
  Clock::time_point first, last;
  for (; received < a.volumes; ++received) {
    std::size_t got = 0;
    while (got < kVolumeBytes) {
      const ssize_t n = recv(s, volume.data() + got, kVolumeBytes - got, 0);
      if (n <= 0) break;
      got += static_cast<std::size_t>(n);
    }
    if (got < kVolumeBytes) break;
    last = Clock::now();
    if (received == 0) first = last;
  }
  close(s);
  close(listener);
  Report("tcp", received, a.volumes, first, last);
}

void TcpSend(const Args& a) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(a.port));
  if (inet_pton(AF_INET, a.peer.c_str(), &address.sin_addr) != 1)
    throw std::runtime_error("--peer " + a.peer + ": not an IPv4 address");
  const int s = Check(socket(AF_INET, SOCK_STREAM, 0), "socket");
  const auto deadline = Clock::now() + std::chrono::duration<double>(a.timeout_s);
  while (connect(s, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
    if (Clock::now() > deadline) throw std::runtime_error("cannot connect to " + a.peer + ":" + std::to_string(a.port));
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const std::vector<char> volume(kVolumeBytes, 7);
  for (int v = 0; v < a.volumes; ++v) {
    std::size_t sent = 0;
    while (sent < kVolumeBytes)
      sent += static_cast<std::size_t>(
          Check(static_cast<int>(send(s, volume.data() + sent, kVolumeBytes - sent, 0)), "send"));
  }
  close(s);
}

// Reads the volumes in place in the reader's history, as the tip detection does.
void DdsReceive(const Args& a) {
  dds::Node node(a.node);
  dds::InPlaceVolumeReader reader(node, dds::kVolume);
  int received = 0;
  Clock::time_point first, last;
  const auto deadline =
      Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(a.timeout_s));
  while (received < a.volumes && Clock::now() < deadline) {
    const auto v = reader.TakeNext(std::chrono::milliseconds(100));
    if (!v || v->View().byte_size() != kVolumeBytes) continue;
    last = Clock::now();
    if (received++ == 0) first = last;
  }
  Report("dds", received, a.volumes, first, last);
}

void DdsSend(const Args& a) {
  dds::Node node(a.node);
  dds::Writer<dds::OctVolumeTypeSupport> writer(node, dds::kVolume);
  if (!writer.WaitForReaders(1, std::chrono::milliseconds(static_cast<long>(1000 * a.timeout_s)))) {
    throw std::runtime_error("no reader of " + std::string(dds::kVolume.name) + " matched");
  }
  msg::OctVolume sample = FullSizeVolumeSample();
  for (int v = 0; v < a.volumes; ++v) {
    sample.header().move_id(static_cast<std::uint32_t>(v));
    if (!writer.WriteWithin(
            sample,
            std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(a.timeout_s)),
            std::chrono::milliseconds(1))) {
      throw std::runtime_error("the reader took no volume for " + std::to_string(a.timeout_s) + " s");
    }
  }
  writer.WaitForAcknowledgments(std::chrono::milliseconds(static_cast<long>(1000 * a.timeout_s)));
}

}  // namespace
}  // namespace octcal

int main(int argc, char** argv) {
  octcal::Args a;
  CLI::App app("Volume transport between two hosts: raw TCP and DDS, sender and receiver", "octcal_net_bench");
  app.require_subcommand(1);
  auto common = [&](CLI::App* c) {
    c->add_option("--volumes", a.volumes, "Volumes to send (64 MiB each)")
        ->check(CLI::Range(2, 100000))
        ->capture_default_str();
    c->add_option("--timeout", a.timeout_s, "Seconds to wait for the peer and the volumes")->capture_default_str();
  };
  CLI::App* tcp_receive = app.add_subcommand("tcp-receive", "Receive volumes over one TCP connection; print the rate");
  CLI::App* tcp_send = app.add_subcommand("tcp-send", "Send volumes over one TCP connection");
  CLI::App* dds_receive = app.add_subcommand("dds-receive", "Receive volumes on octcal/oct/volume; print the rate");
  CLI::App* dds_send = app.add_subcommand("dds-send", "Send volumes on octcal/oct/volume");
  for (CLI::App* c : {tcp_receive, tcp_send, dds_receive, dds_send}) common(c);
  for (CLI::App* c : {tcp_receive, tcp_send}) c->add_option("--port", a.port, "TCP port")->capture_default_str();
  tcp_send->add_option("--peer", a.peer, "Receiver's IPv4 address")->capture_default_str();
  for (CLI::App* c : {dds_receive, dds_send}) {
    c->add_option("--profile", a.node.profiles_file, "Fast DDS XML profiles")->check(CLI::ExistingFile);
    c->add_option("--domain", a.node.domain_id, "DDS domain")->check(CLI::Range(0, 232))->capture_default_str();
    c->add_option("--security-dir", a.node.security_dir, "DDS Security credentials (default: $OCTCAL_SECURITY_DIR)");
    c->add_flag(
        "--no-security", [&a](std::int64_t) { a.node.security = false; }, "Without DDS Security");
  }
  // The identities of the OCT host's acquisition and of the segmentation workstation's detection.
  dds_send->final_callback([&a] { a.node.security_role = "acquisition"; });
  dds_receive->final_callback([&a] { a.node.security_role = "tip-detection"; });
  CLI11_PARSE(app, argc, argv);
  try {
    if (*tcp_receive) octcal::TcpReceive(a);
    if (*tcp_send) octcal::TcpSend(a);
    if (*dds_receive) octcal::DdsReceive(a);
    if (*dds_send) octcal::DdsSend(a);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "octcal_net_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
