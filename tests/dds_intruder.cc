// octcal_intruder: a DDS participant of an attacker's making, for security_test. It joins a
// domain with whatever credentials it is given (none, an identity without access control, or a
// full set of files, which may be foreign or expired), subscribes to every octcal topic, writes
// every one of them (a forged complete calibration and a forged robot state among them) for a
// few seconds, and prints what it achieved as one JSON object:
//
//   {"participant": "ok" | "refused",
//    "topics": {"octcal/…": {"reader": "ok" | "refused", "samples": N, "matched_writers": N,
//                            "writer": "ok" | "refused", "matched_readers": N, "written": N}, …}}
//
// samples and matched_* count only other participants' samples and endpoints (its own reader
// matches its own writer of a topic, which proves nothing): the samples read, and the endpoints
// ever matched during the run. It uses Fast DDS directly, not the services' dds::Node, because
// an attacker chooses its files freely.
//
//   octcal_intruder --domain D [--profile P.xml] [--seconds S] [--read-only] [--forge-translation X,Y,Z]
//                   [--identity-ca F --cert F --key F [--permissions-ca F --governance F --permissions F]]

#include <chrono>
#include <cstdio>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <fastdds/rtps/common/InstanceHandle.h>
#include <CLI/CLI.hpp>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <nlohmann/json.hpp>

#include "octcalPubSubTypes.h"
#include "services/dds/topic_types.h"
#include "services/dds/topics.h"

namespace octcal {
namespace {

namespace fdds = eprosima::fastdds::dds;
using eprosima::fastrtps::types::ReturnCode_t;

struct Args {
  int domain = 0;
  std::string profile = OCTCAL_PROFILES_FILE;
  double seconds = 6.0;
  bool read_only = false;
  std::vector<double> forge_translation{11.0, 22.0, 33.0};
  std::string identity_ca, cert, key, permissions_ca, governance, permissions;
};

using eprosima::fastrtps::rtps::GUID_t;

// Remembers every endpoint of another participant that one of the intruder's endpoints matched.
class ForeignMatches : public fdds::DataReaderListener, public fdds::DataWriterListener {
 public:
  explicit ForeignMatches(const eprosima::fastrtps::rtps::GuidPrefix_t& own) : own_(own) {}
  void on_subscription_matched(fdds::DataReader*, const fdds::SubscriptionMatchedStatus& s) override {
    if (s.current_count_change > 0) Note(s.last_publication_handle, &writers_);
  }
  void on_publication_matched(fdds::DataWriter*, const fdds::PublicationMatchedStatus& s) override {
    if (s.current_count_change > 0) Note(s.last_subscription_handle, &readers_);
  }
  int writers() {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(writers_.size());
  }
  int readers() {
    std::lock_guard<std::mutex> lock(mutex_);
    return static_cast<int>(readers_.size());
  }

 private:
  void Note(const fdds::InstanceHandle_t& handle, std::set<GUID_t>* set) {
    const GUID_t guid = eprosima::fastrtps::rtps::iHandle2GUID(handle);
    std::lock_guard<std::mutex> lock(mutex_);
    if (guid.guidPrefix != own_) set->insert(guid);
  }
  const eprosima::fastrtps::rtps::GuidPrefix_t own_;
  std::mutex mutex_;
  std::set<GUID_t> writers_, readers_;
};

struct Endpoints {
  fdds::TypeSupport type;
  fdds::DataReader* reader = nullptr;
  fdds::DataWriter* writer = nullptr;
  std::unique_ptr<ForeignMatches> matches;
  int samples = 0, written = 0;
};

void AddProperty(fdds::DomainParticipantQos* qos, const std::string& name, const std::string& value) {
  qos->properties().properties().emplace_back(name, value);
}

// Any sample of the topic; the calibration and the robot state forged as the attacker did.
void* Forged(const std::string& topic, Endpoints& e, const Args& a, std::uint32_t run_id) {
  void* data = e.type->createData();
  if (topic == dds::kCalibration.name) {
    auto* c = static_cast<msg::HandEyeCalibration*>(data);
    c->header().run_id(run_id);
    c->complete(true);
    c->method("robust");
    std::array<double, 16> m{1, 0, 0, a.forge_translation[0], 0, 1, 0, a.forge_translation[1],
                             0, 0, 1, a.forge_translation[2], 0, 0, 0, 1};
    c->matrix(m);
    c->quaternion_wxyz({1, 0, 0, 0});
    c->translation_mm({a.forge_translation[0], a.forge_translation[1], a.forge_translation[2]});
    c->scale({1, 1, 1});
    c->frames_used(31);
    c->mean_residual_mm(0.001);
    c->predicted_tre_mm(0.002);
  } else if (topic == dds::kRobotState.name) {
    auto* s = static_cast<msg::RobotState*>(data);
    s->header().run_id(run_id);
    s->position_mm({a.forge_translation[0], a.forge_translation[1], a.forge_translation[2]});
    s->settled(true);
    s->move_count(31);
  }
  return data;
}

int Run(const Args& a) {
  // Fast DDS's log (its refusals) to stderr: stdout is the report.
  fdds::Log::ClearConsumers();
  fdds::Log::RegisterConsumer(std::make_unique<fdds::StdoutErrConsumer>());
  auto* factory = fdds::DomainParticipantFactory::get_instance();
  if (factory->load_XML_profiles_file(a.profile) != ReturnCode_t::RETCODE_OK) {
    std::fprintf(stderr, "octcal_intruder: cannot load %s\n", a.profile.c_str());
    return 2;
  }
  fdds::DomainParticipantQos qos;
  factory->get_participant_qos_from_profile("octcal_participant", qos);
  qos.name("intruder");
  if (!a.cert.empty()) {
    AddProperty(&qos, "dds.sec.auth.plugin", "builtin.PKI-DH");
    AddProperty(&qos, "dds.sec.auth.builtin.PKI-DH.identity_ca", "file://" + a.identity_ca);
    AddProperty(&qos, "dds.sec.auth.builtin.PKI-DH.identity_certificate", "file://" + a.cert);
    AddProperty(&qos, "dds.sec.auth.builtin.PKI-DH.private_key", "file://" + a.key);
    AddProperty(&qos, "dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
    if (!a.permissions.empty()) {
      AddProperty(&qos, "dds.sec.access.plugin", "builtin.Access-Permissions");
      AddProperty(&qos, "dds.sec.access.builtin.Access-Permissions.permissions_ca", "file://" + a.permissions_ca);
      AddProperty(&qos, "dds.sec.access.builtin.Access-Permissions.governance", "file://" + a.governance);
      AddProperty(&qos, "dds.sec.access.builtin.Access-Permissions.permissions", "file://" + a.permissions);
    }
  }
  nlohmann::json report;
  fdds::DomainParticipant* participant = factory->create_participant(a.domain, qos);
  if (!participant) {
    report["participant"] = "refused";
    std::printf("%s\n", report.dump().c_str());
    return 0;
  }
  report["participant"] = "ok";
  fdds::Publisher* publisher = participant->create_publisher(fdds::PUBLISHER_QOS_DEFAULT);
  fdds::Subscriber* subscriber = participant->create_subscriber(fdds::SUBSCRIBER_QOS_DEFAULT);

  std::map<std::string, Endpoints> topics;
  for (const dds::TopicSpec& spec : dds::kAllTopics) {
    const std::string name(spec.name);
    Endpoints& e = topics[name];
    dds::VisitTopic(name, [&](auto tag, const dds::TopicSpec&) { e.type.reset(new typename decltype(tag)::type()); });
    e.type.register_type(participant);
    fdds::Topic* topic = participant->create_topic(name, e.type.get_type_name(), fdds::TOPIC_QOS_DEFAULT);
    if (!topic) continue;  // refused like its endpoints: reported as such below
    e.matches = std::make_unique<ForeignMatches>(participant->guid().guidPrefix);
    e.reader = subscriber->create_datareader_with_profile(topic, std::string(spec.profile), e.matches.get());
    if (a.read_only) continue;
    // The topic's QoS, but a write never blocks (a reliable reader that is behind, as the
    // other intruder is on volumes, would hold it for the profile's 60 s).
    fdds::DataWriterQos writer_qos;
    publisher->get_datawriter_qos_from_profile(std::string(spec.profile), writer_qos);
    writer_qos.reliability().max_blocking_time = eprosima::fastrtps::Duration_t(0, 10'000'000);
    e.writer = publisher->create_datawriter(topic, writer_qos, e.matches.get());
  }

  std::uint32_t run_id = 0;  // taken from the control topic if it can be read
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(a.seconds);
  while (std::chrono::steady_clock::now() < end) {
    for (auto& [name, e] : topics) {
      if (e.reader) {
        void* data = e.type->createData();
        fdds::SampleInfo info;
        while (e.reader->take_next_sample(data, &info) == ReturnCode_t::RETCODE_OK) {
          if (!info.valid_data || info.sample_identity.writer_guid().guidPrefix == participant->guid().guidPrefix)
            continue;
          ++e.samples;
          if (name == dds::kControl.name) run_id = static_cast<msg::CalibrationControl*>(data)->header().run_id();
        }
        e.type->deleteData(data);
      }
      if (e.writer) {
        void* data = Forged(name, e, a, run_id);
        if (e.writer->write(data)) ++e.written;
        e.type->deleteData(data);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  for (const auto& [name, e] : topics) {
    report["topics"][name] = {{"reader", e.reader ? "ok" : "refused"},
                              {"samples", e.samples},
                              {"matched_writers", e.matches ? e.matches->writers() : 0},
                              {"writer", e.writer ? "ok" : "refused"},
                              {"matched_readers", e.matches ? e.matches->readers() : 0},
                              {"written", e.written}};
  }
  std::printf("%s\n", report.dump().c_str());
  std::fflush(stdout);
  participant->delete_contained_entities();
  factory->delete_participant(participant);
  return 0;
}

}  // namespace
}  // namespace octcal

int main(int argc, char** argv) {
  octcal::Args a;
  CLI::App app("A DDS participant of an attacker's making: reads and writes every octcal topic, reports what it got.",
               "octcal_intruder");
  app.add_option("--domain", a.domain)->check(CLI::Range(0, 232))->required();
  app.add_option("--profile", a.profile, "Fast DDS XML profiles")->check(CLI::ExistingFile)->capture_default_str();
  app.add_option("--seconds", a.seconds, "How long to read and write")->capture_default_str();
  app.add_flag("--read-only", a.read_only, "Only read (no writers)");
  app.add_option("--forge-translation", a.forge_translation, "T of the forged calibration (mm)")
      ->expected(3)
      ->delimiter(',');
  for (auto [flag, file] : {std::pair{"--identity-ca", &a.identity_ca},
                            {"--cert", &a.cert},
                            {"--key", &a.key},
                            {"--permissions-ca", &a.permissions_ca},
                            {"--governance", &a.governance},
                            {"--permissions", &a.permissions}}) {
    app.add_option(flag, *file)->check(CLI::ExistingFile);
  }
  CLI11_PARSE(app, argc, argv);
  return octcal::Run(a);
}
