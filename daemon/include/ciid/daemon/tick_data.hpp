#pragma once
// Fixed-size plain data that crosses the tick between the I/O (DDS) and the controller, so neither
// core.hpp nor the controller depends on the transport's generated types:
//   TargetsInput      task targets as received (rt/ciid/targets), handed to Controller::offer_targets
//   ControllerReport  what the controller did this tick (solver, contacts, tasks), for the trace
// Bounds mirror idl/ciid_msgs.idl (MAX_TASKS, MAX_CONTACTS, MAX_JOINTS, NAME_LEN).
#include <array>
#include <cstdint>

namespace ciid::daemon {

inline constexpr std::size_t kMaxTasks = 16;
inline constexpr std::size_t kMaxContacts = 16;
inline constexpr std::size_t kMaxJoints = 32;
inline constexpr std::size_t kNameLen = 32;
inline constexpr std::size_t kTaskValues = 7;

// Task kinds, the values of the IDL's TASK_* constants.
enum class TaskKind : std::uint32_t {
  kNone = 0,
  kFramePosition = 1,
  kFrameOrientation = 2,
  kFramePose = 3,
  kBasePose = 4,
  kCom = 5,
  kPosture = 6,
  kContactForce = 7,
  kContactVelocity = 8,
  kAngularMomentum = 9,
};

struct TaskTargetInput {
  std::array<char, kNameLen> name{};  // NUL-terminated (the transport checked it)
  TaskKind kind = TaskKind::kNone;
  bool active = true;
  bool gains_override = false;
  std::array<double, 3> position{};
  std::array<double, 4> orientation{0, 0, 0, 1};  // x, y, z, w
  std::array<double, 3> linear_velocity{};
  std::array<double, 3> angular_velocity{};
  std::array<double, 3> force{};
  std::array<double, kMaxJoints> joint_positions{};  // posture: actuated joints in model order
  double kp = 0, kd = 0, weight = 0;
  double weight_scale = 1.0;                     // multiplies the configured weight while active
  std::array<double, 3> linear_acceleration{};   // feed-forward
  std::array<double, 3> angular_acceleration{};  // feed-forward
};

struct TargetsInput {
  std::uint32_t n = 0;  // entries used
  std::array<TaskTargetInput, kMaxTasks> tasks{};
};

// Contact modes, the values of the IDL's CONTACT_* constants.
enum class ContactMode : std::uint8_t { kNone = 0, kBreak = 1, kStick = 2, kSlide = 3 };

struct ControllerReport {
  bool valid = false;               // false: the controller did not run a solve this tick
  std::uint32_t status = 0;         // control::StepStatus
  std::uint32_t solver_status = 0;  // qpcc::Status
  std::uint32_t inner_iterations = 0;
  std::uint32_t outer_iterations = 0;
  double primal_residual = 0, dual_residual = 0, complementarity = 0;
  double solve_time_us = 0;  // the controller's whole step (kinematics to QPCC)
  std::uint32_t n_contacts = 0;
  std::array<ContactMode, kMaxContacts> contact_mode{};
  std::array<std::array<double, 3>, kMaxContacts> contact_impulse{};  // predicted, world, N·s
  std::uint32_t n_tasks = 0;
  std::array<TaskKind, kMaxTasks> task_kind{};
  // Laid out by kind as Trace.task_target: position 3, orientation quaternion 4, pose 3 + 4, CoM 3,
  // contact force 3; posture: none. Unused entries NaN ("not available").
  std::array<std::array<double, kTaskValues>, kMaxTasks> task_target{};
  std::array<std::array<double, kTaskValues>, kMaxTasks> task_measured{};
};

}  // namespace ciid::daemon
