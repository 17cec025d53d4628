#include "services/dds/node.h"
#include "services/dds/topic_types.h"

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>

#include "services/dds/log.h"

namespace octcal::dds {
namespace {

using eprosima::fastdds::dds::DomainParticipantFactory;
using eprosima::fastrtps::types::ReturnCode_t;

constexpr const char* kParticipantProfile = "octcal_participant";

// Fast DDS keeps loaded profiles in a process-wide registry: load each file once.
void LoadProfiles(const std::string& file) {
  static std::mutex mutex;
  static std::string loaded;
  std::lock_guard<std::mutex> lock(mutex);
  if (file.empty() || file == loaded) return;
  if (!std::filesystem::is_regular_file(file)) throw std::runtime_error("profiles file " + file + " does not exist");
  if (DomainParticipantFactory::get_instance()->load_XML_profiles_file(file) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("profiles file " + file + ": Fast DDS cannot load it (see its log above)");
  }
  loaded = file;
}

// The files of `role` in a credentials folder made by deploy/security/make-credentials.sh, as
// the properties of Fast DDS 2.9's builtin security plugins. Throws when one is missing.
void AddSecurityProperties(const std::string& dir, const std::string& role,
                           eprosima::fastrtps::rtps::PropertyPolicy* properties) {
  if (role.empty()) throw std::runtime_error("DDS Security: no role given for this participant");
  const std::string role_dir = dir + "/" + role;
  auto file = [&](const std::string& path) {
    // The plugins read file://PATH (a relative PATH from the working directory: made absolute).
    if (std::filesystem::is_regular_file(path)) return "file://" + std::filesystem::absolute(path).string();
    throw std::runtime_error(
        "DDS Security: " + path + " does not exist" +
        (std::filesystem::is_directory(dir)
             ? " (an incomplete credentials folder: make it afresh with deploy/security/make-credentials.sh init " +
                   dir + ", or add this identity with make-credentials.sh issue " + dir + " " + role + " " + role + ")"
             : " (no credentials folder " + dir + ": make one with deploy/security/make-credentials.sh init " + dir +
                   ", or run in the open with --no-security)"));
  };
  const std::pair<const char*, std::string> values[] = {
      {"dds.sec.auth.plugin", "builtin.PKI-DH"},
      {"dds.sec.auth.builtin.PKI-DH.identity_ca", file(dir + "/identity_ca.pem")},
      {"dds.sec.auth.builtin.PKI-DH.identity_certificate", file(role_dir + "/cert.pem")},
      {"dds.sec.auth.builtin.PKI-DH.private_key", file(role_dir + "/key.pem")},
      {"dds.sec.access.plugin", "builtin.Access-Permissions"},
      {"dds.sec.access.builtin.Access-Permissions.permissions_ca", file(dir + "/permissions_ca.pem")},
      {"dds.sec.access.builtin.Access-Permissions.governance", file(dir + "/governance.smime")},
      {"dds.sec.access.builtin.Access-Permissions.permissions", file(role_dir + "/permissions.smime")},
      {"dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC"},
  };
  for (const auto& [name, value] : values) properties->properties().emplace_back(name, value);
}

// The profiles installed beside the program (bin/../share/octcal/deploy/), else the source tree's.
std::string DefaultProfilesFile() {
  std::error_code error;
  const std::filesystem::path program = std::filesystem::read_symlink("/proc/self/exe", error);
  if (!error) {
    const std::filesystem::path installed =
        program.parent_path().parent_path() / "share" / "octcal" / "deploy" / "fastdds_profiles.xml";
    if (std::filesystem::is_regular_file(installed)) return installed.string();
  }
  return OCTCAL_DEFAULT_PROFILES_FILE;
}

}  // namespace

bool SecurityInUse(const NodeOptions& options, std::string* why) {
  const char* env = std::getenv("OCTCAL_SECURITY");
  const std::string value = env ? env : "";
  if (!value.empty() && value != "on" && value != "off") {
    throw std::invalid_argument("OCTCAL_SECURITY is \"" + value + "\": on or off");
  }
  if (!options.security) {
    if (why) *why = "--no-security";
    return false;
  }
  if (value == "off") {
    if (why) *why = "OCTCAL_SECURITY=off";
    return false;
  }
  return true;
}

std::string SecurityDirInUse(const NodeOptions& options) {
  if (!options.security_dir.empty()) return options.security_dir;
  if (const char* env = std::getenv("OCTCAL_SECURITY_DIR"); env && *env) return env;
  return OCTCAL_DEFAULT_SECURITY_DIR;
}

bool NodeOptions::IsValid(std::string* error) const {
  // DDS domain ids map to UDP ports; the RTPS port formula leaves 0–232 usable.
  if (domain_id < 0 || domain_id > 232) {
    if (error) *error = "domain id " + std::to_string(domain_id) + " is outside [0, 232]";
    return false;
  }
  return true;
}

void DeliverBetweenParticipantsAsBetweenProcesses() {
  eprosima::fastrtps::LibrarySettingsAttributes settings;
  settings.intraprocess_delivery = eprosima::fastrtps::INTRAPROCESS_OFF;
  eprosima::fastrtps::xmlparser::XMLProfileManager::library_settings(settings);
}

std::string ProfilesFileInUse(const NodeOptions& options) {
  if (!options.profiles_file.empty()) return options.profiles_file;
  if (const char* env = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE"); env && *env) return env;
  return DefaultProfilesFile();
}

Node::Node(const NodeOptions& options, eprosima::fastdds::dds::DomainParticipantListener* listener)
    : options_(options) {
  // Fast DDS logs to stdout, which is for results (the command line's JSON): its warnings and
  // errors (the security plugins' refusals among them) go to stderr instead.
  static std::once_flag log_to_stderr;
  std::call_once(log_to_stderr, [] {
    eprosima::fastdds::dds::Log::ClearConsumers();
    eprosima::fastdds::dds::Log::RegisterConsumer(std::make_unique<eprosima::fastdds::dds::StdoutErrConsumer>());
  });
  std::string error;
  if (!options.IsValid(&error)) throw std::runtime_error("node options: " + error);
  if (const int removed = RemoveDeadDataSharingFiles()) {
    Log().info("removed {} data-sharing file(s) of killed processes from /dev/shm", removed);
  }
  const std::string file = ProfilesFileInUse(options);
  // Fast DDS reads the environment's file by itself (load_profiles); load only what it would not.
  auto* factory = DomainParticipantFactory::get_instance();
  const char* env = std::getenv("FASTRTPS_DEFAULT_PROFILES_FILE");
  if (env && file == env) {
    if (factory->load_profiles() != ReturnCode_t::RETCODE_OK) {
      throw std::runtime_error("profiles file " + file + " (FASTRTPS_DEFAULT_PROFILES_FILE): Fast DDS cannot load it");
    }
  } else {
    LoadProfiles(file);
  }

  eprosima::fastdds::dds::DomainParticipantQos qos;
  const std::string profile = kParticipantProfile;
  if (factory->get_participant_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("profiles file " + file + " has no participant profile \"" + profile + "\"");
  }
  qos.name(options.name);
  std::string why_off;
  const bool secure = SecurityInUse(options, &why_off);
  const std::string security_dir = SecurityDirInUse(options);
  if (secure) {
    AddSecurityProperties(security_dir, options.security_role, &qos.properties());
    Log().info("DDS Security on: {} as {} with the credentials in {}", options.name, options.security_role,
               security_dir);
  } else {
    Log().warn(
        "DDS Security OFF ({}): {} neither proves who it is nor checks who it talks to, and anything on "
        "the network can read and write every octcal topic of domain {}",
        why_off, options.name, options.domain_id);
  }
  // The peer log hears discovery only (no status: with one, it would take the readers' data).
  participant_ = listener ? factory->create_participant(options.domain_id, qos, listener)
                          : factory->create_participant(options.domain_id, qos, &peer_log_,
                                                        eprosima::fastdds::dds::StatusMask::none());
  if (!participant_) {
    throw std::runtime_error("cannot create a DDS participant on domain " + std::to_string(options.domain_id) +
                             (secure ? " with the identity " + options.security_role + " of " + security_dir +
                                           " (Fast DDS's security log above says why: an expired or foreign "
                                           "certificate, a document not signed by the permissions CA, ...)"
                                     : ""));
  }
  publisher_ = participant_->create_publisher(eprosima::fastdds::dds::PUBLISHER_QOS_DEFAULT);
  subscriber_ = participant_->create_subscriber(eprosima::fastdds::dds::SUBSCRIBER_QOS_DEFAULT);
  if (!publisher_ || !subscriber_) {
    participant_->delete_contained_entities();
    factory->delete_participant(participant_);
    throw std::runtime_error("cannot create a DDS publisher/subscriber");
  }
}

Node::~Node() {
  participant_->delete_contained_entities();
  data_sharing_owners_.clear();
  DomainParticipantFactory::get_instance()->delete_participant(participant_);
}

eprosima::fastdds::dds::Topic* Node::TopicFor(const TopicSpec& spec, eprosima::fastdds::dds::TopicDataType* type) {
  eprosima::fastdds::dds::TypeSupport support(type);  // owns `type`
  const std::string name(spec.name);
  if (auto it = topics_.find(name); it != topics_.end()) return it->second;
  if (support.get_type_name() != spec.type) {
    throw std::runtime_error(name + ": type " + support.get_type_name() + " is not the topic's " +
                             std::string(spec.type));
  }
  if (support.register_type(participant_) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error(name + ": cannot register type " + support.get_type_name());
  }
  auto* topic = participant_->create_topic(name, support.get_type_name(), eprosima::fastdds::dds::TOPIC_QOS_DEFAULT);
  if (!topic) throw std::runtime_error(name + ": cannot create the topic");
  topics_[name] = topic;
  return topic;
}

// The two reasons Fast DDS refuses an endpoint without saying which: a profile missing from the
// file, or (secured) permissions that do not grant the topic to this node's role.
std::string Node::WhyNoEndpoint(const TopicSpec& spec, const char* verb) const {
  std::string why = " (is profile " + std::string(spec.profile) + " in " + ProfilesFileInUse(options_) + "?";
  if (SecurityInUse(options_)) {
    why += " Or DDS Security: does role " + options_.security_role + " have permission to " + verb + " it?";
  }
  return why + ")";
}

eprosima::fastdds::dds::DataWriter* Node::CreateWriter(const TopicSpec& spec, eprosima::fastdds::dds::Topic* topic) {
  auto* writer = publisher_->create_datawriter_with_profile(topic, std::string(spec.profile), &writer_match_log_);
  if (!writer) {
    throw std::runtime_error(std::string(spec.name) + ": cannot create a writer" + WhyNoEndpoint(spec, "write"));
  }
  OwnDataSharingFile(writer, writer->guid());
  return writer;
}

eprosima::fastdds::dds::DataReader* Node::CreateReader(const TopicSpec& spec, eprosima::fastdds::dds::Topic* topic,
                                                       eprosima::fastdds::dds::DataReaderListener* listener) {
  auto* reader = subscriber_->create_datareader_with_profile(topic, std::string(spec.profile), listener);
  if (!reader) {
    throw std::runtime_error(std::string(spec.name) + ": cannot create a reader" + WhyNoEndpoint(spec, "read"));
  }
  OwnDataSharingFile(reader, reader->guid());
  return reader;
}

void Node::OwnDataSharingFile(const void* entity, const eprosima::fastrtps::rtps::GUID_t& guid) {
  auto owner = std::make_unique<DataSharingFileOwner>(DataSharingFile(guid));
  if (owner->owns()) data_sharing_owners_[entity] = std::move(owner);
}

void Node::DeleteWriter(eprosima::fastdds::dds::DataWriter* writer) {
  if (!writer) return;
  publisher_->delete_datawriter(writer);
  data_sharing_owners_.erase(writer);
}

void Node::DeleteReader(eprosima::fastdds::dds::DataReader* reader) {
  if (!reader) return;
  reader->set_listener(nullptr);
  subscriber_->delete_datareader(reader);
  data_sharing_owners_.erase(reader);
}

std::string TopicNames() {
  std::string names;
  for (const TopicSpec& t : kAllTopics) names += (names.empty() ? "" : ", ") + std::string(t.name);
  return names;
}

}  // namespace octcal::dds
