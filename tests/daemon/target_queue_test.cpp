// TargetQueue: tick order with arrival order kept per tick, due entries only, overflow dropped and
// counted (never grown), late entries counted, and no allocation in push/pop.
#include "ciid/daemon/target_queue.hpp"

#include <gtest/gtest.h>

#include "alloc_counter.hpp"

namespace ciid::daemon {
namespace {

// One task whose position x carries a tag, so an entry can be recognised after the round trip.
TargetsInput tagged(double tag) {
  TargetsInput t;
  t.n = 1;
  t.tasks[0].position[0] = tag;
  return t;
}

TEST(TargetQueue, HandsOverInTickOrderOnlyWhenDue) {
  TargetQueue q(8);
  ASSERT_TRUE(q.push(30, tagged(30)));
  ASSERT_TRUE(q.push(10, tagged(10)));
  ASSERT_TRUE(q.push(20, tagged(20.1)));
  ASSERT_TRUE(q.push(20, tagged(20.2)));  // same tick: after the first
  TargetsInput out;
  EXPECT_FALSE(q.pop_due(9, out));
  ASSERT_TRUE(q.pop_due(10, out));
  EXPECT_EQ(out.tasks[0].position[0], 10);
  EXPECT_FALSE(q.pop_due(19, out));
  ASSERT_TRUE(q.pop_due(20, out));
  EXPECT_EQ(out.tasks[0].position[0], 20.1);
  ASSERT_TRUE(q.pop_due(20, out));
  EXPECT_EQ(out.tasks[0].position[0], 20.2);
  EXPECT_FALSE(q.pop_due(29, out));
  EXPECT_EQ(q.size(), 1u);
  EXPECT_EQ(q.late(), 0u);
  // Asked for at tick 35: it was for 30, so it is handed over and counted late.
  ASSERT_TRUE(q.pop_due(35, out));
  EXPECT_EQ(out.tasks[0].position[0], 30);
  EXPECT_EQ(q.late(), 1u);
  EXPECT_EQ(q.high_water(), 4u);
  EXPECT_EQ(q.size(), 0u);
}

TEST(TargetQueue, FullQueueDropsTheNewEntryAndCountsIt) {
  TargetQueue q(3);
  for (int k = 1; k <= 3; ++k) ASSERT_TRUE(q.push(static_cast<std::uint64_t>(k), tagged(k)));
  EXPECT_FALSE(q.push(4, tagged(4)));
  EXPECT_FALSE(q.push(0, tagged(0)));  // even an earlier one: what is queued is kept
  EXPECT_EQ(q.dropped(), 2u);
  EXPECT_EQ(q.capacity(), 3u);
  TargetsInput out;
  for (int k = 1; k <= 3; ++k) {
    ASSERT_TRUE(q.pop_due(100, out));
    EXPECT_EQ(out.tasks[0].position[0], k);
  }
  EXPECT_FALSE(q.pop_due(100, out));
  // The freed slots are usable again.
  EXPECT_TRUE(q.push(7, tagged(7)));
  EXPECT_EQ(q.size(), 1u);
}

TEST(TargetQueue, StreamingAndReorderingNeverAllocates) {
  TargetQueue q(16);
  TargetsInput out;
  std::size_t popped = 0;
  double last = 0;
  bool ordered = true;
  ciid::test::AllocationScope scope;
  // A sender 8 ticks ahead, every fourth sample out of order, plus bursts that overflow.
  for (std::uint64_t tick = 0; tick < 20000; ++tick) {
    const std::uint64_t at = tick + 8 - (tick % 4 == 0 ? 3 : 0);
    q.push(at, tagged(static_cast<double>(at)));  // tag: the entry's tick
    if (tick % 1000 == 0)
      for (int b = 0; b < 20; ++b) q.push(tick + 100, tagged(static_cast<double>(tick + 100)));
    while (q.pop_due(tick, out)) {
      ++popped;
      const double at_tick = out.tasks[0].position[0];
      // Due (not early) and in tick order.
      ordered = ordered && at_tick <= static_cast<double>(tick) && at_tick >= last;
      last = at_tick;
    }
  }
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_TRUE(ordered);
  EXPECT_GT(popped, 19000u);
  EXPECT_GT(q.dropped(), 0u) << "the bursts overflow a 16-entry queue";
  EXPECT_LE(q.high_water(), 16u);
}

TEST(TargetQueue, ZeroCapacityIsAConfigurationError) { EXPECT_THROW(TargetQueue(0), std::invalid_argument); }

}  // namespace
}  // namespace ciid::daemon
