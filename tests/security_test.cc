// DDS Security attacked as an attacker would (docs/security.md): real service processes on their
// own domains with the one-host credentials of the CTest fixture (OCTCAL_SECURITY_DIR), and
// octcal_intruder joining them with no certificate, with a valid identity but no right to
// write, without access control, with permissions signed by another CA, and with an expired
// certificate. Controls first show that the same intruder reads and forges freely where it
// may, so that every refusal below is the security's doing. Then a packet capture of a
// secured run over UDP holds no plaintext of the calibration that an unsecured run's does.

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "services/dds/topics.h"
#include "tests/domains.h"
#include "tests/process.h"

namespace octcal {
namespace {

namespace fs = std::filesystem;
using testing::Process;
using namespace std::chrono_literals;

const std::string kServices = OCTCAL_SERVICES_DIR;
const std::string kOctcal = OCTCAL_BINARY;
const std::string kIntruder = OCTCAL_INTRUDER;
const std::string kMakeCredentials = OCTCAL_MAKE_CREDENTIALS;
const std::string kProfiles = OCTCAL_PROFILES_FILE;
// What the attacker published: identity rotation, T = (11, 22, 33) mm.
const std::vector<double> kForgedT{11.0, 22.0, 33.0};

// The first JSON object line of a program's stdout.
nlohmann::json FirstJson(const std::string& out) {
  std::istringstream lines(out);
  for (std::string line; std::getline(lines, line);) {
    if (!line.empty() && line[0] == '{') return nlohmann::json::parse(line);
  }
  return nlohmann::json::object();
}

// Now + `offset` in UTC, formatted by strftime's `format`.
std::string Utc(std::chrono::seconds offset, const char* format) {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now() + offset);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char text[64];
  std::strftime(text, sizeof text, format, &tm);
  return text;
}

std::string Slurp(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class SecurityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const char* dir = std::getenv("OCTCAL_SECURITY_DIR");
    ASSERT_TRUE(dir && fs::is_regular_file(fs::path(dir) / "governance.smime"))
        << "OCTCAL_SECURITY_DIR must name the credentials of the CTest fixture security_credentials";
    credentials_ = dir;
    suite_ = testing::FreshTempDir("octcal_security_test");
    std::string out;
    ASSERT_EQ(testing::RunToEnd({kOctcal, "simulate", (suite_ / "run").string(), "--size", "tiny", "--seed", "5"},
                                (suite_ / "simulate").string(), &out),
              0);
    // A complete set of another's making, and an identity of the real CA that has expired.
    ASSERT_EQ(
        testing::RunToEnd({kMakeCredentials, "init", (suite_ / "rogue").string()}, (suite_ / "rogue").string(), &out),
        0);
    // Issued by the real CAs, in a copy of the credentials: the tests run in parallel processes,
    // and openssl's CA records are not for concurrent writers.
    issuer_ = suite_ / "issuer";
    fs::copy(credentials_, issuer_, fs::copy_options::recursive);
    // Valid from 50 to 10 minutes ago: within the CAs' validity (from an hour before the fixture
    // made them), over before the test runs.
    ASSERT_EQ(testing::RunToEnd({kMakeCredentials, "issue", issuer_.string(), "expired-estimation", "estimation",
                                 "--start", Utc(-50min, "%Y%m%d%H%M%SZ"), "--end", Utc(-10min, "%Y%m%d%H%M%SZ")},
                                (suite_ / "expired").string(), &out),
              0);
  }
  static void TearDownTestSuite() { fs::remove_all(suite_); }

  void SetUp() override {
    dir_ = suite_ / ::testing::UnitTest::GetInstance()->current_test_info()->name();
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (HasFailure()) testing::PrintStderrTails(processes_, names_);
  }

  Process& Start(std::vector<std::string> argv, const std::string& name) {
    processes_.push_back(std::make_unique<Process>(argv, (dir_ / (name + std::to_string(processes_.size()))).string()));
    names_.push_back(name);
    return *processes_.back();
  }
  // A service on this test's domain (extra arguments after its own).
  Process& Service(const std::string& binary, std::vector<std::string> args) {
    args.insert(args.begin(), kServices + "/" + binary);
    for (const std::string& a :
         {std::string("--domain"), std::to_string(domain_), std::string("--profile"), profile_}) {
      args.push_back(a);
    }
    return Start(args, binary);
  }
  // `octcal ARGS --domain D --profile P --json`: exit code, the first stdout line in *result.
  int Octcal(std::vector<std::string> args, nlohmann::json* result, const std::string& log) {
    args.insert(args.begin(), kOctcal);
    for (const std::string& a : {std::string("--domain"), std::to_string(domain_), std::string("--profile"), profile_,
                                 std::string("--json")}) {
      args.push_back(a);
    }
    std::string out;
    const int code = testing::RunToEnd(args, (dir_ / log).string(), &out);
    *result = FirstJson(out);
    return code;
  }
  // The replayed tiny run (pipeline_test's) on this test's domain; its complete calibration.
  nlohmann::json CalibratedPipeline(const std::vector<std::string>& security) {
    const std::string run = (suite_ / "run").string();
    auto with = [&](std::vector<std::string> args) {
      args.insert(args.end(), security.begin(), security.end());
      return args;
    };
    Service("octcal-estimation", with({}));
    Service("octcal-distortion", with({"--model", run + "/dataset.json"}));
    Service("octcal-tip-detection", with({}));
    Service("octcal-acquisition", with({"--dataset", run}));
    Service("octcal-robot", with({"--dataset", run}));
    nlohmann::json live;
    EXPECT_EQ(Octcal(with({"calibrate", "--live", "--trajectory", "dataset", "--timeout", "300"}), &live, "live"), 0)
        << live.dump();
    return live;
  }
  // octcal_intruder on this test's domain with `credentials` (flags and files); its report.
  nlohmann::json Intrude(const std::vector<std::string>& credentials, const std::string& log,
                         const std::vector<std::string>& prefix = {}) {
    std::vector<std::string> argv = prefix;
    for (const std::string& a : {kIntruder, std::string("--domain"), std::to_string(domain_), std::string("--profile"),
                                 profile_, std::string("--seconds"), std::string("5")}) {
      argv.push_back(a);
    }
    argv.insert(argv.end(), credentials.begin(), credentials.end());
    std::string out;
    EXPECT_EQ(testing::RunToEnd(argv, (dir_ / log).string(), &out, 60s), 0)
        << log << ": " << out << std::ifstream((dir_ / (log + ".err")).string()).rdbuf();
    return FirstJson(out);
  }
  // The intruder's files for identity NAME of `identity_dir` with the permissions files of
  // `permissions_dir` (its CA, governance and NAME's document); none when `permissions_dir` is empty.
  static std::vector<std::string> Files(const fs::path& identity_dir, const std::string& name,
                                        const fs::path& permissions_dir, const std::string& permissions_name) {
    std::vector<std::string> f{"--identity-ca", (identity_dir / "identity_ca.pem").string(),
                               "--cert",        (identity_dir / name / "cert.pem").string(),
                               "--key",         (identity_dir / name / "key.pem").string()};
    if (permissions_dir.empty()) return f;
    for (const std::string& a :
         {std::string("--permissions-ca"), (permissions_dir / "permissions_ca.pem").string(),
          std::string("--governance"), (permissions_dir / "governance.smime").string(), std::string("--permissions"),
          (permissions_dir / permissions_name / "permissions.smime").string()}) {
      f.push_back(a);
    }
    return f;
  }
  // Every topic of a report: nothing read, nothing matched either way.
  static void ExpectShutOut(const nlohmann::json& report, const std::string& who) {
    ASSERT_TRUE(report.contains("topics")) << who << ": " << report.dump();
    EXPECT_EQ(report.at("topics").size(), dds::kAllTopics.size()) << who;
    for (const auto& [topic, t] : report.at("topics").items()) {
      EXPECT_EQ(t.at("samples"), 0) << who << " read " << topic;
      EXPECT_EQ(t.at("matched_writers"), 0) << who << " matched a writer of " << topic;
      EXPECT_EQ(t.at("matched_readers"), 0) << who << " reached a reader of " << topic;
    }
  }
  static std::vector<double> TranslationOf(const nlohmann::json& calibration) {
    return calibration.at("translation_mm").get<std::vector<double>>();
  }

  static fs::path credentials_, suite_, issuer_;
  fs::path dir_;
  int domain_ = 0;
  std::string profile_ = kProfiles;
  std::vector<std::unique_ptr<Process>> processes_;
  std::vector<std::string> names_;
};
fs::path SecurityTest::credentials_, SecurityTest::suite_, SecurityTest::issuer_;

// The controls: in the open, one intruder reads what another forges and a navigation client
// takes the forged calibration for the run's result (the attack); secured, an intruder
// holding the estimation's identity and permissions is matched and heard. So the intruder can
// read and write whenever it is let, and what the next test refuses is the security's doing.
TEST_F(SecurityTest, ControlsTheIntruderReadsAndForgesWhereItIsLet) {
  domain_ = testing::domains::kSecurity;
  Process& listener =
      Start({kIntruder, "--domain", std::to_string(domain_), "--seconds", "8", "--read-only"}, "listener");
  Process& echo = Start({kOctcal, "echo", "octcal/calibration/result", "--no-security", "--domain",
                         std::to_string(domain_), "--count", "1", "--timeout", "20"},
                        "open echo");
  const nlohmann::json forger = Intrude({}, "open forger");
  ASSERT_EQ(echo.WaitFor(20s).value_or(-1), 0) << echo.Stderr();
  const nlohmann::json heard = FirstJson(echo.Stdout());
  EXPECT_EQ(TranslationOf(heard), kForgedT);
  ASSERT_EQ(listener.WaitFor(20s).value_or(-1), 0);
  const nlohmann::json listened = FirstJson(listener.Stdout());
  EXPECT_GT(listened.at("topics").at("octcal/calibration/result").at("samples"), 0) << listened.dump();
  EXPECT_GT(forger.at("topics").at("octcal/robot/state").at("matched_readers"), 0) << forger.dump();

  domain_ = testing::domains::kSecurity + 1;
  Process& navigation = Start({kOctcal, "echo", "octcal/calibration/result", "--security-role", "navigation",
                               "--domain", std::to_string(domain_), "--count", "1", "--timeout", "20"},
                              "secured echo");
  const nlohmann::json permitted = Intrude(Files(credentials_, "estimation", credentials_, "estimation"), "permitted");
  ASSERT_EQ(navigation.WaitFor(20s).value_or(-1), 0) << navigation.Stderr();
  EXPECT_EQ(TranslationOf(FirstJson(navigation.Stdout())), kForgedT);
  EXPECT_EQ(permitted.at("topics").at("octcal/calibration/result").at("writer"), "ok");
  EXPECT_EQ(permitted.at("topics").at("octcal/robot/state").at("writer"), "refused") << "estimation may not write it";
}

// The secured pipeline calibrates; then five intruders try to read it and to forge the
// calibration and the robot state. None reads a sample or reaches an endpoint of the pipeline,
// the one with a valid read-only identity cannot even create its writers, and a navigation
// client watching all along receives the true calibration only.
TEST_F(SecurityTest, SecuredPipelineShutsOutEveryIntruder) {
  domain_ = testing::domains::kSecurity + 2;
  const nlohmann::json live = CalibratedPipeline({});
  ASSERT_EQ(live.value("status", ""), "ok");
  Process& navigation = Start({kOctcal, "echo", "octcal/calibration/result", "--security-role", "navigation",
                               "--domain", std::to_string(domain_), "--profile", profile_, "--timeout", "120"},
                              "navigation");

  // No certificate at all.
  ExpectShutOut(Intrude({}, "no certificate"), "no certificate");
  // The navigation client's valid identity and permissions: it may read the calibration, and
  // Fast DDS refuses it the writers its permissions do not grant.
  const nlohmann::json reader =
      Intrude(Files(credentials_, "navigation", credentials_, "navigation"), "read-only identity");
  ASSERT_EQ(reader.value("participant", ""), "ok") << reader.dump();
  EXPECT_GT(reader.at("topics").at("octcal/calibration/result").at("samples"), 0)
      << "a valid identity reads what it may";
  for (const char* topic : {"octcal/robot/state", "octcal/calibration/result", "octcal/calibration/control"}) {
    EXPECT_EQ(reader.at("topics").at(topic).at("writer"), "refused") << topic;
    EXPECT_EQ(reader.at("topics").at(topic).at("matched_readers"), 0) << topic;
  }
  EXPECT_EQ(reader.at("topics").at("octcal/oct/volume").at("reader"), "refused") << "volumes are not navigation's";
  // The same identity without the access-control plugin (no permissions to show): its writers
  // exist locally, the pipeline refuses the participant.
  ExpectShutOut(Intrude(Files(credentials_, "navigation", "", ""), "no access control"), "no access control");
  // The estimation's identity with permissions for its subject signed by another CA (and a
  // governance of that CA's): valid on its own, refused by the pipeline.
  const nlohmann::json rogue =
      Intrude(Files(credentials_, "estimation", suite_ / "rogue", "estimation"), "rogue permissions");
  ASSERT_EQ(rogue.value("participant", ""), "ok") << "locally valid: " << rogue.dump();
  ExpectShutOut(rogue, "rogue permissions");
  // An identity of the real CA that expired 10 minutes ago, run on a clock set back to when it
  // was valid (libfaketime, 30 minutes), so that only the pipeline's check can refuse it.
  const nlohmann::json expired = Intrude(
      Files(issuer_, "expired-estimation", issuer_, "expired-estimation"), "expired",
      {"/usr/bin/env", "FAKETIME_DONT_FAKE_MONOTONIC=1", "faketime", "-m", Utc(-30min, "%Y-%m-%d %H:%M:%S UTC")});
  ASSERT_EQ(expired.value("participant", ""), "ok") << "valid on its own clock: " << expired.dump();
  ExpectShutOut(expired, "expired certificate");
  // On the real clock Fast DDS refuses to create it at all.
  EXPECT_EQ(Intrude(Files(issuer_, "expired-estimation", issuer_, "expired-estimation"), "expired, real clock")
                .value("participant", ""),
            "refused");

  navigation.Signal(SIGINT);
  ASSERT_EQ(navigation.WaitFor(2000ms).value_or(-1), 0) << navigation.Stderr();
  std::istringstream lines(navigation.Stdout());
  int calibrations = 0;
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] != '{') continue;
    ++calibrations;
    EXPECT_EQ(TranslationOf(nlohmann::json::parse(line)), TranslationOf(live)) << "navigation received " << line;
  }
  EXPECT_GE(calibrations, 1);
}

// The profiles with data sharing off on every endpoint (their one transport is UDP: every
// sample then crosses the loopback interface as a datagram), and tcpdump on that interface: the bytes of the
// calibration's translation (three little-endian doubles, as CDR puts them) are in the capture of an unsecured run and
// in no datagram of a secured one.
TEST_F(SecurityTest, CaptureOfASecuredRunHoldsNoPlaintextCalibration) {
  std::string xml = Slurp(kProfiles);
  // Data sharing off on every endpoint: the profiles leave it at Fast DDS's default (AUTO) on the
  // small topics, and their bounded types then went through /dev/shm between the open run's
  // processes (the open capture held no calibration: the search was blind).
  xml = std::regex_replace(xml, std::regex("<data_sharing><kind>[A-Z]+</kind></data_sharing>"), "");
  std::size_t endpoints = 0;
  for (std::size_t at; (at = xml.find("<qos>\n")) != std::string::npos; ++endpoints) {
    xml.replace(at, 6, "<qos><data_sharing><kind>OFF</kind></data_sharing>\n");
  }
  std::size_t profiles = 0;
  for (const std::string tag : {"<data_writer profile_name=", "<data_reader profile_name="}) {
    for (std::size_t at = 0; (at = xml.find(tag, at)) != std::string::npos; ++at) ++profiles;
  }
  ASSERT_EQ(endpoints, profiles) << "an endpoint profile whose QoS did not get data sharing off";
  profile_ = (dir_ / "udp_only.xml").string();
  std::ofstream(profile_) << xml;

  auto captured = [&](int domain, const std::vector<std::string>& security, const std::string& name) {
    domain_ = domain;
    const fs::path pcap = dir_ / (name + ".pcap");
    Process& tcpdump = Start({"/usr/bin/tcpdump", "-i", "lo", "-U", "-n", "-B", "131072", "-w", pcap.string(), "udp"},
                             "tcpdump " + name);
    for (int i = 0; i < 100 && tcpdump.Stderr().find("listening on") == std::string::npos; ++i)
      std::this_thread::sleep_for(50ms);
    EXPECT_NE(tcpdump.Stderr().find("listening on"), std::string::npos)
        << "tcpdump did not start: " << tcpdump.Stderr();
    const nlohmann::json live = CalibratedPipeline(security);
    // (A 128 MiB kernel buffer: a run's burst of volume datagrams, some 30 MB at tiny size,
    // overran the default 2 MiB one.) The late navigation client gets the durable calibration
    // over the loopback too.
    nlohmann::json late;
    std::vector<std::string> echo{"echo", "octcal/calibration/result", "--count", "1", "--timeout", "20"};
    echo.insert(echo.end(), security.begin(), security.end());
    EXPECT_EQ(Octcal(echo, &late, "late " + name), 0);
    std::this_thread::sleep_for(500ms);
    tcpdump.Signal(SIGINT);
    EXPECT_EQ(tcpdump.WaitFor(5000ms).value_or(-1), 0) << tcpdump.Stderr();
    // A datagram the kernel dropped is one the search below never sees.
    EXPECT_NE(("\n" + tcpdump.Stderr()).find("\n0 packets dropped by kernel"), std::string::npos)
        << name << ": " << tcpdump.Stderr();
    for (auto& p : processes_) {
      if (p->Running()) p->Signal(SIGINT);
    }
    for (auto& p : processes_) p->WaitFor(2000ms);
    std::string needle(24, '\0');
    const std::vector<double> T = TranslationOf(live);
    std::memcpy(needle.data(), T.data(), 24);  // x86-64 and CDR here: little-endian
    const std::string bytes = Slurp(pcap);
    std::cout << name << ": " << bytes.size() << " bytes captured\n";
    EXPECT_GT(bytes.size(), 100000u) << "hardly anything went over the loopback: the profile is not UDP-only";
    return bytes.find(needle) != std::string::npos;
  };
  EXPECT_TRUE(captured(testing::domains::kSecurity + 4, {"--no-security"}, "open"))
      << "the unsecured calibration must be visible, else the search is blind";
  EXPECT_FALSE(captured(testing::domains::kSecurity + 3, {}, "secured"))
      << "plaintext calibration in a secured run's datagrams";
}

}  // namespace
}  // namespace octcal
