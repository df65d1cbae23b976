#pragma once
// One Fast DDS DomainParticipant per process, from an XML profile. Configure-time only: nothing
// here is real-time safe, and errors throw ciid::ConfigError (file, key, reason).
#include <cstdint>
#include <memory>
#include <string>

namespace eprosima::fastdds::dds {
class DomainParticipant;
class Topic;
class TopicDataType;
}  // namespace eprosima::fastdds::dds

namespace ciid::transport {

struct TopicSpec;

struct ParticipantOptions {
  std::uint32_t domain = 0;  // DDS domain id (0..232)
  // Fast DDS XML profile file. Empty: the built-in default (configs/dds/ciid_default.xml, compiled
  // in): shared memory plus UDPv4 bound to 127.0.0.1 with loopback initial peers only.
  std::string profile_file;
  // Participant profile to use from profile_file (the shipped file names its profile this way).
  std::string profile_name = "ciid_participant";
  // Topic namespace: topics become rt/<ns>/ciid/...; empty for rt/ciid/... (two robots on one
  // domain, or isolated tests).
  std::string ns;
  // false: every endpoint of this participant turns data-sharing off (benchmarks, diagnosis);
  // true: Fast DDS's automatic choice (on between local processes for our bounded plain types).
  bool data_sharing = true;
  std::string name = "ciid";  // participant name shown by discovery tools
};

class Participant {
 public:
  // Throws ciid::ConfigError when the profile cannot be loaded or the participant not created.
  explicit Participant(const ParticipantOptions& options);
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  const ParticipantOptions& options() const noexcept;
  eprosima::fastdds::dds::DomainParticipant* native() const noexcept;

  // The topic for spec, created on first use with this type (registered on first use). Not
  // thread-safe; call at configure time. Throws ConfigError on a type clash.
  // type is registered under its own name on first use (later duplicates are discarded).
  eprosima::fastdds::dds::Topic* topic(const TopicSpec& spec,
                                       std::unique_ptr<eprosima::fastdds::dds::TopicDataType> type);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Default domain for tools: $CIID_DDS_DOMAIN when set and valid, else 0.
std::uint32_t default_domain();

// Process-wide, before the participants it concerns exist (Fast DDS reads it when endpoints
// match): whether Fast DDS delivers between endpoints of this process directly (inside write()
// and on the participants' event threads) rather than over shared memory as between processes.
// Returns the previous setting. Turn it off in a process that holds several participants (tests
// running the daemon's I/O, the simulator's frontend and a peer in one process): there Fast DDS
// 2.9's automatic liveliness announcements deadlock, each participant's event thread holding its
// own liveliness lock while delivering to the other's, and the next endpoint deletion then waits
// on that thread for good (tests/sim/fault_dds_test.cpp hung so under load). ciidd, ciid-sim and
// the CLI hold one participant each and leave it on.
bool set_intraprocess_delivery(bool on);

}  // namespace ciid::transport
