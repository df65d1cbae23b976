#pragma once
// The ciid DDS types (generated from idl/ciid_msgs.idl into the build tree) and their topics.
// Each topic type has one default topic; see docs/topics.md for the table and the QoS.
#include <ciid_msgs.h>

#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <tuple>
#include <type_traits>

namespace ciid::transport {

namespace msg = ciid_msgs::msg;

// The IDL writes array bounds as numbers (see its header); keep them equal to the constants.
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::JointState{}.position())>> ==
              msg::MAX_JOINTS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::MotorCommand{}.kp())>> == msg::MAX_JOINTS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::Trace{}.q())>> == msg::MAX_JOINTS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::TaskTarget{}.joint_positions())>> ==
              msg::MAX_JOINTS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::TaskTargets{}.tasks())>> == msg::MAX_TASKS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::Trace{}.task_target())>> == msg::MAX_TASKS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::Trace{}.task_target()[0])>> ==
              msg::TASK_VALUES);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::Trace{}.contact_impulse())>> ==
              msg::MAX_CONTACTS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::Diagnostics{}.contact_mode())>> ==
              msg::MAX_CONTACTS);
static_assert(std::tuple_size_v<std::remove_cvref_t<decltype(msg::TaskTarget{}.name())>> == msg::NAME_LEN);

// How a topic is delivered (QoS set in participant.cpp, documented in docs/topics.md).
enum class QosClass {
  stream,       // 1 kHz data: BEST_EFFORT, VOLATILE, KEEP_LAST, DEADLINE, LIVELINESS
  latched,      // targets and mode requests: RELIABLE, TRANSIENT_LOCAL, KEEP_LAST 1
  diagnostics,  // 10-100 Hz statistics: RELIABLE, VOLATILE, KEEP_LAST 10
  queued,       // every sample counts, also those written before discovery ended: RELIABLE,
                // TRANSIENT_LOCAL, KEEP_LAST 10
};

// A topic: name below the ROS 2 "rt/" prefix and namespace, and its delivery class.
struct TopicSpec {
  std::string_view name;  // e.g. "ciid/state"; full name "rt/[<namespace>/]ciid/state"
  QosClass qos;
};

template <class T>
struct TopicOf;  // TopicOf<T>::spec: the default topic of a ciid_msgs type
template <>
struct TopicOf<msg::RobotState> {
  static constexpr TopicSpec spec{"ciid/state", QosClass::stream};
};
template <>
struct TopicOf<msg::BaseStateStamped> {
  static constexpr TopicSpec spec{"ciid/base_state", QosClass::stream};
};
template <>
struct TopicOf<msg::MotorCommand> {
  static constexpr TopicSpec spec{"ciid/command", QosClass::stream};
};
template <>
struct TopicOf<msg::Trace> {
  static constexpr TopicSpec spec{"ciid/trace", QosClass::stream};
};
template <>
struct TopicOf<msg::TaskTargets> {
  static constexpr TopicSpec spec{"ciid/targets", QosClass::latched};
};
template <>
struct TopicOf<msg::ModeRequest> {
  static constexpr TopicSpec spec{"ciid/mode", QosClass::latched};
};
template <>
struct TopicOf<msg::Diagnostics> {
  static constexpr TopicSpec spec{"ciid/diagnostics", QosClass::diagnostics};
};

// Targets for a future tick (TaskTargets.apply_at_tick): reliable, in order, every sample kept
// (KEEP_LAST 10, so a sender keeps fewer than 10 unacknowledged samples in flight); the daemon
// holds them in its target queue until their tick (docs/daemon.md "Scheduled targets").
// TRANSIENT_LOCAL because a writer may see the reader before the reader sees the writer: a VOLATILE
// reader then acknowledges the samples written meanwhile without delivering them.
inline constexpr TopicSpec kTargetScheduleTopic{"ciid/target_schedule", QosClass::queued};

// Full DDS topic name: "rt/" + (ns.empty() ? "" : ns + "/") + name.
std::string full_topic_name(std::string_view ns, std::string_view name);

// CLOCK_MONOTONIC in nanoseconds, the clock of every MsgHeader::stamp_ns. RT-safe (vDSO).
std::uint64_t monotonic_ns() noexcept;

// Bounded names (TaskTarget::name, ModeRequest::source): NUL-terminated in NAME_LEN bytes.
// set_name truncates to NAME_LEN - 1 bytes and zero-fills the rest. RT-safe.
void set_name(std::array<std::uint8_t, msg::NAME_LEN>& dst, std::string_view src) noexcept;
// The name up to its NUL (all NAME_LEN bytes if there is none; validate() rejects those). RT-safe.
std::string_view get_name(const std::array<std::uint8_t, msg::NAME_LEN>& src) noexcept;

// Mode names for the CLI and logs ("activate", "hold", ...); nullptr for an unknown value. RT-safe.
const char* mode_name(std::uint32_t mode) noexcept;
// MODE_* from its name; MODE_NONE for an unknown name.
std::uint32_t mode_from_name(std::string_view name) noexcept;

}  // namespace ciid::transport
