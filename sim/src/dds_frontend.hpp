#pragma once
// The DDS face of ciid-sim (io.mode dds of ciidd, daemon/src/dds/dds_io.cpp):
//   out: rt/[ns/]ciid/state (RobotState)             joints (model order) + base, 1 kHz (joints on)
//   out: rt/[ns/]ciid/base_state (BaseStateStamped)  as an estimator gives it, with the measured
//        contacts; a floating base, or any robot whose joints are not on DDS (motors on CAN: then
//        it is the only state topic, the lockstep tick included; a fixed base as the identity)
//   in:  rt/[ns/]ciid/command (MotorCommand)         τ = kp (q_des − q) + kd (v_des − v) + τ_ff
// A command older than `command_timeout` gives zero torque, as a real driver's CAN timeout does.
// Construction is configure time (throws ConfigError); everything else is real-time safe.
// Lockstep (options.lockstep): the three topics are RELIABLE, every state carries its tick (steps
// of 1 ms done), and wait_command() blocks until the daemon's command for a tick has arrived.
#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "ciid/dynamics/model.hpp"
#include "ciid/sim/fault.hpp"
#include "ciid/sim/simulator.hpp"

namespace ciid::sim {

struct DdsFrontendOptions {
  std::uint32_t domain = 0;
  std::string profile_file;      // empty: the transport's built-in SHM + 127.0.0.1 profile
  std::string ns;                // topic namespace
  bool joints = true;            // publish joint state and take motor commands (false: CAN does that)
  bool base_state = true;        // publish rt/ciid/base_state (floating base, or joints off)
  double command_timeout = 0.1;  // s
  bool lockstep = false;
};

class DdsFrontend {
 public:
  DdsFrontend(const dynamics::Model& model, const DdsFrontendOptions& options);
  ~DdsFrontend();

  // Publishes the state (q, v of the model; tau = applied joint torques). RT-safe.
  void publish(const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& tau,
               std::int64_t now_ns, std::uint64_t tick = 0) noexcept;
  // The contacts of the simulator's last sub-step go out with the next publish() (RobotState
  // and BaseStateStamped measured_*: world force = impulse / sub-step, gap), the first MAX_CONTACTS.
  // RT-safe.
  void set_contacts(const Simulator& sim) noexcept;
  // Lockstep: waits (futex, bounded) until the latest command is the one for `tick`; false when
  // CLOCK_MONOTONIC passes deadline_ns or stop is set first.
  bool wait_command(std::uint64_t tick, std::int64_t deadline_ns, const std::atomic<bool>& stop) noexcept;
  // Lockstep: joint torques of the latest command at (q, v), no timeout. RT-safe.
  void lockstep_torque(const Eigen::VectorXd& q, const Eigen::VectorXd& v, Eigen::VectorXd& tau) noexcept;
  // Whether the latest command came from an active controller (MotorCommand.mode ACTIVATE). RT-safe.
  bool command_active() noexcept;
  // Whether a daemon (command writer) is matched.
  std::uint32_t command_writers_matched() const noexcept;
  // Joint torques from the latest command at state (q, v) into tau (n_joints). Returns false (tau
  // zero) when there is no command or it is older than the timeout. RT-safe.
  bool command_torque(const Eigen::VectorXd& q, const Eigen::VectorXd& v, std::int64_t now_ns,
                      Eigen::VectorXd& tau) noexcept;
  // Fault injection (ciid/sim/fault.hpp): from now on, publish() skips the frozen streams and puts
  // NaN in the position of faults.nan_joint. RT-safe.
  void set_stream_faults(const StreamFaults& faults) noexcept { faults_ = faults; }
  bool joints() const noexcept { return joints_; }
  std::uint64_t states_published() const noexcept { return published_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  bool joints_;
  StreamFaults faults_;
  std::uint64_t published_ = 0;
};

}  // namespace ciid::sim
