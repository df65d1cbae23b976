#include "ciid/daemon/loop_runner.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <time.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace ciid::daemon {

namespace {
constexpr std::int64_t kNsPerSec = 1'000'000'000;

timespec to_timespec(std::int64_t ns) noexcept {
  timespec ts;
  ts.tv_sec = static_cast<time_t>(ns / kNsPerSec);
  ts.tv_nsec = static_cast<long>(ns % kNsPerSec);
  return ts;
}

// Touches `bytes` of stack once so later ticks never take a page fault on it; the volatile
// writes keep the compiler from dropping the array.
__attribute__((noinline)) void prefault_stack(std::size_t bytes) noexcept {
  constexpr std::size_t kChunk = 64 * 1024;
  volatile unsigned char buf[kChunk];
  for (std::size_t i = 0; i < kChunk; i += 4096) buf[i] = 0;
  if (bytes > kChunk) prefault_stack(bytes - kChunk);
  buf[0] = buf[0];  // keeps the frame alive across the call (no tail call reusing it)
}
}  // namespace

std::int64_t monotonic_now_ns() noexcept {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * kNsPerSec + ts.tv_nsec;
}

NextSlot next_slot(std::int64_t t0_ns, std::int64_t period_ns, std::uint64_t current_slot,
                   std::int64_t now_ns) noexcept {
  const std::uint64_t candidate = current_slot + 1;
  const std::int64_t deadline = t0_ns + static_cast<std::int64_t>(candidate) * period_ns;
  if (deadline >= now_ns) return {candidate, 0};
  // First slot strictly in the future; everything between was missed.
  const auto m = static_cast<std::uint64_t>((now_ns - t0_ns) / period_ns) + 1;
  return {m, m - candidate};
}

LoopRunner::LoopRunner(LoopSettings settings, TickHandler& handler, LockstepSync* sync)
    : settings_(settings), handler_(handler), sync_(sync) {
  if (settings_.period_ns <= 0) throw std::invalid_argument("LoopRunner: period must be positive");
}

LoopRunner::~LoopRunner() {
  request_stop();
  if (thread_.joinable()) thread_.join();
}

RtSetupReport LoopRunner::start() {
  if (thread_.joinable()) throw std::logic_error("LoopRunner::start called twice");
  report_ = RtSetupReport{};
  setup_error_.clear();
  stop_.store(false);
  if (settings_.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      report_.memory_locked = true;
    } else {
      const std::string why = std::string("mlockall refused: ") + std::strerror(errno);
      if (settings_.require_realtime) throw std::runtime_error(why);
      report_.warnings.push_back(why + " (page faults may delay ticks)");
    }
  }
  setup_state_.store(0);
  running_.store(true, std::memory_order_release);
  thread_ = std::thread([this] { thread_main(); });
  setup_state_.wait(0);
  if (setup_state_.load() == 2) {
    thread_.join();
    running_.store(false);
    throw std::runtime_error(setup_error_);
  }
  return report_;
}

void LoopRunner::join() {
  if (thread_.joinable()) thread_.join();
}

void LoopRunner::thread_main() {
  pthread_setname_np(pthread_self(), "ciid-loop");
  auto fail_or_warn = [this](const std::string& what) {
    if (settings_.require_realtime) {
      setup_error_ = what + " (loop.require_realtime is set)";
      return false;
    }
    report_.warnings.push_back(what);
    return true;
  };
  bool ok = true;
  if (settings_.priority > 0) {
    sched_param sp{};
    sp.sched_priority = settings_.priority;
    const int rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (rc == 0) {
      report_.scheduler_applied = true;
    } else {
      ok = fail_or_warn(std::string("SCHED_FIFO priority ") + std::to_string(settings_.priority) +
                        " refused: " + std::strerror(rc) + "; running with SCHED_OTHER");
    }
  }
  if (ok && settings_.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(settings_.cpu, &set);
    const int rc = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
    if (rc == 0) {
      report_.affinity_applied = true;
    } else {
      ok = fail_or_warn(std::string("CPU affinity to cpu ") + std::to_string(settings_.cpu) +
                        " refused: " + std::strerror(rc));
    }
  }
  if (!ok) {
    running_.store(false, std::memory_order_release);
    setup_state_.store(2);
    setup_state_.notify_all();
    return;
  }
  prefault_stack(settings_.stack_prefault_bytes);
  setup_state_.store(1);
  setup_state_.notify_all();
  // The loop thread's own page faults and context switches over the run (outside the ticks): a
  // late wake-up with no involuntary switch was not this kernel's scheduling (the VM's vCPU was
  // descheduled), one with page faults points at memory not locked or not prefaulted.
  rusage r0{};
  const bool have_usage = getrusage(RUSAGE_THREAD, &r0) == 0;
  if (sync_ != nullptr)
    run_lockstep();
  else
    run_loop();
  rusage r1{};
  if (have_usage && getrusage(RUSAGE_THREAD, &r1) == 0) {
    usage_.minor_faults = r1.ru_minflt - r0.ru_minflt;
    usage_.major_faults = r1.ru_majflt - r0.ru_majflt;
    usage_.involuntary_switches = r1.ru_nivcsw - r0.ru_nivcsw;
    usage_.voluntary_switches = r1.ru_nvcsw - r0.ru_nvcsw;
    usage_valid_.store(true, std::memory_order_release);
  }
  running_.store(false, std::memory_order_release);
}

// Everything below runs once per tick: no allocation, no locks, no logging.
void LoopRunner::run_loop() noexcept {
  const std::int64_t period = settings_.period_ns;
  const std::int64_t t0 = monotonic_now_ns() + period;
  std::uint64_t slot = 0;
  std::uint64_t tick = 0;
  std::uint64_t missed_before = 0;
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t deadline = t0 + static_cast<std::int64_t>(slot) * period;
    const timespec ts = to_timespec(deadline);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t wake = monotonic_now_ns();
    wake_hist_.record(wake - deadline);
    const TickInfo info{tick, slot, deadline, wake, missed_before};
    const bool keep_going = handler_.on_tick(info);
    const std::int64_t end = monotonic_now_ns();
    tick_hist_.record(end - wake);
    ++tick;
    ticks_.store(tick, std::memory_order_relaxed);
    heartbeat_.store(tick, std::memory_order_relaxed);
    if (!keep_going) break;
    const NextSlot next = next_slot(t0, period, slot, end);
    if (next.missed > 0) {
      overruns_.store(overruns_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
      missed_.store(missed_.load(std::memory_order_relaxed) + next.missed, std::memory_order_relaxed);
    }
    slot = next.slot;
    missed_before = next.missed;
  }
}

// Lockstep: one tick per state of the simulator; no deadlines, nothing skipped (a tick whose state
// did not come in time still runs, on the old state, and is counted).
void LoopRunner::run_lockstep() noexcept {
  const std::int64_t period = settings_.period_ns;
  std::uint64_t tick = 0;
  while (!stop_.load(std::memory_order_relaxed)) {
    const std::int64_t start = monotonic_now_ns();
    const bool got = sync_->wait_for_tick(tick, start + settings_.lockstep_timeout_ns, stop_);
    if (!got && stop_.load(std::memory_order_relaxed)) break;
    const std::int64_t wake = monotonic_now_ns();
    wake_hist_.record(wake - start);
    if (!got) {
      overruns_.store(overruns_.load(std::memory_order_relaxed) + 1, std::memory_order_relaxed);
      lockstep_timeouts_.store(lockstep_timeouts_.load(std::memory_order_relaxed) + 1,
                               std::memory_order_relaxed);
    }
    TickInfo info{tick, tick, kLockstepEpochNs + static_cast<std::int64_t>(tick) * period, wake, 0};
    info.lockstep = true;
    info.lockstep_state = got;
    info.waited_ns = wake - start;
    const bool keep_going = handler_.on_tick(info);
    tick_hist_.record(monotonic_now_ns() - wake);
    ++tick;
    ticks_.store(tick, std::memory_order_relaxed);
    heartbeat_.store(tick, std::memory_order_relaxed);
    if (!keep_going) break;
  }
}

LoopStats LoopRunner::stats() const noexcept {
  LoopStats s;
  s.ticks = ticks_.load(std::memory_order_relaxed);
  s.overruns = overruns_.load(std::memory_order_relaxed);
  s.missed_slots = missed_.load(std::memory_order_relaxed);
  s.lockstep_timeouts = lockstep_timeouts_.load(std::memory_order_relaxed);
  s.lockstep = sync_ != nullptr;
  s.wake_latency = wake_hist_.summary();
  s.tick_duration = tick_hist_.summary();
  if (usage_valid_.load(std::memory_order_acquire)) s.thread = usage_;
  return s;
}

}  // namespace ciid::daemon
