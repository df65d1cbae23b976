#pragma once
// Fault detectors, each a small pure component with its own threshold, and the FaultMonitor that
// runs them all once per tick. They report conditions present now; latching is the state
// machine's job (a fault mode is left only by an explicit reset once the condition has cleared).
// Sizes are fixed by configure(); update() is real-time safe.
#include <cstdint>
#include <span>
#include <vector>

#include "ciid/daemon/safety_types.hpp"

namespace ciid::daemon {

// A motor that answered once and then stays silent for `threshold_ticks` ticks is a fault.
// A motor counts as valid once it answered and while it is not silent.
class MotorSilenceDetector {
 public:
  void configure(std::size_t motors, std::uint32_t threshold_ticks);
  // replied[i]: motor i delivered a valid reply this tick. Returns true when any motor is silent.
  bool update(std::span<const std::uint8_t> replied) noexcept;
  bool all_valid() const noexcept { return all_valid_; }
  std::uint32_t silent_ticks(std::size_t motor) const noexcept { return silent_[motor]; }
  bool ever_replied(std::size_t motor) const noexcept { return seen_[motor] != 0; }

 private:
  std::vector<std::uint32_t> silent_;
  std::vector<unsigned char> seen_;
  std::uint32_t threshold_ = 10;
  bool all_valid_ = false;
};

// The freshest state sample must be younger than the deadline. Before the first sample there is no
// fault (and no valid state either).
class StaleStateDetector {
 public:
  explicit StaleStateDetector(std::int64_t deadline_ns = 5'000'000) noexcept : deadline_(deadline_ns) {}
  // stamp_ns < 0: no sample has arrived yet.
  bool update(std::int64_t now_ns, std::int64_t stamp_ns) noexcept {
    if (stamp_ns < 0) return false;
    age_ = now_ns - stamp_ns;
    return age_ > deadline_;
  }
  std::int64_t age_ns() const noexcept { return age_; }

 private:
  std::int64_t deadline_;
  std::int64_t age_ = 0;
};

// N consecutive failed controller ticks are a fault; a success resets the count. While below the
// threshold the command path holds the last safe command.
class SolverFailureDetector {
 public:
  explicit SolverFailureDetector(std::uint32_t threshold_ticks = 5) noexcept : threshold_(threshold_ticks) {}
  // ran: the controller ran this tick (it does not in configured/damping/fault). The fault is an
  // event the state machine latches, so it clears (and the count restarts) once the controller
  // stops running; otherwise a stop caused by it could never be reset.
  bool update(bool ran, bool ok) noexcept {
    if (!ran) {
      consecutive_ = 0;
      return false;
    }
    consecutive_ = ok ? 0 : consecutive_ + 1;
    return consecutive_ >= threshold_;
  }
  std::uint32_t consecutive() const noexcept { return consecutive_; }
  void reset() noexcept { consecutive_ = 0; }

 private:
  std::uint32_t threshold_;
  std::uint32_t consecutive_ = 0;
};

struct JointLimit {
  double q_min = -1e300, q_max = 1e300;  // rad (or m)
  double dq_max = 1e300;                 // |dq| bound
};

// Positions beyond [q_min - margin, q_max + margin] or |dq| > dq_max are a fault.
class JointLimitDetector {
 public:
  void configure(std::vector<JointLimit> limits, double margin);
  bool update(std::span<const double> q, std::span<const double> dq) noexcept;
  int first_violating_joint() const noexcept { return first_; }

 private:
  std::vector<JointLimit> limits_;
  double margin_ = 0.0;
  int first_ = -1;
};

// Any NaN or infinity is a fault.
bool all_finite(std::span<const double> v) noexcept;

// While targets are required (active/hold), no target for longer than the timeout is a fault.
// A timeout of 0 turns the detector off (safety.target_timeout_ms: 0).
class TargetStreamDetector {
 public:
  explicit TargetStreamDetector(std::int64_t timeout_ns = 200'000'000) noexcept : timeout_(timeout_ns) {}
  // since_ns: time of the last target, or of the activation if no target arrived since.
  bool update(bool required, std::int64_t now_ns, std::int64_t since_ns) noexcept {
    return required && timeout_ > 0 && now_ns - since_ns > timeout_;
  }

 private:
  std::int64_t timeout_;
};

struct FaultThresholds {
  std::uint32_t motor_silent_ticks = 10;
  std::int64_t state_deadline_ns = 5'000'000;
  std::uint32_t solver_failure_ticks = 5;
  double joint_limit_margin = 0.05;
  std::int64_t target_timeout_ns = 200'000'000;
};

// What the monitor looks at each tick. Spans point into the daemon's preallocated buffers.
struct FaultInputs {
  std::int64_t now_ns = 0;
  std::span<const std::uint8_t> motor_replied;  // one per motor, nonzero: replied this tick
  std::int64_t state_stamp_ns = -1;             // freshest state sample (e.g. base state), -1: none yet
  bool controller_ran = false;
  bool controller_ok = true;
  std::span<const double> q, dq;         // joint state (checked against limits once motors are valid)
  std::span<const double> tau;           // measured torque (checked for finiteness)
  std::span<const double> finite_check;  // every input value that must be finite (state, targets)
  bool targets_required = false;
  std::int64_t target_since_ns = 0;
  bool bus_off = false;
  bool bus_error_passive = false;
};

class FaultMonitor {
 public:
  void configure(std::size_t motors, FaultThresholds t, std::vector<JointLimit> limits);
  // Real-time safe.
  FaultSet update(const FaultInputs& in) noexcept;
  bool all_motors_valid() const noexcept { return silence_.all_valid(); }
  // Rising edges seen per fault kind since configure().
  std::uint64_t occurrences(FaultKind k) const noexcept { return occurrences_[static_cast<std::size_t>(k)]; }
  FaultSet current() const noexcept { return current_; }
  const MotorSilenceDetector& silence() const noexcept { return silence_; }
  const SolverFailureDetector& solver() const noexcept { return solver_; }
  const JointLimitDetector& limits() const noexcept { return limits_; }
  const StaleStateDetector& stale() const noexcept { return stale_; }

 private:
  MotorSilenceDetector silence_;
  StaleStateDetector stale_;
  SolverFailureDetector solver_;
  JointLimitDetector limits_;
  TargetStreamDetector target_;
  FaultSet current_{};
  std::array<std::uint64_t, kFaultKindCount> occurrences_{};
};

}  // namespace ciid::daemon
