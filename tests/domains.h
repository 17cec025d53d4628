#pragma once

/// @file
/// The DDS domain of every test that starts participants, in one table. ctest runs tests in
/// parallel (-j2 in CI), and two tests on one domain see each other's samples (with DDS Security
/// too: every test's participants hold credentials of the same test CA), so every test, and
/// every case of a parameterised one, has a domain of its own; the static_assert below refuses
/// a table with an overlap. or_topology.sh's tests (domains 80 to 83: 80 and 82 in network
/// namespaces, their one-host references 81 and 83 on the host) run alone (RUN_SERIAL).

#include <array>
#include <utility>

namespace octcal::testing::domains {

// Unit tests of the services.
inline constexpr int kNavigationBridge = 64;
inline constexpr int kDistortionCorrection = 66;  ///< and 67
inline constexpr int kAcquisition = 68;
inline constexpr int kInPlaceVolume = 91;   ///< 91, 92, 93
inline constexpr int kCdrRepublisher = 94;  ///< and 95
inline constexpr int kDataSharingFiles = 97;
inline constexpr int kDeployProfiles = 98;

// End-to-end tests.
inline constexpr int kPipelineReplayed = 61;
inline constexpr int kPipelineSimulated = 62;
inline constexpr int kPipelineReplayedInTheOpen = 65;
inline constexpr int kPipelineNoVolumes = 63;
inline constexpr int kSecurity = 70;      ///< 70 to 74, one per case
inline constexpr int kReplay = 10;        ///< 10 to 15: tiny and small, live, replay and cut
inline constexpr int kKillRestart = 20;   ///< 20 to 24, one per victim
inline constexpr int kWriterLeaves = 30;  ///< 30 to 37, one per (leave, when)
inline constexpr int kLiveMode = 75;      ///< 75 to 77: lossless, reference, latest

/// [first, last] of each entry above.
inline constexpr std::array<std::pair<int, int>, 16> kRanges = {
    {{kNavigationBridge, kNavigationBridge},
     {kDistortionCorrection, kDistortionCorrection + 1},
     {kAcquisition, kAcquisition},
     {kInPlaceVolume, kInPlaceVolume + 2},
     {kCdrRepublisher, kCdrRepublisher + 1},
     {kDataSharingFiles, kDataSharingFiles},
     {kDeployProfiles, kDeployProfiles},
     {kPipelineReplayed, kPipelineReplayed},
     {kPipelineSimulated, kPipelineSimulated},
     {kPipelineReplayedInTheOpen, kPipelineReplayedInTheOpen},
     {kPipelineNoVolumes, kPipelineNoVolumes},
     {kSecurity, kSecurity + 4},
     {kReplay, kReplay + 5},
     {kKillRestart, kKillRestart + 4},
     {kWriterLeaves, kWriterLeaves + 7},
     {kLiveMode, kLiveMode + 2}}};

constexpr bool Disjoint() {
  for (std::size_t i = 0; i < kRanges.size(); ++i) {
    for (std::size_t j = i + 1; j < kRanges.size(); ++j) {
      if (kRanges[i].first <= kRanges[j].second && kRanges[j].first <= kRanges[i].second) return false;
    }
  }
  return true;
}
static_assert(Disjoint(), "two tests share a DDS domain");
constexpr bool BelowTheEphemeralPorts() {
  for (const auto& [first, last] : kRanges) {
    if (first < 1 || last > 100) return false;
  }
  return true;
}
// A domain's UDP ports are 7400 + 250 d + 0..249 (RTPS's defaults): up to domain 100 they stay
// below Linux's ephemeral ports (32768 and up), which other sockets take at random; a
// participant whose port is taken moves to another and is found late or never. Domain 0 is
// the command line's default.
static_assert(BelowTheEphemeralPorts(), "a test domain outside 1..100");

}  // namespace octcal::testing::domains
