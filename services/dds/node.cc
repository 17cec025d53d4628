#include "services/dds/node.h"
#include "services/dds/topic_types.h"

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <spdlog/spdlog.h>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>

namespace octcal::dds {
namespace {

using eprosima::fastdds::dds::DomainParticipantFactory;
using eprosima::fastrtps::types::ReturnCode_t;

constexpr const char* kParticipantProfile = "octcal_participant";
constexpr const char* kVolumeParticipantProfile = "octcal_volume_participant";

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
  std::string error;
  if (!options.IsValid(&error)) throw std::runtime_error("node options: " + error);
  if (const int removed = RemoveDeadDataSharingFiles()) {
    spdlog::info("removed {} data-sharing file(s) of killed processes from /dev/shm", removed);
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
  const std::string profile = options.writes_volumes ? kVolumeParticipantProfile : kParticipantProfile;
  if (factory->get_participant_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("profiles file " + file + " has no participant profile \"" + profile + "\"");
  }
  qos.name(options.name);
  participant_ = factory->create_participant(options.domain_id, qos, listener);
  if (!participant_)
    throw std::runtime_error("cannot create a DDS participant on domain " + std::to_string(options.domain_id));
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

eprosima::fastdds::dds::DataWriter* Node::CreateWriter(const TopicSpec& spec, eprosima::fastdds::dds::Topic* topic) {
  auto* writer = publisher_->create_datawriter_with_profile(topic, std::string(spec.profile));
  if (!writer) {
    throw std::runtime_error(std::string(spec.name) + ": cannot create a writer with profile " +
                             std::string(spec.profile) + " (is it in " + ProfilesFileInUse(options_) + "?)");
  }
  OwnDataSharingFile(writer, writer->guid());
  return writer;
}

eprosima::fastdds::dds::DataReader* Node::CreateReader(const TopicSpec& spec, eprosima::fastdds::dds::Topic* topic,
                                                       eprosima::fastdds::dds::DataReaderListener* listener) {
  auto* reader = subscriber_->create_datareader_with_profile(topic, std::string(spec.profile), listener);
  if (!reader) {
    throw std::runtime_error(std::string(spec.name) + ": cannot create a reader with profile " +
                             std::string(spec.profile) + " (is it in " + ProfilesFileInUse(options_) + "?)");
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
