// The whole tick (DaemonCore) against a scripted robot and controller: the documented fault
// reactions within the documented number of ticks, limits and finiteness of every command, and no
// allocation over 60,000 ticks.
#include "ciid/daemon/core.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "alloc_counter.hpp"

using namespace ciid::daemon;

namespace {
constexpr std::int64_t kPeriod = 1'000'000;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr std::size_t kN = 4;

struct ScriptedIo final : RobotIo {
  std::vector<std::uint8_t> reply = std::vector<std::uint8_t>(kN, 1);
  std::vector<double> q = std::vector<double>(kN, 0.1);
  std::int64_t stamp_lag_ns = 0;  // how old the state is when read
  bool fresh = true;              // false: no sample has arrived yet
  bool bus_off = false, passive = false;
  std::vector<JointCommand> last = std::vector<JointCommand>(kN);
  bool enabled = false;
  std::uint64_t enabled_writes = 0, writes = 0;
  void read(std::int64_t now, RobotState& s) noexcept override {
    for (std::size_t i = 0; i < kN; ++i) {
      s.replied[i] = reply[i];
      if (reply[i]) s.q[i] = q[i];
      s.dq[i] = 0;
      s.tau[i] = 0;
    }
    s.stamp_ns = fresh ? now - stamp_lag_ns : -1;
    s.bus_off = bus_off;
    s.bus_error_passive = passive;
  }
  void write(std::span<const JointCommand> c, bool en, Mode) noexcept override {
    for (std::size_t i = 0; i < kN; ++i) last[i] = c[i];
    enabled = en;
    ++writes;
    if (en) ++enabled_writes;
  }
};

struct ScriptedController final : Controller {
  double tau = 1.0;
  bool fail = false;
  bool nan_output = false;
  std::int64_t target_ns = -1;  // -1: takes no targets
  std::vector<double> targets = std::vector<double>(2, 0.0);
  int activations = 0;
  bool last_freeze = false;
  void activate(const RobotState&) noexcept override { ++activations; }
  bool update(const RobotState& s, bool freeze, std::span<JointCommand> out) noexcept override {
    last_freeze = freeze;
    for (std::size_t i = 0; i < out.size(); ++i)
      out[i] = {s.q[i], 0.0, 10.0, 0.5, nan_output && i == 2 ? kNaN : tau};
    return !fail;
  }
  std::int64_t last_target_ns() const noexcept override { return target_ns; }
  std::span<const double> target_values() const noexcept override { return targets; }
};

CoreSettings settings() {
  CommandLimits cl;
  cl.tau_max = 5.0;
  cl.kp_max = 50.0;
  cl.kd_max = 2.0;
  cl.q_min = -1.0;
  cl.q_max = 1.0;
  cl.dq_max = 10.0;
  cl.damping_kd = 0.3;
  CoreSettings s;
  s.command.assign(kN, cl);
  s.joints.assign(kN, JointLimit{-1.0, 1.0, 10.0});
  s.thresholds.motor_silent_ticks = 5;
  s.thresholds.state_deadline_ns = 3'000'000;
  s.thresholds.solver_failure_ticks = 4;
  s.thresholds.joint_limit_margin = 0.0;
  s.thresholds.target_timeout_ns = 50'000'000;
  s.state_machine.damping_ticks = 20;
  return s;
}

struct Rig {
  ScriptedIo io;
  ScriptedController ctrl;
  DaemonCore core;
  std::int64_t now = 1'000'000'000;
  explicit Rig(CoreSettings s = settings()) : core(std::move(s), io, ctrl) {}
  bool tick(Request r = Request::kNone) {
    if (r != Request::kNone) core.requests().post(r);
    now += kPeriod;
    const bool more = core.step(now);
    // Every command that leaves, every tick: finite and within limits.
    for (const auto& c : io.last) {
      EXPECT_TRUE(std::isfinite(c.q) && std::isfinite(c.dq) && std::isfinite(c.kp) && std::isfinite(c.kd) &&
                  std::isfinite(c.tau));
      EXPECT_LE(std::abs(c.tau), 5.0);
      EXPECT_LE(c.kp, 50.0);
      EXPECT_LE(c.kd, 2.0);
    }
    return more;
  }
  // Ticks until the mode is `m`, at most `max` ticks; returns the number of ticks taken (or -1).
  int ticks_until(Mode m, int max) {
    for (int i = 1; i <= max; ++i) {
      tick();
      if (core.mode() == m) return i;
    }
    return -1;
  }
  void activate() {
    tick();
    tick(Request::kActivate);
    ASSERT_EQ(core.mode(), Mode::kActive);
  }
};
}  // namespace

TEST(DaemonCore, NoTorqueBeforeValidStateAndExplicitActivate) {
  Rig r;
  r.io.reply.assign(kN, 0);
  r.io.fresh = false;
  for (int i = 0; i < 50; ++i) r.tick(i == 10 ? Request::kActivate : Request::kNone);
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
  EXPECT_EQ(r.io.enabled_writes, 0u);
  EXPECT_EQ(r.core.diagnostics().rejected_requests, 1u);
  // Three of four motors answer: still refused.
  r.io.reply = {1, 1, 1, 0};
  r.io.fresh = true;
  r.tick(Request::kActivate);
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
  EXPECT_EQ(r.io.enabled_writes, 0u);
  r.io.reply.assign(kN, 1);
  for (int i = 0; i < 20; ++i) r.tick();
  EXPECT_EQ(r.io.enabled_writes, 0u) << "valid state alone must not enable";
  r.tick(Request::kActivate);
  EXPECT_EQ(r.core.mode(), Mode::kActive);
  EXPECT_EQ(r.ctrl.activations, 1);
  EXPECT_TRUE(r.io.enabled);
  EXPECT_DOUBLE_EQ(r.io.last[0].tau, 1.0);
}

TEST(DaemonCore, TorqueIsClampedToTheLimit) {
  Rig r;
  r.ctrl.tau = 400.0;
  r.activate();
  for (const auto& c : r.io.last) EXPECT_DOUBLE_EQ(c.tau, 5.0);
  r.ctrl.tau = -400.0;
  r.tick();
  for (const auto& c : r.io.last) EXPECT_DOUBLE_EQ(c.tau, -5.0);
  EXPECT_GT(r.core.diagnostics().filter.clamped, 0u);
}

TEST(DaemonCore, NonFiniteStateFaultsOnTheSameTickAndDampsThenDisables) {
  Rig r;
  r.activate();
  r.io.q[1] = kNaN;
  r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kFault);
  EXPECT_TRUE(r.core.diagnostics().cause.has(FaultKind::kNonFinite));
  for (const auto& c : r.io.last) EXPECT_EQ(c, (JointCommand{0, 0, 0, 0.3, 0}));
  EXPECT_TRUE(r.io.enabled);
  // 20 damping ticks including the fault tick, then disabled.
  for (int i = 0; i < 19; ++i) r.tick();
  EXPECT_TRUE(r.io.enabled);
  r.tick();
  EXPECT_FALSE(r.io.enabled);
  for (const auto& c : r.io.last) EXPECT_EQ(c, JointCommand{});
}

TEST(DaemonCore, NonFiniteControllerOutputIsReplacedByTheLastSafeCommand) {
  Rig r;
  r.activate();
  const auto safe = r.io.last;
  r.ctrl.nan_output = true;
  r.ctrl.tau = 2.0;
  for (int i = 0; i < 3; ++i) {
    r.tick();
    EXPECT_EQ(r.io.last, safe);
  }
  EXPECT_EQ(r.core.diagnostics().filter.nonfinite, 3u);
  EXPECT_EQ(r.core.mode(), Mode::kActive);
}

TEST(DaemonCore, SolverFailureHoldsLastSafeThenDampsWithinNPlusOneTicks) {
  Rig r;  // solver_failure_ticks = 4
  r.activate();
  const auto safe = r.io.last;
  r.ctrl.fail = true;
  r.ctrl.tau = 3.0;  // what a failed solve would have said: must not be used
  int ticks = 0;
  while (r.core.mode() == Mode::kActive && ticks < 100) {
    r.tick();
    ++ticks;
    if (r.core.mode() == Mode::kActive) {
      EXPECT_EQ(r.io.last, safe) << "tick " << ticks;
    }
  }
  // Failures on ticks 1..4; the 4th is seen on tick 5 (the monitor reads the previous outcome).
  EXPECT_EQ(ticks, 5);
  EXPECT_EQ(r.core.mode(), Mode::kDamping);
  EXPECT_TRUE(r.core.diagnostics().cause.has(FaultKind::kSolverFailure));
  // The stop is resettable once the solver is out of the loop.
  r.ctrl.fail = false;
  r.tick(Request::kReset);
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
}

TEST(DaemonCore, SilentMotorFaultsAfterNTicks) {
  Rig r;  // motor_silent_ticks = 5
  r.activate();
  r.io.reply[3] = 0;
  EXPECT_EQ(r.ticks_until(Mode::kFault, 50), 5);
  EXPECT_TRUE(r.core.diagnostics().cause.has(FaultKind::kMotorSilent));
}

TEST(DaemonCore, StaleStateDamps) {
  Rig r;  // 3 ms deadline
  r.activate();
  r.io.stamp_lag_ns = 3'000'000;
  r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kActive);
  r.io.stamp_lag_ns = 3'000'001;
  r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kDamping);
  EXPECT_TRUE(r.core.diagnostics().cause.has(FaultKind::kStaleState));
}

TEST(DaemonCore, JointBeyondLimitFaults) {
  Rig r;
  r.activate();
  r.io.q[0] = 1.01;
  r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kFault);
  EXPECT_TRUE(r.core.diagnostics().cause.has(FaultKind::kJointLimit));
}

TEST(DaemonCore, BusOffFaultsAndErrorPassiveDamps) {
  Rig a;
  a.activate();
  a.io.bus_off = true;
  a.tick();
  EXPECT_EQ(a.core.mode(), Mode::kFault);
  Rig b;
  b.activate();
  b.io.passive = true;
  b.tick();
  EXPECT_EQ(b.core.mode(), Mode::kDamping);
}

TEST(DaemonCore, TargetLostHoldsTheLastTargetOrDampsAsConfigured) {
  {
    Rig r;                 // 50 ms timeout, reaction hold
    r.ctrl.target_ns = 0;  // takes targets, none yet
    r.activate();
    // Targets keep coming for 100 ticks: active.
    for (int i = 0; i < 100; ++i) {
      r.ctrl.target_ns = r.now;
      r.tick();
    }
    EXPECT_EQ(r.core.mode(), Mode::kActive);
    EXPECT_FALSE(r.ctrl.last_freeze);
    // Then they stop. The last one was stamped a period before the last tick, so its age passes
    // 50 ms (exclusive) on the 50th tick after.
    const int t = r.ticks_until(Mode::kHold, 200);
    EXPECT_EQ(t, 50);
    EXPECT_TRUE(r.ctrl.last_freeze);
    EXPECT_TRUE(r.io.enabled);
    // Resume is refused while the stream is lost, accepted once it is back.
    r.tick(Request::kResume);
    EXPECT_EQ(r.core.mode(), Mode::kHold);
    r.ctrl.target_ns = r.now + kPeriod;
    r.tick(Request::kResume);
    EXPECT_EQ(r.core.mode(), Mode::kActive);
  }
  {
    CoreSettings s = settings();
    s.state_machine.policy.reaction[static_cast<std::size_t>(FaultKind::kTargetLost)] = Reaction::kDamp;
    Rig r(s);
    r.ctrl.target_ns = 0;
    r.activate();
    // No target at all since activation: damping 50 ms (+1) after activation.
    EXPECT_EQ(r.ticks_until(Mode::kDamping, 200), 51);
  }
}

TEST(DaemonCore, NonFiniteTargetFaults) {
  Rig r;
  r.ctrl.target_ns = 0;
  r.activate();
  r.ctrl.targets[1] = kNaN;
  r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kFault);
}

TEST(DaemonCore, EStopFromActiveAndShutdownSequence) {
  Rig r;
  r.activate();
  r.tick(Request::kEStop);
  EXPECT_EQ(r.core.mode(), Mode::kFault);
  for (const auto& c : r.io.last) EXPECT_DOUBLE_EQ(c.tau, 0.0);
  r.tick(Request::kReset);
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
  r.tick(Request::kActivate);
  EXPECT_EQ(r.core.mode(), Mode::kActive);
  EXPECT_EQ(r.ctrl.activations, 2);
  // Shutdown: damping for 20 ticks, then motors off and step() says stop.
  bool more = r.tick(Request::kShutdown);
  EXPECT_TRUE(more);
  EXPECT_EQ(r.core.mode(), Mode::kDamping);
  int n = 1;
  while (more && n < 100) {
    more = r.tick();
    ++n;
  }
  EXPECT_FALSE(more);
  EXPECT_EQ(n, 21);
  EXPECT_FALSE(r.io.enabled);
  EXPECT_TRUE(r.core.diagnostics().shutdown_complete);
}

TEST(DaemonCore, SixtyThousandTicksWithFaultsWithoutAllocating) {
  Rig r;
  r.ctrl.target_ns = 0;
  r.tick();
  ciid::test::AllocationScope scope;
  // Cycle through activation, targets, solver failures, NaN output, silence, reset: every path.
  for (int t = 0; t < 60000; ++t) {
    const int phase = t % 600;
    r.ctrl.target_ns = phase < 400 ? r.now : r.ctrl.target_ns;
    r.ctrl.fail = phase >= 300 && phase < 302;
    r.ctrl.nan_output = phase == 310;
    r.io.reply[0] = phase >= 500 && phase < 510 ? 0 : 1;
    Request req = Request::kNone;
    if (phase == 1) req = Request::kActivate;
    if (phase == 590) req = Request::kReset;
    if (phase == 200) req = Request::kHold;
    if (phase == 210) req = Request::kResume;
    r.tick(req);
  }
  EXPECT_EQ(scope.count(), 0u);
  const auto d = r.core.diagnostics();
  EXPECT_EQ(d.ticks, 60001u);
  EXPECT_GT(r.ctrl.activations, 50);
  EXPECT_GT(d.occurrences[static_cast<std::size_t>(FaultKind::kMotorSilent)], 50u);
}

TEST(DaemonCore, ActivateAtTickActivatesOnceWithoutARequest) {
  CoreSettings s = settings();
  s.activate_at_tick = 3;
  Rig r(std::move(s));
  for (int k = 0; k < 3; ++k) {
    r.tick();
    EXPECT_EQ(r.core.mode(), Mode::kConfigured) << "tick " << k;
  }
  r.tick();  // tick 3
  EXPECT_EQ(r.core.mode(), Mode::kActive);
  EXPECT_TRUE(r.io.enabled);
  // Once only: after an e-stop and a reset it stays configured until someone asks.
  r.tick(Request::kEStop);
  EXPECT_EQ(r.core.mode(), Mode::kFault);
  for (int k = 0; k < 30; ++k) r.tick();  // past damping (20 ticks): motors off
  r.tick(Request::kReset);
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
  for (int k = 0; k < 20; ++k) r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
}

TEST(DaemonCore, ActivateAtTickRetriesWhileMotorsAreNotValid) {
  CoreSettings s = settings();
  s.activate_at_tick = 0;
  Rig r(std::move(s));
  r.io.reply.assign(kN, 0);  // nothing answered yet: activation is refused
  r.io.fresh = false;
  for (int k = 0; k < 5; ++k) r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kConfigured);
  r.io.reply.assign(kN, 1);
  r.io.fresh = true;
  r.tick();
  EXPECT_EQ(r.core.mode(), Mode::kActive);
}
