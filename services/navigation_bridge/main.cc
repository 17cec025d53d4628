// octcal-bridge: the OpenIGTLink navigation bridge.

#include <csignal>

#include "services/navigation_bridge/navigation_bridge.h"

int main(int argc, char** argv) {
  std::signal(SIGPIPE, SIG_IGN);  // a client that hangs up is a failed send, not a crash
  octcal::NavigationBridgeOptions o;
  CLI::App app(
      "Navigation bridge: an OpenIGTLink server that sends the robot←OCT transform (OctToRobot) and the "
      "live tip (NeedleTip) to 3D Slicer or any navigation software.",
      "octcal-bridge");
  octcal::dds::AddNodeOptions(app, &o.node);
  app.add_option("--bind", o.bind_address, "IPv4 address the OpenIGTLink server listens on (0.0.0.0: every interface)")
      ->capture_default_str();
  app.add_option("--port", o.port, "OpenIGTLink port")->check(CLI::Range(1, 65535))->capture_default_str();
  app.add_flag("--online-estimates", o.include_online_estimates, "Also send calibrations that are not yet complete");
  return octcal::dds::ServiceMain<octcal::NavigationBridge>(
      app, argc, argv, [&] { return std::make_unique<octcal::NavigationBridge>(o); });
}
