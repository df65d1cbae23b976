#include "ciid/daemon/loop_runner.hpp"

#include <gtest/gtest.h>

#include <array>
#include <atomic>
#include <stdexcept>

#include "alloc_counter.hpp"

using namespace ciid::daemon;

TEST(NextSlot, OnTimeGoesToTheNextSlot) {
  // t0 = 1000, period 100: slot 5 has its deadline at 1500, slot 6 at 1600.
  EXPECT_EQ(next_slot(1000, 100, 5, 1550).slot, 6u);
  EXPECT_EQ(next_slot(1000, 100, 5, 1550).missed, 0u);
  EXPECT_EQ(next_slot(1000, 100, 5, 1600).missed, 0u);  // ending exactly on the deadline is on time
}

TEST(NextSlot, LateSkipsToTheFirstFutureSlotAndCountsTheMissed) {
  // Ended at 1601: slot 6 is past, slot 7 (1700) is next; one slot missed.
  EXPECT_EQ(next_slot(1000, 100, 5, 1601).slot, 7u);
  EXPECT_EQ(next_slot(1000, 100, 5, 1601).missed, 1u);
  // Ended at 1950: slots 6..9 are past, 10 (2000) is next.
  EXPECT_EQ(next_slot(1000, 100, 5, 1950).slot, 10u);
  EXPECT_EQ(next_slot(1000, 100, 5, 1950).missed, 4u);
  // Ended exactly on a later deadline: that slot is gone too (its start would already be late).
  EXPECT_EQ(next_slot(1000, 100, 5, 2000).slot, 11u);
  EXPECT_EQ(next_slot(1000, 100, 5, 2000).missed, 5u);
}

namespace {
struct Record {
  std::uint64_t slot;
  std::int64_t deadline, wake;
  std::uint64_t missed_before;
};

// Records each tick in a preallocated array; optionally stalls one tick; counts allocations made
// by the loop thread from the first tick on (counting is per thread, so this sees the runner too).
class RecordingHandler final : public TickHandler {
 public:
  static constexpr std::size_t kMax = 4000;
  explicit RecordingHandler(std::size_t ticks, std::int64_t stall_tick = -1, std::int64_t stall_until_ns = 0)
      : ticks_(ticks), stall_tick_(stall_tick), stall_until_(stall_until_ns) {}
  bool on_tick(const TickInfo& info) noexcept override {
    if (info.tick == 0) ciid::test::start_counting_allocations();
    rec[info.tick] = {info.slot, info.deadline_ns, info.wake_ns, info.missed_before};
    if (static_cast<std::int64_t>(info.tick) == stall_tick_) {
      // Busy until an absolute time: the overrun does not depend on how late this tick woke.
      while (monotonic_now_ns() < info.deadline_ns + stall_until_) {
      }
      stall_end_ns = monotonic_now_ns();
    }
    if (info.tick + 1 == ticks_) {
      allocations = ciid::test::stop_counting_allocations();
      return false;
    }
    return true;
  }
  std::array<Record, kMax> rec{};
  std::atomic<std::size_t> allocations{9999};
  std::atomic<std::int64_t> stall_end_ns{0};

 private:
  std::size_t ticks_;
  std::int64_t stall_tick_, stall_until_;
};
}  // namespace

TEST(LoopRunner, RunsOnAbsoluteDeadlinesWithoutAllocating) {
  constexpr std::size_t n = 2000;
  RecordingHandler h(n);
  LoopSettings s;
  s.period_ns = 1'000'000;
  LoopRunner loop(s, h);
  loop.start();
  loop.join();
  const LoopStats st = loop.stats();
  EXPECT_EQ(st.ticks, n);
  EXPECT_EQ(loop.heartbeat(), n);
  EXPECT_EQ(h.allocations.load(), 0u) << "the loop allocated while ticking";
  // Deadlines sit exactly on the period grid and the thread never wakes before its deadline.
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(h.rec[i].deadline - h.rec[0].deadline,
              static_cast<std::int64_t>(h.rec[i].slot - h.rec[0].slot) * s.period_ns);
    ASSERT_GE(h.rec[i].wake, h.rec[i].deadline);
    if (i > 0) {
      ASSERT_GT(h.rec[i].slot, h.rec[i - 1].slot);
    }
  }
  // Every slot was either run once or counted as missed: nothing burst, nothing lost.
  EXPECT_EQ(st.ticks + st.missed_slots, h.rec[n - 1].slot + 1);
  EXPECT_EQ(st.wake_latency.count, n);
  EXPECT_EQ(st.tick_duration.count, n);
  EXPECT_GT(st.wake_latency.max_ns, 0);
  EXPECT_LE(st.wake_latency.p50_ns, st.wake_latency.p99_ns);
  EXPECT_LE(st.wake_latency.p99_ns, st.wake_latency.max_ns);
}

TEST(LoopRunner, SlowTickIsCountedAndSkippedWithoutBursting) {
  constexpr std::size_t n = 60;
  constexpr std::int64_t period = 1'000'000;
  // Tick 10 runs until 3.5 periods after its deadline: slots 11, 12, 13 are missed, 14 is next.
  RecordingHandler h(n, 10, 3 * period + period / 2);
  LoopSettings s;
  s.period_ns = period;
  LoopRunner loop(s, h);
  loop.start();
  loop.join();
  const LoopStats st = loop.stats();
  EXPECT_GE(st.overruns, 1u);
  EXPECT_GE(st.missed_slots, 3u);
  // Tick 11 belongs to the first slot after the stall, counted as skipped (3 when the machine is
  // idle; more if the stalled thread was also preempted, which this shared machine can do).
  EXPECT_GE(h.rec[11].missed_before, 3u);
  EXPECT_EQ(h.rec[11].slot, h.rec[10].slot + 1 + h.rec[11].missed_before);
  // No burst: that slot's deadline lies after the stall ended, so no missed slot was run late.
  EXPECT_GT(h.rec[11].deadline, h.stall_end_ns.load());
  EXPECT_GE(h.rec[11].wake, h.rec[11].deadline);
  EXPECT_EQ(st.ticks + st.missed_slots, h.rec[n - 1].slot + 1);
  EXPECT_GE(st.tick_duration.max_ns, 3 * period);
  EXPECT_EQ(h.allocations.load(), 0u);
}

TEST(LoopRunner, StopRequestEndsTheLoop) {
  struct Forever final : TickHandler {
    bool on_tick(const TickInfo&) noexcept override { return true; }
  } h;
  LoopSettings s;
  s.period_ns = 500'000;
  LoopRunner loop(s, h);
  loop.start();
  while (loop.heartbeat() < 20) {
  }
  EXPECT_TRUE(loop.running());
  loop.request_stop();
  loop.join();
  EXPECT_FALSE(loop.running());
  const auto beat = loop.heartbeat();
  EXPECT_GE(beat, 20u);
}

TEST(LoopRunner, RefusedAffinityWarnsUnlessRequired) {
  struct Few final : TickHandler {
    bool on_tick(const TickInfo& i) noexcept override { return i.tick < 5; }
  } h;
  LoopSettings s;
  s.cpu = CPU_SETSIZE - 1;  // no such CPU here: the kernel refuses the affinity
  {
    LoopRunner loop(s, h);
    const RtSetupReport r = loop.start();
    loop.join();
    EXPECT_FALSE(r.affinity_applied);
    ASSERT_EQ(r.warnings.size(), 1u);
    EXPECT_NE(r.warnings[0].find("affinity"), std::string::npos);
    EXPECT_EQ(loop.stats().ticks, 6u);
  }
  s.require_realtime = true;
  LoopRunner strict(s, h);
  EXPECT_THROW(strict.start(), std::runtime_error);
  EXPECT_EQ(strict.stats().ticks, 0u);
}

TEST(LoopRunner, SchedFifoIsReportedAppliedOrWarned) {
  struct Few final : TickHandler {
    bool on_tick(const TickInfo& i) noexcept override { return i.tick < 3; }
  } h;
  LoopSettings s;
  s.priority = 1;  // the lowest FIFO priority: harmless to the other processes on this machine
  LoopRunner loop(s, h);
  const RtSetupReport r = loop.start();
  loop.join();
  // Either outcome is legitimate (it depends on RLIMIT_RTPRIO / CAP_SYS_NICE); it must be one.
  EXPECT_NE(r.scheduler_applied, !r.warnings.empty());
  EXPECT_EQ(loop.stats().ticks, 4u);
}

namespace {
// Lockstep: a fake simulator that delivers the state of a tick on demand; tick `late` never comes
// (the bounded wait expires), the others come at once.
struct FakeSync final : LockstepSync {
  std::int64_t late = -1;
  std::array<std::uint64_t, 64> asked{};
  std::atomic<std::size_t> calls{0};
  bool wait_for_tick(std::uint64_t tick, std::int64_t deadline_ns,
                     const std::atomic<bool>& stop) noexcept override {
    asked[calls.load() % asked.size()] = tick;
    calls.store(calls.load() + 1);
    if (static_cast<std::int64_t>(tick) != late) return true;
    while (monotonic_now_ns() < deadline_ns && !stop.load()) {
    }
    return false;
  }
};
}  // namespace

TEST(LoopRunner, LockstepRunsOneTickPerStateOnTheLockstepClock) {
  constexpr std::size_t n = 50;
  RecordingHandler h(n);
  FakeSync sync;
  sync.late = 7;
  struct Flags final : TickHandler {
    RecordingHandler& inner;
    std::array<bool, 64> lockstep{}, got{};
    explicit Flags(RecordingHandler& i) : inner(i) {}
    bool on_tick(const TickInfo& info) noexcept override {
      lockstep[info.tick] = info.lockstep;
      got[info.tick] = info.lockstep_state;
      return inner.on_tick(info);
    }
  } flags(h);
  LoopSettings s;
  s.period_ns = 2'000'000;
  s.lockstep_timeout_ns = 5'000'000;
  LoopRunner loop(s, flags, &sync);
  const auto t0 = monotonic_now_ns();
  loop.start();
  loop.join();
  const LoopStats st = loop.stats();
  EXPECT_TRUE(st.lockstep);
  EXPECT_EQ(st.ticks, n);
  EXPECT_EQ(sync.calls.load(), n);
  // Far faster than 50 periods of 2 ms: no wall-clock pacing (one 5 ms timeout only).
  EXPECT_LT(monotonic_now_ns() - t0, 50 * s.period_ns);
  for (std::size_t k = 0; k < n; ++k) {
    EXPECT_EQ(sync.asked[k], k);
    EXPECT_TRUE(flags.lockstep[k]);
    EXPECT_EQ(flags.got[k], k != 7) << k;
    EXPECT_EQ(h.rec[k].slot, k);
    EXPECT_EQ(h.rec[k].deadline, kLockstepEpochNs + static_cast<std::int64_t>(k) * s.period_ns);
  }
  // The expired wait is an overrun and a lockstep timeout; nothing is skipped.
  EXPECT_EQ(st.overruns, 1u);
  EXPECT_EQ(st.lockstep_timeouts, 1u);
  EXPECT_EQ(st.missed_slots, 0u);
  EXPECT_GE(st.wake_latency.max_ns, s.lockstep_timeout_ns);
  EXPECT_EQ(h.allocations.load(), 0u);
}
