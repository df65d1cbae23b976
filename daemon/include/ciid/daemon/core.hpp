#pragma once
// The daemon's tick, top to bottom in one place (DaemonCore::step):
//   read the freshest state → take the pending mode request → detect faults → step the state
//   machine → run the controller (active/hold) → filter the command → write it.
// RobotIo and Controller are interfaces so the same core runs over DDS, over CAN, in loopback and
// in tests. Everything in step() is real-time safe; buffers are sized in the constructor.
#include <array>
#include <atomic>
#include <cstdint>
#include <span>
#include <vector>

#include "ciid/daemon/command_filter.hpp"
#include "ciid/daemon/fault_monitor.hpp"
#include "ciid/daemon/loop_runner.hpp"
#include "ciid/daemon/state_machine.hpp"
#include "ciid/daemon/tick_data.hpp"

namespace ciid::daemon {

// The robot as the tick sees it, joint side, one entry per motor. Filled by RobotIo::read.
struct RobotState {
  std::vector<double> q, dq, tau;     // rad, rad/s, N·m
  std::vector<std::uint8_t> replied;  // nonzero: motor i delivered a valid reply for this tick
  std::int64_t stamp_ns = -1;         // CLOCK_MONOTONIC time of the freshest sample; -1: none yet
  bool bus_off = false;
  bool bus_error_passive = false;
  // Floating base (model conventions: position, quaternion x y z w; v as the model's first 6 v
  // entries). Filled by transports that carry an estimator's base state; base_valid false else.
  std::array<double, 7> base_q{0, 0, 0, 0, 0, 0, 1};
  std::array<double, 6> base_v{};
  bool base_valid = false;
  void resize(std::size_t n) {
    q.assign(n, 0.0);
    dq.assign(n, 0.0);
    tau.assign(n, 0.0);
    replied.assign(n, 0);
  }
};

// What the tick hands to RobotIo::trace once per tick (views into the core's buffers).
struct TraceInput {
  std::int64_t now_ns = 0;
  std::uint64_t tick = 0;
  Mode mode = Mode::kConfigured;
  const RobotState* state = nullptr;
  std::span<const JointCommand> command;
  bool enabled = false;
  std::int64_t wake_latency_ns = 0;          // of this tick
  std::int64_t tick_duration_ns = 0;         // of the previous tick (this one is not over yet)
  bool lockstep = false;                     // now_ns is the lockstep clock
  const ControllerReport* report = nullptr;  // this tick's controller outcome (nullptr: none)
};

class RobotIo {
 public:
  virtual ~RobotIo() = default;
  // Real-time safe: copies the freshest available state, never waits for it.
  virtual void read(std::int64_t now_ns, RobotState& state) noexcept = 0;
  // Real-time safe: hands the commands to the transport. enable=false: motors off (no torque).
  // mode: the mode that produced them (reported with the command where the transport can).
  virtual void write(std::span<const JointCommand> commands, bool enable, Mode mode) noexcept = 0;
  // Real-time safe: a mode request that arrived through this transport (DDS), or kNone.
  virtual Request poll_request() noexcept { return Request::kNone; }
  // Real-time safe: publish this tick's trace (no-op where there is nowhere to publish it).
  virtual void trace(const TraceInput&) noexcept {}
  // Real-time safe: one set of task targets due this tick (true), else false; called until false
  // each tick (DdsIo: scheduled entries due by now in tick order, then the freshest "now" sample).
  virtual bool poll_targets(TargetsInput&) noexcept { return false; }
};

class Controller {
 public:
  virtual ~Controller() = default;
  // Called on the tick the daemon enters active (real-time safe).
  virtual void activate(const RobotState& state) noexcept = 0;
  // Real-time safe, called just before update() with the tick's number and time: for what a
  // controller records of the tick (the qpcc controller names its problem dumps by tick).
  virtual void set_tick(std::uint64_t /*tick*/, std::int64_t /*now_ns*/) noexcept {}
  // Real-time safe. freeze_targets: hold mode, keep the last accepted target. Returns false on a
  // failed solve (the command filter then holds the last safe command).
  virtual bool update(const RobotState& state, bool freeze_targets, std::span<JointCommand> out) noexcept = 0;
  // Time of the last target received; 0 when none arrived yet; -1 when this controller takes no
  // targets (no target-lost detection then).
  virtual std::int64_t last_target_ns() const noexcept { return -1; }
  // Target values, checked for NaN/inf every tick.
  virtual std::span<const double> target_values() const noexcept { return {}; }
  // Real-time safe: targets received at now_ns. The controller validates them against its tasks
  // (dropping and counting a malformed sample whole) and applies them at its next update() that
  // is not frozen (hold ignores new targets). Default: this controller takes no targets.
  virtual void offer_targets(const TargetsInput&, std::int64_t /*now_ns*/) noexcept {}
  // What the last update() did (solver, contacts, tasks), for the trace; nullptr: nothing to say.
  virtual const ControllerReport* report() const noexcept { return nullptr; }
  virtual std::uint64_t targets_accepted() const noexcept { return 0; }
  virtual std::uint64_t targets_rejected() const noexcept { return 0; }
};

// Mode requests from other threads (DDS listener, signal thread) to the loop. Lock-free; e-stop
// and shutdown are sticky flags so no later request can overwrite them before the loop sees them.
class RequestMailbox {
 public:
  void post(Request r) noexcept {
    if (r == Request::kEStop)
      estop_.store(true, std::memory_order_release);
    else if (r == Request::kShutdown)
      shutdown_.store(true, std::memory_order_release);
    else if (r != Request::kNone)
      other_.store(static_cast<std::uint8_t>(r), std::memory_order_release);
  }
  // Loop thread: one request per tick, most urgent first.
  Request take() noexcept {
    if (estop_.exchange(false, std::memory_order_acq_rel)) return Request::kEStop;
    if (shutdown_.exchange(false, std::memory_order_acq_rel)) return Request::kShutdown;
    return static_cast<Request>(other_.exchange(0, std::memory_order_acq_rel));
  }

 private:
  std::atomic<bool> estop_{false}, shutdown_{false};
  std::atomic<std::uint8_t> other_{0};
};

struct CoreSettings {
  std::vector<CommandLimits> command;  // one per motor
  std::vector<JointLimit> joints;      // one per motor
  FaultThresholds thresholds{};
  StateMachineSettings state_machine{};
  // >= 0: the tick activates by itself at this tick (and retries while configured), as if an
  // activate request had arrived: lockstep runs are then the same every time (lockstep.activate_at_tick).
  std::int64_t activate_at_tick = -1;
};

// The last controller outcome, for the diagnostics topic (fields may come from neighbouring ticks).
struct SolverSummary {
  bool valid = false;
  std::uint32_t status = 0, solver_status = 0, inner_iterations = 0, outer_iterations = 0;
  double primal_residual = 0, dual_residual = 0, complementarity = 0;
  std::uint32_t n_contacts = 0;
  std::array<std::uint8_t, kMaxContacts> contact_mode{};
  std::array<std::array<double, 3>, kMaxContacts> contact_impulse{};  // N·s, world
};

inline constexpr std::size_t kSolverStatusSlots = 8;

// Counters and state readable from any thread while the loop runs (each field atomic on its own).
struct CoreDiagnostics {
  Mode mode = Mode::kConfigured;
  CommandSource source = CommandSource::kDisabled;
  FaultSet faults{};
  FaultSet cause{};
  bool motors_enabled = false;
  bool all_motors_valid = false;
  bool shutdown_complete = false;
  std::uint64_t ticks = 0;
  std::uint64_t rejected_requests = 0;
  std::uint64_t controller_failures = 0;
  std::uint64_t targets_accepted = 0, targets_rejected = 0;
  FilterCounters filter{};
  std::array<std::uint64_t, kFaultKindCount> occurrences{};
  std::int64_t state_age_ns = 0;
  SolverSummary solver{};
  // Ticks whose solve ended with each solver status (index: qpcc::Status; solved, max_iterations,
  // time_limit, ...), over every tick the controller ran a solve.
  std::array<std::uint64_t, kSolverStatusSlots> solver_status_ticks{};
  HistogramSummary solve_time{};  // the controller's step, over every tick it ran
  // Age of the state each tick ran on (tick time - state stamp), over every tick that had one.
  HistogramSummary state_age{};
};

class DaemonCore final : public TickHandler {
 public:
  DaemonCore(CoreSettings settings, RobotIo& io, Controller& controller);

  // One tick at time now_ns (real-time safe). Returns false once a requested shutdown is complete.
  bool step(std::int64_t now_ns) noexcept;
  bool on_tick(const TickInfo& info) noexcept override;

  RequestMailbox& requests() noexcept { return requests_; }
  CoreDiagnostics diagnostics() const noexcept;  // any thread
  Mode mode() const noexcept { return static_cast<Mode>(mode_.load(std::memory_order_relaxed)); }

  // Loop thread / tests only (not synchronized).
  std::span<const JointCommand> last_command() const noexcept { return command_; }
  const RobotState& state() const noexcept { return state_; }
  const StateMachine& state_machine() const noexcept { return sm_; }
  const FaultMonitor& monitor() const noexcept { return monitor_; }
  const CommandFilter& filter() const noexcept { return filter_; }

 private:
  void publish(const StateMachineOutput& out) noexcept;
  void publish_report(const ControllerReport& r) noexcept;

  RobotIo& io_;
  Controller& controller_;
  std::int64_t wake_latency_ns_ = 0;
  bool lockstep_ = false;
  std::int64_t last_tick_duration_ns_ = 0;
  std::size_t n_;
  RobotState state_;
  FaultMonitor monitor_;
  StateMachine sm_;
  CommandFilter filter_;
  RequestMailbox requests_;
  std::vector<JointCommand> controller_out_;
  std::vector<JointCommand> command_;
  bool controller_ran_ = false;
  bool controller_ok_ = true;
  std::int64_t activated_ns_ = 0;
  std::int64_t activate_at_tick_ = -1;
  bool auto_activated_ = false;
  TargetsInput targets_in_{};
  std::uint64_t ticks_ = 0;
  std::uint64_t controller_failures_ = 0;

  // Published for other threads.
  std::atomic<std::uint8_t> mode_{0}, source_{0};
  std::atomic<std::uint32_t> faults_{0}, cause_{0};
  std::atomic<bool> enabled_{false}, all_valid_{false}, shutdown_done_{false};
  std::atomic<std::uint64_t> ticks_pub_{0}, rejected_{0}, ctrl_fail_pub_{0}, tgt_ok_{0}, tgt_bad_{0};
  std::atomic<std::uint64_t> clamped_{0}, nonfinite_{0}, held_{0}, fallback_{0};
  std::array<std::atomic<std::uint64_t>, kFaultKindCount> occurrences_{};
  std::atomic<std::int64_t> state_age_{0};
  // Last controller report, one atomic per field.
  std::atomic<bool> rep_valid_{false};
  std::array<std::atomic<std::uint64_t>, kSolverStatusSlots> status_ticks_{};  // written by the tick only
  std::atomic<std::uint32_t> rep_status_{0}, rep_solver_{0}, rep_inner_{0}, rep_outer_{0}, rep_nc_{0};
  std::atomic<double> rep_primal_{0}, rep_dual_{0}, rep_compl_{0};
  std::array<std::atomic<std::uint8_t>, kMaxContacts> rep_mode_{};
  std::array<std::array<std::atomic<double>, 3>, kMaxContacts> rep_impulse_{};
  LatencyHistogram solve_hist_;
  LatencyHistogram state_age_hist_;
};

}  // namespace ciid::daemon
