#pragma once
// What the daemon sees of its motors, independent of the protocol (MIT mode today; CANopen CiA 402
// cyclic synchronous torque could implement the same interface). Lifecycle, after ros2_control:
//   construction = configure (opens buses, may throw ConfigError)
//   inactive: state is read every exchange, motors get zero-torque commands whatever was set
//   active (after enable()): the commands set with set_command() go out
//   fault (a motor missed fault_after_misses replies in a row): zero-torque commands to every
//     motor until clear_faults() (back to inactive; enable() again to command).
// A bus that goes bus-off latches only its own motors (MotorHealth::faulted: zero torque to them,
// exchanges report ExchangeStatus::fault) until clear_faults(); the motors of the other buses keep
// getting their commands, so a caller can still damp and then disable them. If the bus-off bus's
// motors then stay silent, the miss latch above follows after fault_after_misses ticks.
// All methods except construction are real-time safe: no allocation, no lock, no blocking call;
// the ones that wait do so with ppoll() bounded by the absolute deadline given.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "ciid/hw/can_bus.hpp"
#include "ciid/hw/config.hpp"

namespace ciid::hw {

using Clock = std::chrono::steady_clock;  // CLOCK_MONOTONIC

struct JointCommand {  // joint units: rad, rad/s, N*m/rad, N*m*s/rad, N*m
  double q = 0.0, qd = 0.0, kp = 0.0, kd = 0.0, tau_ff = 0.0;
};

struct JointState {
  double q = 0.0, qd = 0.0, tau = 0.0;  // joint units, from the last reply received
  bool fresh = false;                   // a reply to this tick's frame arrived before the deadline
  bool has_status = false;              // the motor sends temperature and error code
  double temperature_c = 0.0;
  std::uint8_t error_code = 0;  // motor-reported error (CubeMars); 0 = none
  std::int64_t rx_time_ns = 0;  // kernel receive timestamp (CLOCK_REALTIME), 0 if none
};

struct MotorHealth {
  std::uint32_t consecutive_misses = 0;
  std::uint64_t misses = 0;             // ticks without a fresh reply
  std::uint64_t replies = 0;            // fresh replies
  std::uint64_t late_replies = 0;       // replies when none was awaited (after the deadline, extra)
  std::uint64_t rejected_commands = 0;  // non-finite commands replaced by zero torque
  std::uint64_t tx_failures = 0;        // frames that could not be queued
  bool faulted = false;                 // latched until clear_faults(): misses or bus-off
};

struct BusHealth {
  BusErrorState state = BusErrorState::error_active;
  BusCounters counters;                // socket level
  std::uint64_t rx_unknown_motor = 0;  // well-formed reply naming a motor not on this bus
  std::uint64_t rx_bad_reply = 0;      // wrong length or flags for the motor's protocol
};

enum class Lifecycle : std::uint8_t { inactive, active, fault };
enum class ExchangeStatus : std::uint8_t { all_fresh, some_missed, fault };

class MotorSystem {
 public:
  virtual ~MotorSystem() = default;

  virtual std::size_t motor_count() const noexcept = 0;
  // Motors are numbered in configuration order, bus after bus.
  virtual const MotorConfig& motor_config(std::size_t i) const noexcept = 0;
  virtual Lifecycle lifecycle() const noexcept = 0;

  // Sends "enter motor mode" to every motor and collects replies until the deadline; active when
  // every motor answered. Commands reset to zero torque: set them before the next exchange.
  virtual ExchangeStatus enable(Clock::time_point deadline) noexcept = 0;
  // Sends "exit motor mode" to every motor; back to inactive (a fault stays latched).
  virtual ExchangeStatus disable(Clock::time_point deadline) noexcept = 0;
  // Only while inactive: sets the motors' current position as their zero ("set zero" frame).
  virtual ExchangeStatus set_zero_position(Clock::time_point deadline) noexcept = 0;

  // Stores motor i's command for the next exchange. A non-finite field rejects the whole command
  // (zero torque is sent instead, counted in MotorHealth::rejected_commands) and returns false.
  virtual bool set_command(std::size_t i, const JointCommand& c) noexcept = 0;

  // The tick: send_commands() then collect_replies(deadline).
  virtual ExchangeStatus exchange(Clock::time_point deadline) noexcept = 0;
  // The two halves, for callers that run both ends of the bus in one thread (tests, benches).
  virtual void send_commands() noexcept = 0;
  virtual ExchangeStatus collect_replies(Clock::time_point deadline) noexcept = 0;

  virtual const JointState& state(std::size_t i) const noexcept = 0;
  virtual const MotorHealth& health(std::size_t i) const noexcept = 0;
  virtual std::size_t bus_count() const noexcept = 0;
  virtual BusHealth bus_health(std::size_t b) const noexcept = 0;
  virtual void clear_faults() noexcept = 0;
  // The socket of bus b: diagnostics, and fault injection in tests.
  virtual CanBus& can_bus(std::size_t b) noexcept = 0;
};

// Configure time: opens every bus of `cfg` (throws ConfigError naming the file and bus).
std::unique_ptr<MotorSystem> make_motor_system(const HwConfig& cfg);
// Test seam: runs on `buses` (one per cfg.buses entry, in order, e.g. CanBus::adopt_for_testing
// on socketpairs, so the scheduler is testable without SocketCAN) instead of opening cfg's
// interfaces. Throws ConfigError when the counts differ.
std::unique_ptr<MotorSystem> make_motor_system_for_testing(const HwConfig& cfg, std::vector<CanBus> buses);

const char* to_string(Lifecycle l) noexcept;

}  // namespace ciid::hw
