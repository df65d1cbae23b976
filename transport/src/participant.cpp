#include "ciid/transport/participant.hpp"

#include <fastrtps/xmlparser/XMLProfileManager.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <string>

#include "ciid/common/config_error.hpp"
#include "ciid/transport/return_code.hpp"
#include "ciid/transport/types.hpp"

namespace ciid::transport {

namespace dds = eprosima::fastdds::dds;
using ReturnCode_t = eprosima::fastrtps::types::ReturnCode_t;

// configs/dds/ciid_default.xml, embedded by CMake (default_profile.cpp in the build tree).
extern const char* const kDefaultProfileXml;

namespace {

constexpr const char* kBuiltinName = "<built-in ciid_default.xml>";
constexpr const char* kBuiltinProfile = "ciid_builtin_participant";

// The factory keeps loaded profiles for the life of the process; load each source once.
void load_profile_source(const std::string& file) {
  static std::mutex mutex;
  static std::map<std::string, bool> loaded;
  std::lock_guard lock(mutex);
  const std::string key = file.empty() ? std::string(kBuiltinName) : std::filesystem::absolute(file).string();
  if (loaded.count(key)) return;
  auto* factory = dds::DomainParticipantFactory::get_instance();
  ReturnCode_t rc;
  if (file.empty()) {
    // The built-in copy gets its own profile name, so a user file made from the shipped one (same
    // name) neither collides with it nor silently resolves to it.
    std::string xml(kDefaultProfileXml);
    const std::string from = "profile_name=\"ciid_participant\"";
    if (auto pos = xml.find(from); pos != std::string::npos)
      xml.replace(pos, from.size(), std::string("profile_name=\"") + kBuiltinProfile + "\"");
    rc = factory->load_XML_profiles_string(xml.c_str(), xml.size());
  } else {
    if (!std::filesystem::exists(file)) throw ConfigError(file, "", "DDS profile file not found");
    rc = factory->load_XML_profiles_file(file);
  }
  if (!rc_ok(rc))
    throw ConfigError(file.empty() ? kBuiltinName : file, "", "not a valid Fast DDS XML profile file");
  loaded[key] = true;
}

}  // namespace

struct Participant::Impl {
  ParticipantOptions options;
  dds::DomainParticipant* participant = nullptr;
  std::map<std::string, dds::Topic*> topics;
};

Participant::Participant(const ParticipantOptions& options) : impl_(std::make_unique<Impl>()) {
  impl_->options = options;
  const std::string source = options.profile_file.empty() ? kBuiltinName : options.profile_file;
  if (options.domain > 232) throw ConfigError(source, "domain", "DDS domain id must be 0..232");
  load_profile_source(options.profile_file);
  auto* factory = dds::DomainParticipantFactory::get_instance();
  dds::DomainParticipantQos qos;
  const std::string profile = options.profile_file.empty() ? kBuiltinProfile : options.profile_name;
  if (!rc_ok(factory->get_participant_qos_from_profile(profile, qos)))
    throw ConfigError(source, "participant profile_name=\"" + options.profile_name + "\"",
                      "no participant profile of that name in the file");
  qos.name(options.name);
  impl_->participant = factory->create_participant(options.domain, qos);
  if (impl_->participant == nullptr)
    throw ConfigError(source, "participant profile_name=\"" + options.profile_name + "\"",
                      "Fast DDS could not create the participant (see its log above)");
}

Participant::~Participant() {
  if (impl_->participant == nullptr) return;
  // Endpoints delete their own readers/writers and publishers/subscribers; topics are ours.
  for (auto& [name, topic] : impl_->topics) impl_->participant->delete_topic(topic);
  impl_->participant->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(impl_->participant);
}

const ParticipantOptions& Participant::options() const noexcept { return impl_->options; }
dds::DomainParticipant* Participant::native() const noexcept { return impl_->participant; }

dds::Topic* Participant::topic(const TopicSpec& spec, std::unique_ptr<dds::TopicDataType> type) {
  const std::string name = full_topic_name(impl_->options.ns, spec.name);
  const std::string type_name = type->getName();
  if (auto it = impl_->topics.find(name); it != impl_->topics.end()) {
    if (it->second->get_type_name() != type_name)
      throw ConfigError("<topics>", name, "already used with type " + it->second->get_type_name());
    return it->second;
  }
  if (impl_->participant->find_type(type_name).empty()) {
    dds::TypeSupport support(type.release());
    if (!rc_ok(support.register_type(impl_->participant)))
      throw ConfigError("<topics>", name, "could not register type " + type_name);
  }
  dds::Topic* topic = impl_->participant->create_topic(name, type_name, dds::TOPIC_QOS_DEFAULT);
  if (topic == nullptr) throw ConfigError("<topics>", name, "Fast DDS could not create the topic");
  impl_->topics[name] = topic;
  return topic;
}

std::uint32_t default_domain() {
  const char* env = std::getenv("CIID_DDS_DOMAIN");
  if (env == nullptr || *env == 0) return 0;
  char* end = nullptr;
  const unsigned long v = std::strtoul(env, &end, 10);
  if (*end != 0 || v > 232) return 0;
  return static_cast<std::uint32_t>(v);
}

bool set_intraprocess_delivery(bool on) {
  using eprosima::fastrtps::xmlparser::XMLProfileManager;
  eprosima::fastrtps::LibrarySettingsAttributes l = XMLProfileManager::library_settings();
  const bool was = l.intraprocess_delivery != eprosima::fastrtps::INTRAPROCESS_OFF;
  l.intraprocess_delivery = on ? eprosima::fastrtps::INTRAPROCESS_FULL : eprosima::fastrtps::INTRAPROCESS_OFF;
  XMLProfileManager::library_settings(l);
  return was;
}

}  // namespace ciid::transport
