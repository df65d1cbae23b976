// The daemon's trace writer per mode (DdsIo): reliable in lockstep, so a slow recorder slows the
// run and loses nothing, a stuck one costs counted samples and bounded waits; best effort in real
// time, so a slow reader never holds the loop. In a process of its own (not with dds_io_test):
// run after that file's tests in one process, the slow-recorder case twice saw the recorder's
// deliveries stall for seconds (Fast DDS state left by the earlier participants, not understood).
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <functional>
#include <thread>

#include "alloc_counter.hpp"
#include "ciid/daemon/dds_io.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"
#include "dds_io_fixture.hpp"

using namespace ciid::daemon;
using namespace std::chrono_literals;
namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace ciid::test;

namespace {
// Several participants in this process (the daemon's, the fake simulator's and recorders'):
// intraprocess delivery off before any exists, so the readers get the trace over shared memory as
// `ciid record` and `ciid scenario` in their own processes do, and Fast DDS 2.9's liveliness
// deadlock between two participants' event threads cannot happen (transport::set_intraprocess_delivery).
const bool kIntraprocessOff = (tr::set_intraprocess_delivery(false), true);

// A DDS domain of this process's own (RESOURCE_LOCK dds_pid_domain): two of these binaries at once
// on domain 0 saw each other's participants come and go, and Fast DDS 2.9 once aborted on an
// assertion in PDP::check_remote_participant_liveliness (1 of 16 runs, two instances at once).
std::uint32_t test_domain() { return 40u + static_cast<std::uint32_t>(getpid() % 80); }
tr::Participant participant(const std::string& ns) {
  tr::ParticipantOptions po;
  po.domain = test_domain();
  po.ns = ns;
  po.name = "fake-peer";
  return tr::Participant(po);
}
DdsIoOptions io_options(const std::string& ns, bool lockstep) {
  DdsIoOptions o = options(ns, lockstep);
  o.domain = test_domain();
  return o;
}

// The trace readers of the lockstep tools (SubscriberOptions::lossless): `ciid record` pops a
// queue, the scenario runner's TraceFeed (cli/cmd_scenario.cpp) takes each sample in on_sample.
tr::SubscriberOptions<msg::Trace> lossless_queue() {
  tr::SubscriberOptions<msg::Trace> o;
  o.lossless = true;
  o.queue = true;
  return o;
}
tr::SubscriberOptions<msg::Trace> lossless_feed(std::function<void(const msg::Trace&)> on_sample) {
  tr::SubscriberOptions<msg::Trace> o;
  o.lossless = true;
  o.on_sample = std::move(on_sample);
  return o;
}

struct TraceRig {
  RobotState s;
  std::vector<JointCommand> cmd = std::vector<JointCommand>(kN, JointCommand{0, 0, 0, 0, 1.0});
  TraceInput t;
  explicit TraceRig(bool lockstep) {
    s.resize(kN);
    t.mode = Mode::kActive;
    t.state = &s;
    t.command = cmd;
    t.enabled = true;
    t.lockstep = lockstep;
  }
  // As the loop does: one trace per tick.
  void tick(DdsIo& io, std::uint64_t k) {
    t.tick = k;
    t.now_ns = kLockstepEpochNs + static_cast<std::int64_t>(k) * 1'000'000;
    io.trace(t);
  }
};
}  // namespace

// Lockstep: the trace writer is reliable, and both lockstep tools' readers (lossless) are slow at
// once, each in a participant of its own as in the scenario runner: a TraceFeed-like callback
// (2 ms every 4 samples) and a recorder-like consumer popping the queue at the same pace, so both
// are seconds behind a writer that would finish in milliseconds. Each gets every sample, in order,
// with zero lost / dropped / invalid in its counters: the writer held the loop back (bounded
// waits) instead of dropping. A reader that then hangs in its callback costs trace samples
// (counted), and every wait of the loop stays bounded by trace_block_ns.
TEST(DdsIo, LockstepTraceIsReliableAndSlowLosslessReadersLoseNothing) {
  // Intraprocess delivery is off in this binary (above): with it on, Fast DDS would hand each
  // sample to the readers inside write().
  const std::string ns = "ciid_reliable_trace_test_" + std::to_string(getpid());
  tr::Participant rec = participant(ns);
  tr::Participant feed_part = participant(ns);
  constexpr int kTicks = 4000;  // more than history (1024) + ring (256) + the reader's 1024
  std::atomic<int> got{0};
  std::atomic<bool> in_order{true};
  std::atomic<bool> stuck{false};
  tr::Subscriber<msg::Trace> feed(feed_part, lossless_feed([&](const msg::Trace& m) {
                                    if (m.tick() != static_cast<std::uint64_t>(got.load())) in_order = false;
                                    if (++got % 4 == 0) std::this_thread::sleep_for(2ms);
                                    // Second phase: the feed hangs in its callback (until the end).
                                    while (stuck.load()) std::this_thread::sleep_for(1ms);
                                  }));
  tr::Subscriber<msg::Trace> recorder(rec, lossless_queue());
  std::atomic<int> popped{0};
  std::atomic<bool> popped_in_order{true}, stop_popping{false};
  std::thread consumer([&] {
    msg::Trace m;
    while (!stop_popping.load()) {
      if (!recorder.pop(m)) {
        std::this_thread::sleep_for(1ms);
        continue;
      }
      if (m.tick() != static_cast<std::uint64_t>(popped.load())) popped_in_order = false;
      if (++popped % 4 == 0) std::this_thread::sleep_for(2ms);
    }
  });
  struct Join {  // also when an ASSERT returns early
    std::atomic<bool>& stop;
    std::thread& t;
    ~Join() {
      stop = true;
      t.join();
    }
  } join_consumer{stop_popping, consumer};
  tr::PublisherOptions sp;
  sp.topic = kLockState;
  tr::Publisher<msg::RobotState> state_pub(rec, sp);
  tr::SubscriberOptions<msg::MotorCommand> co;
  co.topic = kLockCommand;
  tr::Subscriber<msg::MotorCommand> cmd_sub(rec, co);
  DdsIoOptions o = io_options(ns, true);
  o.trace_block_ns = 1'000'000'000;  // the daemon's default (lockstep.timeout_ms)
  DdsIo io(o);
  ASSERT_TRUE(io.wait_for_peers(2, std::chrono::milliseconds(10'000)));
  ASSERT_TRUE(eventually([&] { return feed.matched() == 1 && recorder.matched() == 1; }, 10s))
      << "lossless readers match the reliable writer";
  EXPECT_EQ(feed.counters().incompatible, 0u);
  EXPECT_EQ(recorder.counters().incompatible, 0u);
  EXPECT_TRUE(io.trace_counters().reliable);

  TraceRig rig(true);
  std::int64_t longest = 0;
  std::size_t allocations = 0;
  {
    // The loop's side of the reliable writer (ring push, bounded futex wait) allocates nothing.
    ciid::test::AllocationScope loop_thread;
    for (int k = 0; k < kTicks; ++k) {
      const auto t0 = tr::monotonic_ns();
      rig.tick(io, static_cast<std::uint64_t>(k));
      longest = std::max(longest, static_cast<std::int64_t>(tr::monotonic_ns() - t0));
    }
    allocations = loop_thread.count();
  }
  EXPECT_EQ(allocations, 0u) << "the lockstep trace allocated in the loop";
  EXPECT_TRUE(eventually([&] { return got.load() >= kTicks && popped.load() >= kTicks; }, 60s));
  EXPECT_EQ(got.load(), kTicks) << "the slow feed lost samples";
  EXPECT_EQ(popped.load(), kTicks) << "the slow recorder lost samples";
  EXPECT_TRUE(in_order.load());
  EXPECT_TRUE(popped_in_order.load());
  for (const tr::Subscriber<msg::Trace>* r : {&feed, &recorder}) {
    const tr::SubscriberCounters rc = r->counters();
    EXPECT_EQ(rc.received, static_cast<std::uint64_t>(kTicks));
    EXPECT_EQ(rc.lost, 0u);
    EXPECT_EQ(rc.rejected, 0u);
    EXPECT_EQ(rc.queue_dropped, 0u);
  }
  // The writer thread counts a write once it returned, which can be after the reader has it.
  EXPECT_TRUE(eventually([&] { return io.trace_counters().published == kTicks; }, 10s));
  TraceCounters c = io.trace_counters();
  EXPECT_EQ(c.dropped, 0u);
  EXPECT_EQ(c.published, static_cast<std::uint64_t>(kTicks));
  EXPECT_GT(c.loop_waits, 0u) << "the readers were never behind: the test did not test back-pressure";
  ::testing::Test::RecordProperty("loop_waits", std::to_string(c.loop_waits));
  ::testing::Test::RecordProperty("longest_trace_call_us", std::to_string(longest / 1000));

  // The feed hangs in its callback (stuck, still matched): samples are dropped and counted, and
  // no call waits much longer than trace_block_ns (the first full ring waits once, then the
  // writer is known stalled and the loop drops at once). The recorder sees the drops as lost.
  stuck = true;
  longest = 0;
  const auto t_all = tr::monotonic_ns();
  for (int k = kTicks; k < 2 * kTicks; ++k) {
    const auto t0 = tr::monotonic_ns();
    rig.tick(io, static_cast<std::uint64_t>(k));
    longest = std::max(longest, static_cast<std::int64_t>(tr::monotonic_ns() - t0));
  }
  const auto all_ns = static_cast<std::int64_t>(tr::monotonic_ns() - t_all);
  c = io.trace_counters();
  EXPECT_GT(c.dropped, 0u);
  // Generous bounds (a loaded machine): each call within block + 1 s, the whole stuck phase far
  // below one block per tick (4000 × 1 s).
  EXPECT_LT(longest, o.trace_block_ns + 1'000'000'000);
  EXPECT_LT(all_ns, 60'000'000'000);
  ::testing::Test::RecordProperty("stuck_dropped", std::to_string(c.dropped));
  stuck = false;
}

// Real time: the trace stays a best-effort stream. A lossless reader (what `ciid record` offers
// first) is refused as incompatible, which is how the recorder knows to fall back; a reader whose
// callback sleeps 5 ms per sample loses samples while the loop's trace calls never wait.
TEST(DdsIo, RealTimeTraceStaysBestEffortAndASlowReaderNeverHoldsTheLoop) {
  const std::string ns = "ciid_rt_trace_test_" + std::to_string(getpid());
  tr::Participant rec = participant(ns);
  tr::Subscriber<msg::Trace> lossless(rec, lossless_queue());
  std::atomic<int> got{0};
  tr::SubscriberOptions<msg::Trace> so;
  so.on_sample = [&](const msg::Trace&) {
    ++got;
    std::this_thread::sleep_for(5ms);
  };
  tr::Subscriber<msg::Trace> slow(rec, so);
  tr::Publisher<msg::RobotState> state_pub(rec);
  tr::Subscriber<msg::MotorCommand> cmd_sub(rec);
  DdsIo io(io_options(ns, false));
  ASSERT_TRUE(io.wait_for_peers(1, std::chrono::milliseconds(10'000)));
  ASSERT_TRUE(slow.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return lossless.counters().incompatible > 0; }, 10s))
      << "a lossless reader must see the real-time trace writer as incompatible";
  EXPECT_EQ(lossless.matched(), 0u);
  EXPECT_FALSE(io.trace_counters().reliable);

  constexpr int kTicks = 2000;  // 10 s of the slow reader's time
  TraceRig rig(false);
  const auto t0 = tr::monotonic_ns();
  {
    ciid::test::AllocationScope loop_thread;
    for (int k = 0; k < kTicks; ++k) rig.tick(io, static_cast<std::uint64_t>(k));
    EXPECT_EQ(loop_thread.count(), 0u) << "the real-time trace allocated in the loop";
  }
  const auto took = static_cast<std::int64_t>(tr::monotonic_ns() - t0);
  ASSERT_TRUE(io.flush_trace(10s));
  std::this_thread::sleep_for(200ms);
  const TraceCounters c = io.trace_counters();
  EXPECT_EQ(c.loop_waits, 0u);
  EXPECT_LT(took, 2'000'000'000) << "2000 trace calls took " << took / 1'000'000 << " ms: the loop waited";
  EXPECT_LT(got.load(), kTicks / 2) << "the slow reader got nearly everything: it held the writer back";
  EXPECT_EQ(lossless.counters().received, 0u) << "an incompatible reader got samples";
  ::testing::Test::RecordProperty("slow_reader_got", std::to_string(got.load()));
}
