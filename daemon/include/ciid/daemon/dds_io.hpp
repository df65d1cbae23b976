#pragma once
// The daemon's DDS face. io.mode dds (joints = true): the robot (a simulator without CAN, or a
// robot bridge) entirely over Fast DDS. io.mode can (joints = false): CanIo drives the motors and
// this carries everything else (base state, targets, mode requests, trace, diagnostics); the two
// are joined by CanDdsIo.
//   in:  rt/[ns/]ciid/state (RobotState, 1 kHz)        joints + base (joints = true); a new sample
//        counts as every motor answering this tick, so "motor silent" means "no state for N ticks"
//   in:  rt/[ns/]ciid/base_state (BaseStateStamped)    base only (joints = false)
//   in:  rt/[ns/]ciid/mode (ModeRequest)               mode requests (only those stamped after start)
//   in:  rt/[ns/]ciid/targets (TaskTargets)            task targets for the controller (freshest wins)
//   in:  rt/[ns/]ciid/target_schedule (TaskTargets)    targets for future ticks, every sample kept
//        Either topic's apply_at_tick > the current tick holds the sample in a TargetQueue
//        (options.target_queue entries) until that tick; poll_targets() hands over what is due,
//        earliest first, then the freshest rt/ciid/targets sample meant for now.
//   out: rt/[ns/]ciid/command (MotorCommand)           the filtered command (joints = true)
//   out: rt/[ns/]ciid/trace (Trace)                    one sample per tick
//   out: rt/[ns/]ciid/diagnostics (Diagnostics)        from the supervisor thread
// Joints are in the configuration's motor order (the model's joint order). Samples are validated
// by the transport on its listener thread; the loop side only copies the latest.
//
// Lockstep (options.lockstep, docs/daemon.md "Lockstep"): state/base state and command are
// RELIABLE (QoS class diagnostics: a lost sample would stall the pair), the command carries its
// tick, and wait_for_tick() blocks the loop (futex, bounded) until the state of that tick came.
// The trace is RELIABLE KEEP_ALL too (ReliableTraceWriter): a recorder that falls behind slows
// the pair down instead of losing ticks; each wait is bounded by trace_block_ns.
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"

namespace ciid::daemon {

struct DdsIoOptions {
  std::uint32_t domain = 0;
  std::string profile_file;   // empty: the transport's built-in SHM + 127.0.0.1 profile
  std::string ns;             // topic namespace
  bool data_sharing = false;  // DdsConfig::data_sharing
  std::size_t joints = 0;
  std::vector<CommandLimits> limits;  // joint limits, also the bounds incoming samples must respect
  bool joint_io = true;               // false (can mode): no state/command topics, base_state instead
  bool lockstep = false;
  std::int64_t base_deadline_ns = 5'000'000;  // can mode: an older base sample is not valid
  std::int64_t period_ns = 1'000'000;         // loop period (impulse → force in diagnostics)
  std::size_t target_queue = 64;              // scheduled targets held (TargetsConfig::queue)
  bool wait_for_targets = false;              // lockstep: tick k waits for a schedule sample >= k
  // Lockstep: the trace is reliable and a slow reader holds the loop back, at most this long
  // per sample (LockstepConfig::timeout_ns), before the sample is dropped and counted.
  std::int64_t trace_block_ns = 1'000'000'000;
};

// The trace writer's counts. Real time: best effort (dropped = handoff ring full or DDS refused);
// lockstep: reliable (dropped = a reader held the writer back longer than trace_block_ns).
struct TraceCounters {
  bool reliable = false;
  std::uint64_t published = 0, dropped = 0;
  std::uint64_t loop_waits = 0;  // lockstep: ticks that waited for a slow reader
};

DdsIoOptions dds_io_options(const DaemonConfig& c);

// How many remote endpoints each of the daemon's endpoints has matched: writers for its readers,
// readers for its writers (0 for an endpoint this mode does not have). Discovery is one-sided:
// a peer's writer can see the daemon's reader before that reader knows the writer, and a sample
// sent in between can be lost, so a tool that sends one sample waits for both sides.
struct DdsMatched {
  std::uint32_t state = 0, base = 0, mode = 0, targets = 0, schedule = 0;  // readers
  std::uint32_t command = 0, trace = 0, diagnostics = 0;                   // writers
};

// Contacts measured with the latest state (RobotState or BaseStateStamped measured_*: a simulator,
// or force sensors): world force N, gap m; the first n entries are used. Traced with the tick.
struct MeasuredContacts {
  std::uint32_t n = 0;
  std::array<std::array<double, 3>, kMaxContacts> force{};
  std::array<double, kMaxContacts> gap{};
};

// Snapshot for the diagnostics topic, assembled by the non-real-time supervisor.
struct DiagnosticsInput {
  std::uint64_t ticks = 0, overruns = 0, lockstep_timeouts = 0;
  bool lockstep = false;
  double rate_hz = 0;
  HistogramSummary wake, tick;
  Mode mode = Mode::kConfigured;
  CoreDiagnostics core{};
};

class DdsIo final : public RobotIo, public LockstepSync {
 public:
  // Configure time: creates the participant and endpoints. Throws ciid::ConfigError.
  explicit DdsIo(const DdsIoOptions& options);
  ~DdsIo() override;

  void read(std::int64_t now_ns, RobotState& state) noexcept override;
  void write(std::span<const JointCommand> commands, bool enable, Mode mode) noexcept override;
  Request poll_request() noexcept override;
  void trace(const TraceInput& t) noexcept override;
  bool poll_targets(TargetsInput& out) noexcept override;
  bool wait_for_tick(std::uint64_t tick, std::int64_t deadline_ns,
                     const std::atomic<bool>& stop) noexcept override;

  // can mode: only the base part of read() (CanIo reads the joints), with its measured contacts.
  // RT-safe.
  void read_base(std::int64_t now_ns, RobotState& state) noexcept;
  // The contacts trace() writes for this tick: read() fills them; CanDdsIo swaps in the ones that
  // came with the base it hands to the tick. RT-safe (loop thread).
  MeasuredContacts& measured_contacts() noexcept;

  // Any thread (relaxed counters).
  TraceCounters trace_counters() const noexcept;
  // Not real-time safe (after the loop stopped): until every queued trace sample is written and,
  // in lockstep, acknowledged by the matched readers. False on timeout.
  bool flush_trace(std::chrono::milliseconds timeout) const;

  // Supervisor thread only (one publisher thread per topic).
  void publish_diagnostics(const DiagnosticsInput& d) noexcept;

  // Configure time (before the loop starts): waits until the simulator's endpoints (state or
  // base-state writer; command reader with joint I/O) and `trace_readers` trace readers are
  // matched. False on timeout.
  bool wait_for_peers(std::uint32_t trace_readers, std::chrono::milliseconds timeout) const;

  // Tests and tools (not real-time).
  std::uint64_t requests_ignored_stale() const noexcept { return stale_requests_; }
  std::uint32_t state_writers_matched() const noexcept;
  std::uint32_t command_readers_matched() const noexcept;
  DdsMatched matched() const noexcept;
  std::uint64_t samples_rejected() const noexcept;
  std::uint64_t targets_rejected_by_transport() const noexcept;
  // Listener callbacks of the daemon's DDS readers that threw (caught there, sample dropped).
  std::uint64_t listener_exceptions() const noexcept;
  // Scheduled targets (RT-safe reads of loop-thread counters, exact once the loop stopped).
  std::uint64_t targets_dropped() const noexcept;       // queue or handoff full
  std::uint64_t targets_late() const noexcept;          // arrived after their tick
  std::uint64_t target_wait_timeouts() const noexcept;  // lockstep ticks run without their targets
  std::size_t target_queue_high_water() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::uint64_t stale_requests_ = 0;
};

// io.mode can: the motors from CanIo, the rest (base, targets, mode, trace) from DdsIo. In
// lockstep DdsIo also sends the command (the tick marker) and is the LockstepSync (base state).
//
// Time alignment: the joint state of tick k comes from the replies to tick k-1's frames, i.e. the
// drivers sampled it when those frames went out, at the end of tick k-1. The base state handed to
// the tick is therefore the one read at tick k-1 (the freshest when those frames left), not the
// one read now: a base one tick newer than the joints is an inconsistent state (the feet seem to
// move by a tick of base motion), and the QPCC controller answers it with saturated torques (the
// Go2 falls; tests/integration/can_path_test.cpp). In lockstep the two are then exactly the same
// simulator instant. Tick 0 has no base (no frames went out before it).
class CanDdsIo final : public RobotIo {
 public:
  CanDdsIo(std::unique_ptr<RobotIo> can, std::unique_ptr<DdsIo> dds)
      : can_(std::move(can)), dds_(std::move(dds)) {}
  void read(std::int64_t now_ns, RobotState& s) noexcept override {
    can_->read(now_ns, s);
    dds_->read(now_ns, s);  // without joint I/O: the base only (and the tick count)
    std::swap(held_.q, s.base_q);
    std::swap(held_.v, s.base_v);
    std::swap(held_.valid, s.base_valid);
    // The contacts came with that base (the step into its state): traced with it, same instant.
    std::swap(held_.contacts, dds_->measured_contacts());
    if (!s.base_valid) dds_->measured_contacts().n = 0;
  }
  // CAN first: in lockstep the DDS command is the marker after which the simulator steps.
  void write(std::span<const JointCommand> c, bool enable, Mode mode) noexcept override {
    can_->write(c, enable, mode);
    dds_->write(c, enable, mode);
  }
  Request poll_request() noexcept override { return dds_->poll_request(); }
  void trace(const TraceInput& t) noexcept override { dds_->trace(t); }
  bool poll_targets(TargetsInput& out) noexcept override { return dds_->poll_targets(out); }
  DdsIo& dds() noexcept { return *dds_; }

 private:
  std::unique_ptr<RobotIo> can_;
  std::unique_ptr<DdsIo> dds_;
  struct {
    std::array<double, 7> q{0, 0, 0, 0, 0, 0, 1};
    std::array<double, 6> v{};
    bool valid = false;
    MeasuredContacts contacts;
  } held_;  // the base read at the previous tick, and its measured contacts (see above)
};

}  // namespace ciid::daemon
