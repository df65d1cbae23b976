#pragma once
// io.mode can: the motors on SocketCAN through ciid::hw's MotorSystem (MIT mode).
// Per tick: read() collects the replies to the commands sent at the end of the previous tick
// (bounded wait until tick start + io.reply_timeout_us, normally already there); write() stores
// the filtered commands and sends them at once, so a command is computed on a state at most one
// tick old and leaves within the same tick. Enabling and disabling follow the state machine's
// motors_enabled (enter/exit motor mode, bounded waits). Bus-off / error-passive come from the
// bus health (any bus: the daemon's fault); ciid::hw latches only a bus-off bus's motors, so the
// motors of the other buses get the fault's damping and then the disable. The joint↔motor map is
// the daemon configuration's `motors` list.
#include <cstdint>
#include <memory>
#include <vector>

#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/hw/config.hpp"
#include "ciid/hw/motor_system.hpp"

namespace ciid::daemon {

// The ciid::hw layout described by the daemon configuration (buses in order of first use).
// Throws ciid::ConfigError (from hw's own validation, e.g. bus load) naming the daemon file.
hw::HwConfig hw_config(const DaemonConfig& c);
// Missed replies in a row after which ciid::hw latches its own motor fault (zero torque to every
// motor): past the daemon's motor_silent reaction (2 · safety.motor_silent_ticks + the damping
// ticks), so the daemon's damping reaches the motors that still answer.
int hw_fault_after_misses(const DaemonConfig& c);

class CanIo final : public RobotIo {
 public:
  // Configure time: opens every bus (throws ConfigError).
  CanIo(const DaemonConfig& c);
  // For tests: an existing motor system and the map daemon motor i → hw motor index.
  CanIo(std::unique_ptr<hw::MotorSystem> sys, std::vector<std::size_t> index, std::int64_t reply_timeout_ns);

  void read(std::int64_t now_ns, RobotState& state) noexcept override;
  void write(std::span<const JointCommand> commands, bool enable, Mode mode) noexcept override;

  // Lockstep: the tick's time is the lockstep clock, so reply and enable deadlines are taken on the
  // wall clock instead, and enabling waits up to `enable_timeout_ns` (the simulator answers while
  // it waits for the tick marker; a slow machine must not turn into a tick-late activation).
  void set_lockstep(std::int64_t enable_timeout_ns) noexcept {
    lockstep_ = true;
    enable_timeout_ns_ = enable_timeout_ns;
  }
  hw::MotorSystem& motors() noexcept { return *sys_; }
  std::uint64_t enable_failures() const noexcept { return enable_failures_; }

 private:
  bool hw_latched() const noexcept;  // any fault latched in ciid::hw (cleared once motors are off)

  std::unique_ptr<hw::MotorSystem> sys_;
  std::vector<std::size_t> index_;  // daemon motor i -> hw motor
  std::int64_t reply_timeout_ns_;
  std::int64_t now_ns_ = 0;
  std::uint64_t enable_failures_ = 0;
  bool motors_on_ = false;  // enter-motor-mode sent and not yet undone
  bool lockstep_ = false;
  bool all_replied_ = false;  // every motor answered at the last read (lockstep: how long to wait)
  std::int64_t enable_timeout_ns_ = 0;
};

}  // namespace ciid::daemon
