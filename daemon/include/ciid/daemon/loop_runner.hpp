#pragma once
// The fixed-rate loop: a dedicated thread that wakes on absolute CLOCK_MONOTONIC deadlines
// (clock_nanosleep with TIMER_ABSTIME, so periods never drift), calls the tick handler once per
// slot, and on an overrun counts the slots it missed and skips to the next future slot instead of
// running the missed ones back to back.
//
// Lockstep (a LockstepSync given): no wall-clock deadlines; before tick k the loop waits (bounded)
// for the robot's state of tick k, so a simulator advances exactly one step per tick. The tick's
// time is then the lockstep clock kLockstepEpochNs + k·period, never the wall clock, so the same
// run twice gives the same ticks. A wait that expires is counted (overrun and lockstep timeout)
// and the tick runs on the state it has.
//
// Set-up (thread creation, SCHED_FIFO, CPU affinity, mlockall, stack prefault) happens in start()
// and may fail or warn; after that the loop itself never allocates, locks, logs or blocks except
// in its own clock_nanosleep.
#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "ciid/daemon/histogram.hpp"

namespace ciid::daemon {

struct LoopSettings {
  std::int64_t period_ns = 1'000'000;  // 1 kHz
  int priority = 0;                    // SCHED_FIFO priority 1..99; 0 = keep SCHED_OTHER
  int cpu = -1;                        // pin the loop thread to this CPU; -1 = no pinning
  bool require_realtime = false;       // true: start() fails when priority/affinity/mlock is refused
  bool lock_memory = false;            // mlockall(MCL_CURRENT | MCL_FUTURE) before the loop starts
  std::size_t stack_prefault_bytes = 256 * 1024;     // touched once so the tick never page-faults on stack
  std::int64_t lockstep_timeout_ns = 1'000'000'000;  // lockstep: longest wait for one tick's state
};

// Time of lockstep tick k: kLockstepEpochNs + k·period (positive, never 0, the same every run).
inline constexpr std::int64_t kLockstepEpochNs = 1'000'000'000;

// What the loop hands to each tick.
struct TickInfo {
  std::uint64_t tick = 0;           // ticks run so far (0 for the first)
  std::uint64_t slot = 0;           // index of the deadline this tick belongs to
  std::int64_t deadline_ns = 0;     // CLOCK_MONOTONIC time of that slot
  std::int64_t wake_ns = 0;         // when the thread actually woke
  std::uint64_t missed_before = 0;  // slots skipped just before this tick (0 normally)
  bool lockstep = false;            // deadline_ns is the lockstep clock; use it as the tick's time
  bool lockstep_state = true;       // lockstep: the state of this tick arrived within the bound
  std::int64_t waited_ns = 0;       // lockstep: how long the loop waited for that state
};

// Lockstep: what the loop waits on instead of the clock (implemented by the DDS I/O).
class LockstepSync {
 public:
  virtual ~LockstepSync() = default;
  // Loop thread, before tick `tick`: returns true once the robot's state for that tick has
  // arrived, false when CLOCK_MONOTONIC passes deadline_ns or *stop becomes true first. This is
  // the loop's blocking point in lockstep (as clock_nanosleep is in real time): no allocation,
  // no lock, no log; it sleeps in the kernel (futex) with a timeout.
  virtual bool wait_for_tick(std::uint64_t tick, std::int64_t deadline_ns,
                             const std::atomic<bool>& stop) noexcept = 0;
};

// Implemented by the daemon; called on the loop thread. Must be real-time safe.
class TickHandler {
 public:
  virtual ~TickHandler() = default;
  // Return false to end the loop after this tick (e.g. a completed shutdown).
  virtual bool on_tick(const TickInfo& info) noexcept = 0;
};

// Where the loop goes after a tick that ended at `now`: the first slot whose deadline lies in the
// future, and how many slots were skipped to get there. Pure; the heart of "skip, don't burst".
struct NextSlot {
  std::uint64_t slot;
  std::uint64_t missed;
};
NextSlot next_slot(std::int64_t t0_ns, std::int64_t period_ns, std::uint64_t current_slot,
                   std::int64_t now_ns) noexcept;

// Readable from any thread while the loop runs; no locks.
// The loop thread's getrusage(RUSAGE_THREAD) over its run; filled once the loop has ended.
struct LoopThreadUsage {
  long minor_faults = -1, major_faults = -1;  // -1: not available (loop still running)
  long involuntary_switches = -1, voluntary_switches = -1;
};

struct LoopStats {
  std::uint64_t ticks = 0;
  std::uint64_t overruns = 0;           // ticks after which at least one slot was missed
  std::uint64_t missed_slots = 0;       // total slots skipped
  std::uint64_t lockstep_timeouts = 0;  // lockstep: ticks whose state did not arrive in time
  bool lockstep = false;
  HistogramSummary wake_latency;   // wake time − deadline (lockstep: time waited for the state)
  HistogramSummary tick_duration;  // handler run time
  LoopThreadUsage thread;          // after the loop ended
};

// Outcome of the real-time set-up; warnings are filled when something was refused but not required.
struct RtSetupReport {
  bool scheduler_applied = false;
  bool affinity_applied = false;
  bool memory_locked = false;
  std::vector<std::string> warnings;
};

std::int64_t monotonic_now_ns() noexcept;

class LoopRunner {
 public:
  // sync: lockstep (see above); nullptr: real time on absolute deadlines.
  LoopRunner(LoopSettings settings, TickHandler& handler, LockstepSync* sync = nullptr);
  ~LoopRunner();
  LoopRunner(const LoopRunner&) = delete;
  LoopRunner& operator=(const LoopRunner&) = delete;

  // Configure time: applies mlockall, starts the thread, applies priority and affinity from inside
  // it and returns once the loop is about to run its first slot. Throws std::runtime_error when a
  // refused setting is required (require_realtime) or the thread cannot be created.
  RtSetupReport start();
  // Any thread, async-signal safe: the loop ends after its current tick.
  void request_stop() noexcept { stop_.store(true, std::memory_order_relaxed); }
  // Waits for the loop thread to end.
  void join();
  bool running() const noexcept { return running_.load(std::memory_order_acquire); }

  // Any thread, lock-free.
  LoopStats stats() const noexcept;
  // Advances once per tick; the watchdog supervisor pings systemd only while it moves.
  std::uint64_t heartbeat() const noexcept { return heartbeat_.load(std::memory_order_relaxed); }
  const LatencyHistogram& wake_latency() const noexcept { return wake_hist_; }
  const LatencyHistogram& tick_duration() const noexcept { return tick_hist_; }
  const LoopSettings& settings() const noexcept { return settings_; }

 private:
  void thread_main();
  void run_loop() noexcept;
  void run_lockstep() noexcept;

  LoopSettings settings_;
  TickHandler& handler_;
  LockstepSync* sync_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> running_{false};
  LoopThreadUsage usage_{};  // written by the loop thread after its last tick
  std::atomic<bool> usage_valid_{false};
  std::atomic<int> setup_state_{0};  // 0 pending, 1 ok, 2 failed
  RtSetupReport report_;
  std::string setup_error_;
  std::atomic<std::uint64_t> heartbeat_{0};
  std::atomic<std::uint64_t> ticks_{0};
  std::atomic<std::uint64_t> overruns_{0};
  std::atomic<std::uint64_t> missed_{0};
  std::atomic<std::uint64_t> lockstep_timeouts_{0};
  LatencyHistogram wake_hist_;
  LatencyHistogram tick_hist_;
};

}  // namespace ciid::daemon
