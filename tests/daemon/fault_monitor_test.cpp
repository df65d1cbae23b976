#include "ciid/daemon/fault_monitor.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <vector>

#include "alloc_counter.hpp"

using namespace ciid::daemon;

TEST(MotorSilence, FaultAfterExactlyNSilentTicksOnlyOnceSeen) {
  MotorSilenceDetector d;
  d.configure(2, 3);
  const std::vector<std::uint8_t> none{0, 0}, both{1, 1}, first{1, 0};
  // Never seen: not silent, not valid.
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(d.update(none));
  EXPECT_FALSE(d.all_valid());
  EXPECT_FALSE(d.update(first));
  EXPECT_FALSE(d.all_valid());  // motor 1 never answered
  EXPECT_FALSE(d.update(both));
  EXPECT_TRUE(d.all_valid());
  // Motor 1 goes quiet: silent for ticks 1, 2 → fine; the third silent tick is the fault.
  EXPECT_FALSE(d.update(first));
  EXPECT_FALSE(d.update(first));
  EXPECT_TRUE(d.all_valid());
  EXPECT_TRUE(d.update(first));
  EXPECT_FALSE(d.all_valid());
  EXPECT_EQ(d.silent_ticks(1), 3u);
  // It answers again: clear.
  EXPECT_FALSE(d.update(both));
  EXPECT_TRUE(d.all_valid());
}

TEST(StaleState, DeadlineIsExclusive) {
  StaleStateDetector d(5'000'000);
  EXPECT_FALSE(d.update(100'000'000, -1));  // nothing yet
  EXPECT_FALSE(d.update(100'000'000, 95'000'000));
  EXPECT_EQ(d.age_ns(), 5'000'000);
  EXPECT_TRUE(d.update(100'000'001, 95'000'000));
}

TEST(SolverFailure, NConsecutiveFailuresSuccessResets) {
  SolverFailureDetector d(3);
  EXPECT_FALSE(d.update(true, false));
  EXPECT_FALSE(d.update(true, false));
  EXPECT_FALSE(d.update(true, true));  // a success restarts the count
  EXPECT_FALSE(d.update(true, false));
  EXPECT_FALSE(d.update(true, false));
  EXPECT_TRUE(d.update(true, false));
  EXPECT_TRUE(d.update(true, false));
  // The controller stops (damping): the event clears so the stop can be reset.
  EXPECT_FALSE(d.update(false, true));
  EXPECT_EQ(d.consecutive(), 0u);
}

TEST(JointLimits, PositionWithMarginAndVelocity) {
  JointLimitDetector d;
  d.configure({{-1.0, 1.0, 5.0}, {0.0, 2.0, 1.0}}, 0.1);
  EXPECT_FALSE(d.update(std::vector<double>{1.1, 0.0}, std::vector<double>{0, 0}));  // on the margin
  EXPECT_TRUE(d.update(std::vector<double>{1.1001, 0.0}, std::vector<double>{0, 0}));
  EXPECT_EQ(d.first_violating_joint(), 0);
  EXPECT_TRUE(d.update(std::vector<double>{0.0, -0.2}, std::vector<double>{0, 0}));
  EXPECT_EQ(d.first_violating_joint(), 1);
  EXPECT_TRUE(d.update(std::vector<double>{0.0, 1.0}, std::vector<double>{0, -1.01}));
  EXPECT_FALSE(d.update(std::vector<double>{0.0, 1.0}, std::vector<double>{-5.0, 1.0}));
}

TEST(TargetStream, OnlyWhileRequired) {
  TargetStreamDetector d(200'000'000);
  EXPECT_FALSE(d.update(false, 10'000'000'000, 0));
  EXPECT_FALSE(d.update(true, 1'200'000'000, 1'000'000'000));
  EXPECT_TRUE(d.update(true, 1'200'000'001, 1'000'000'000));
  TargetStreamDetector off(0);  // safety.target_timeout_ms: 0
  EXPECT_FALSE(off.update(true, 10'000'000'000, 0));
}

namespace {
struct Fixture {
  std::vector<std::uint8_t> replied{1, 1};
  std::vector<double> q{0, 0}, dq{0, 0}, tau{0, 0}, targets{0.5};
  FaultInputs in(std::int64_t now) const {
    FaultInputs f;
    f.now_ns = now;
    f.motor_replied = replied;
    f.state_stamp_ns = now;
    f.q = q;
    f.dq = dq;
    f.tau = tau;
    f.finite_check = targets;
    return f;
  }
};
FaultMonitor monitor() {
  FaultMonitor m;
  FaultThresholds t;
  t.motor_silent_ticks = 2;
  t.solver_failure_ticks = 2;
  m.configure(2, t, {{-1, 1, 10}, {-1, 1, 10}});
  return m;
}
}  // namespace

TEST(FaultMonitor, EachFaultIsRaisedAndCounted) {
  auto m = monitor();
  Fixture x;
  EXPECT_FALSE(m.update(x.in(1'000'000)).any());
  EXPECT_TRUE(m.all_motors_valid());

  const double nan = std::numeric_limits<double>::quiet_NaN();
  struct Case {
    FaultKind kind;
    std::function<void(Fixture&, FaultInputs&)> inject;
  };
  const std::vector<Case> cases = {
      {FaultKind::kNonFinite, [&](Fixture& f, FaultInputs&) { f.q[1] = nan; }},
      {FaultKind::kNonFinite,
       [&](Fixture& f, FaultInputs&) { f.tau[0] = -std::numeric_limits<double>::infinity(); }},
      {FaultKind::kNonFinite, [&](Fixture& f, FaultInputs&) { f.targets[0] = nan; }},
      {FaultKind::kJointLimit, [&](Fixture& f, FaultInputs&) { f.q[0] = 1.2; }},
      {FaultKind::kStaleState, [&](Fixture&, FaultInputs& i) { i.state_stamp_ns = i.now_ns - 6'000'000; }},
      {FaultKind::kTargetLost,
       [&](Fixture&, FaultInputs& i) {
         i.targets_required = true;
         i.target_since_ns = i.now_ns - 300'000'000;
       }},
      {FaultKind::kBusOff, [&](Fixture&, FaultInputs& i) { i.bus_off = true; }},
      {FaultKind::kBusErrorPassive, [&](Fixture&, FaultInputs& i) { i.bus_error_passive = true; }},
  };
  std::int64_t now = 2'000'000;
  for (const auto& c : cases) {
    auto mm = monitor();
    Fixture f;
    mm.update(f.in(now));
    Fixture g = f;
    FaultInputs probe = g.in(now);
    c.inject(g, probe);
    // Re-point spans at the injected fixture (inject may have changed its vectors).
    probe.motor_replied = g.replied;
    probe.q = g.q;
    probe.dq = g.dq;
    probe.tau = g.tau;
    probe.finite_check = g.targets;
    const FaultSet s = mm.update(probe);
    EXPECT_TRUE(s.has(c.kind)) << to_string(c.kind);
    EXPECT_EQ(mm.occurrences(c.kind), 1u) << to_string(c.kind);
    // Only that fault (a NaN position is not also called a limit violation).
    FaultSet only;
    only.set(c.kind);
    EXPECT_EQ(s, only) << to_string(c.kind);
    now += 1'000'000;
  }
}

TEST(FaultMonitor, SolverAndSilenceThroughTheMonitor) {
  auto m = monitor();
  Fixture x;
  std::int64_t now = 1'000'000;
  m.update(x.in(now));
  FaultInputs in = x.in(now += 1'000'000);
  in.controller_ran = true;
  in.controller_ok = false;
  EXPECT_FALSE(m.update(in).has(FaultKind::kSolverFailure));
  in.now_ns = in.state_stamp_ns = now += 1'000'000;
  EXPECT_TRUE(m.update(in).has(FaultKind::kSolverFailure));
  x.replied[0] = 0;
  FaultInputs quiet = x.in(now += 1'000'000);
  EXPECT_FALSE(m.update(quiet).has(FaultKind::kMotorSilent));
  quiet.now_ns = quiet.state_stamp_ns = now += 1'000'000;
  EXPECT_TRUE(m.update(quiet).has(FaultKind::kMotorSilent));
  EXPECT_FALSE(m.all_motors_valid());
  EXPECT_EQ(m.occurrences(FaultKind::kMotorSilent), 1u);
  // Still silent: still one occurrence (edges are counted, not ticks).
  quiet.now_ns = quiet.state_stamp_ns = now += 1'000'000;
  m.update(quiet);
  EXPECT_EQ(m.occurrences(FaultKind::kMotorSilent), 1u);
}

TEST(FaultMonitor, UpdateDoesNotAllocate) {
  auto m = monitor();
  Fixture x;
  ciid::test::AllocationScope scope;
  for (std::int64_t t = 0; t < 100000; ++t) {
    x.replied[t % 2] = static_cast<std::uint8_t>(t % 3 != 0);
    m.update(x.in(t * 1'000'000));
  }
  EXPECT_EQ(scope.count(), 0u);
}
