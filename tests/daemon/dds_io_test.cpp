// io.mode dds end to end in one process: a fake simulator (its own participant) publishes joint
// state and mode requests and reads the motor commands, while the real loop runs the daemon tick
// at 1 kHz. Over shared memory, in a topic namespace of its own.
#include "ciid/daemon/dds_io.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <limits>
#include <memory>
#include <thread>

#include <ciid_msgsPubSubTypes.h>

#include "ciid/daemon/builtin.hpp"
#include "ciid/daemon/loop_runner.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"
#include "dds_io_fixture.hpp"

using namespace ciid::daemon;
using namespace std::chrono_literals;
namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace ciid::test;

namespace {

// Several participants in this process (the daemon's and the fake peers'): intraprocess delivery
// off before any exists, so samples go over shared memory as between ciidd and ciid-sim, and
// Fast DDS 2.9's liveliness deadlock between two participants' event threads cannot happen
// (transport::set_intraprocess_delivery). Over shared memory a sample written when only the
// writer's side had matched was lost (5 of 10 whole-binary runs lost one): every single-sample
// write below first waits until both sides matched (DdsIo::matched() for the daemon's side).
const bool kIntraprocessOff = (tr::set_intraprocess_delivery(false), true);

msg::ModeRequest request(std::uint32_t mode, std::uint64_t stamp) {
  msg::ModeRequest r{};
  r.header().stamp_ns(stamp);
  r.header().seq(stamp);
  r.mode(mode);
  tr::set_name(r.source(), "dds_io_test");
  return r;
}
}  // namespace

TEST(DdsIo, ActivatesOverDdsCommandsTheRobotAndFaultsWhenStateStops) {
  const std::string ns = "ciid_daemon_test_" + std::to_string(getpid());
  // The fake simulator, and a stale "activate" already latched on the mode topic before the daemon
  // exists: it must not activate anything.
  tr::ParticipantOptions po;
  po.ns = ns;
  po.name = "fake-sim";
  tr::Participant sim(po);
  tr::Publisher<msg::RobotState> state_pub(sim);
  tr::Publisher<msg::ModeRequest> mode_pub(sim);
  tr::Subscriber<msg::MotorCommand> cmd_sub(sim);
  ASSERT_TRUE(mode_pub.write(request(msg::MODE_ACTIVATE, tr::monotonic_ns())));
  std::this_thread::sleep_for(5ms);

  DdsIoOptions o;
  o.ns = ns;
  o.joints = kN;
  o.limits.assign(kN, limits());
  DdsIo io(o);
  JointHoldController ctrl(std::vector<double>(kN, 20.0), std::vector<double>(kN, 1.0));
  CoreSettings cs;
  cs.command.assign(kN, limits());
  cs.joints.assign(kN, JointLimit{-2, 2, 20});
  cs.thresholds.motor_silent_ticks = 20;
  cs.thresholds.state_deadline_ns = 50'000'000;
  cs.state_machine.damping_ticks = 200;
  DaemonCore core(cs, io, ctrl);
  LoopRunner loop(LoopSettings{}, core);

  ASSERT_TRUE(state_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(cmd_sub.wait_for_matched(1, 10s));
  ASSERT_TRUE(mode_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually(
      [&] {
        const DdsMatched m = io.matched();
        return m.state == 1 && m.command == 1 && m.mode == 1;
      },
      10s));
  loop.start();

  std::atomic<bool> publishing{true}, inject_nan{false};
  std::thread simulator([&] {
    msg::RobotState s{};
    std::uint64_t seq = 0;
    while (publishing) {
      s.header().stamp_ns(tr::monotonic_ns());
      s.header().seq(++seq);
      s.joints().n(kN);
      for (std::size_t i = 0; i < kN; ++i) s.joints().position()[i] = 0.1 * static_cast<double>(i + 1);
      if (inject_nan.exchange(false)) s.joints().position()[1] = std::numeric_limits<double>::quiet_NaN();
      state_pub.write(s);
      std::this_thread::sleep_for(1ms);
    }
  });

  ASSERT_TRUE(eventually([&] { return core.diagnostics().all_motors_valid; }));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(core.mode(), Mode::kConfigured) << "a latched request from before start activated the robot";
  EXPECT_GE(io.requests_ignored_stale(), 1u);

  // While configured, commands are all zero.
  msg::MotorCommand c{};
  ASSERT_TRUE(eventually([&] { return cmd_sub.read_latest(c); }));
  EXPECT_EQ(c.n(), kN);
  for (std::size_t i = 0; i < kN; ++i) EXPECT_EQ(c.kp()[i], 0.0);

  ASSERT_TRUE(mode_pub.write(request(msg::MODE_ACTIVATE, tr::monotonic_ns())));
  ASSERT_TRUE(eventually([&] { return core.mode() == Mode::kActive; }));
  // joint_hold: stiff at the posture captured at activation.
  ASSERT_TRUE(eventually([&] { return cmd_sub.read_latest(c) && c.kp()[0] == 20.0; }));
  for (std::size_t i = 0; i < kN; ++i) {
    EXPECT_DOUBLE_EQ(c.q_des()[i], 0.1 * static_cast<double>(i + 1));
    EXPECT_DOUBLE_EQ(c.kd()[i], 1.0);
  }
  EXPECT_EQ(c.mode(), msg::MODE_ACTIVATE);

  // A NaN sample is rejected by the transport and never reaches the tick.
  const auto rejected = io.samples_rejected();
  inject_nan = true;
  ASSERT_TRUE(eventually([&] { return io.samples_rejected() > rejected; }));
  std::this_thread::sleep_for(20ms);
  EXPECT_EQ(core.mode(), Mode::kActive);

  // The simulator stops: silent after 20 ticks → fault → damping (kd only) → disabled (all zero).
  publishing = false;
  simulator.join();
  ASSERT_TRUE(eventually([&] { return core.mode() == Mode::kFault; }, 2000ms));
  EXPECT_TRUE(core.diagnostics().cause.has(FaultKind::kMotorSilent));
  ASSERT_TRUE(eventually([&] { return cmd_sub.read_latest(c) && c.kp()[0] == 0.0 && c.kd()[0] == 0.7; }));
  EXPECT_EQ(c.tau_ff()[0], 0.0);
  EXPECT_EQ(c.mode(), msg::MODE_FAULT);
  ASSERT_TRUE(eventually([&] { return !core.diagnostics().motors_enabled; }, 2000ms));
  ASSERT_TRUE(eventually([&] { return cmd_sub.read_latest(c) && c.kd()[0] == 0.0; }));
  loop.request_stop();
  loop.join();
  EXPECT_EQ(loop.stats().ticks, core.diagnostics().ticks);
}

namespace {
msg::RobotState robot_state(std::uint64_t tick, double x) {
  msg::RobotState s{};
  s.header().stamp_ns(tr::monotonic_ns());
  s.header().seq(tick + 1);
  s.tick(tick);
  s.joints().n(kN);
  for (std::size_t i = 0; i < kN; ++i) s.joints().position()[i] = x;
  s.has_base(1);
  s.base().position()[2] = 0.3 + x;
  s.base().orientation()[3] = 1.0;
  s.base().linear_velocity()[0] = 0.5;
  s.base().angular_velocity()[2] = -0.25;
  return s;
}
}  // namespace

TEST(DdsIo, LockstepWaitsForTheStateOfEachTickAndStampsCommandsWithTheirTick) {
  const std::string ns = "ciid_lockstep_test_" + std::to_string(getpid());
  tr::Participant sim = fake_participant(ns);
  tr::PublisherOptions sp;
  sp.topic = kLockState;
  tr::Publisher<msg::RobotState> state_pub(sim, sp);
  tr::SubscriberOptions<msg::MotorCommand> co;
  co.topic = kLockCommand;
  co.queue = true;
  tr::Subscriber<msg::MotorCommand> cmd_sub(sim, co);
  DdsIo io(options(ns, true));
  ASSERT_TRUE(io.wait_for_peers(0, std::chrono::milliseconds(10'000)));
  // Both directions matched, so a reliable sample written now is delivered (the real simulator
  // does not need this: it sends the state again every 100 ms until the command comes).
  ASSERT_TRUE(state_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(cmd_sub.wait_for_matched(1, 10s));
  std::atomic<bool> stop{false};
  RobotState s;
  s.resize(kN);
  std::vector<JointCommand> cmd(kN, JointCommand{0.0, 0.0, 0.0, 0.0, 1.5});

  ASSERT_TRUE(state_pub.write(robot_state(0, 0.1)));
  const auto t0 = static_cast<std::int64_t>(tr::monotonic_ns());
  ASSERT_TRUE(io.wait_for_tick(0, t0 + 5'000'000'000, stop));
  io.read(kLockstepEpochNs, s);
  EXPECT_EQ(s.q[0], 0.1);
  EXPECT_EQ(s.replied[0], 1);
  EXPECT_EQ(s.stamp_ns, kLockstepEpochNs) << "lockstep state is stamped with the lockstep clock";
  io.write(cmd, true, Mode::kActive);
  ASSERT_TRUE(cmd_sub.wait_for_accepted(1, 5s));
  msg::MotorCommand c{};
  ASSERT_TRUE(cmd_sub.pop(c));
  EXPECT_EQ(c.tick(), 0u);
  EXPECT_EQ(c.tau_ff()[0], 1.5);

  // Tick 1: a repeat of tick 0 and a state for another tick do not count; the wait expires.
  ASSERT_TRUE(state_pub.write(robot_state(0, 0.1)));
  ASSERT_TRUE(state_pub.write(robot_state(7, 0.7)));
  auto now = static_cast<std::int64_t>(tr::monotonic_ns());
  EXPECT_FALSE(io.wait_for_tick(1, now + 250'000'000, stop));
  EXPECT_GE(static_cast<std::int64_t>(tr::monotonic_ns()) - now, 250'000'000);
  // The daemon sent its last command again while it waited (every 100 ms: a simulator that missed it).
  EXPECT_TRUE(cmd_sub.wait_for_accepted(2, 5s));
  // The state of tick 1 arrives while the loop waits: it wakes at once.
  std::thread late([&] {
    std::this_thread::sleep_for(20ms);
    state_pub.write(robot_state(1, 0.2));
  });
  now = static_cast<std::int64_t>(tr::monotonic_ns());
  EXPECT_TRUE(io.wait_for_tick(1, now + 5'000'000'000, stop));
  late.join();
  EXPECT_LT(static_cast<std::int64_t>(tr::monotonic_ns()) - now, 2'000'000'000);
  io.read(kLockstepEpochNs + 1'000'000, s);
  EXPECT_EQ(s.q[0], 0.2);
  // Base state from RobotState.base, in the model's conventions.
  EXPECT_TRUE(s.base_valid);
  EXPECT_DOUBLE_EQ(s.base_q[2], 0.5);
  EXPECT_EQ(s.base_q[6], 1.0);
  EXPECT_EQ(s.base_v[0], 0.5);
  EXPECT_EQ(s.base_v[5], -0.25);
  io.write(cmd, false, Mode::kActive);
  ASSERT_TRUE(eventually([&] { return cmd_sub.pop(c) && c.tick() == 1; }));
  EXPECT_EQ(c.tau_ff()[0], 0.0) << "disabled: all zero";
  // A stop request ends a wait early.
  stop = true;
  now = static_cast<std::int64_t>(tr::monotonic_ns());
  EXPECT_FALSE(io.wait_for_tick(2, now + 5'000'000'000, stop));
  EXPECT_LT(static_cast<std::int64_t>(tr::monotonic_ns()) - now, 1'000'000'000);
}

TEST(DdsIo, TargetsArriveConvertedAndInvalidOnesAreCounted) {
  const std::string ns = "ciid_targets_test_" + std::to_string(getpid());
  tr::Participant cli = fake_participant(ns);
  tr::Publisher<msg::TaskTargets> pub(cli);
  DdsIo io(options(ns, false));
  ASSERT_TRUE(pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return io.matched().targets == 1; }, 10s));
  TargetsInput in;
  EXPECT_FALSE(io.poll_targets(in));
  msg::TaskTargets t{};
  t.header().stamp_ns(tr::monotonic_ns());
  t.header().seq(1);
  t.n(2);
  tr::set_name(t.tasks()[0].name(), "base");
  t.tasks()[0].kind(msg::TASK_BASE_POSE);
  t.tasks()[0].active(1);
  t.tasks()[0].position()[2] = 0.28;
  t.tasks()[0].orientation()[3] = 1.0;
  t.tasks()[0].linear_velocity()[1] = 0.1;
  tr::set_name(t.tasks()[1].name(), "posture");
  t.tasks()[1].kind(msg::TASK_POSTURE);
  t.tasks()[1].active(0);
  t.tasks()[1].orientation()[3] = 1.0;
  t.tasks()[1].joint_positions()[11] = -1.5;
  ASSERT_TRUE(pub.write(t));
  ASSERT_TRUE(eventually([&] { return io.poll_targets(in); }));
  ASSERT_EQ(in.n, 2u);
  EXPECT_STREQ(in.tasks[0].name.data(), "base");
  EXPECT_EQ(in.tasks[0].kind, TaskKind::kBasePose);
  EXPECT_TRUE(in.tasks[0].active);
  EXPECT_EQ(in.tasks[0].position[2], 0.28);
  EXPECT_EQ(in.tasks[0].orientation[3], 1.0);
  EXPECT_EQ(in.tasks[0].linear_velocity[1], 0.1);
  EXPECT_STREQ(in.tasks[1].name.data(), "posture");
  EXPECT_FALSE(in.tasks[1].active);
  EXPECT_EQ(in.tasks[1].joint_positions[11], -1.5);
  EXPECT_FALSE(io.poll_targets(in)) << "one sample is handed over once";
  // A NaN target is rejected by the transport before it reaches the loop, and counted.
  t.header().seq(2);
  t.tasks()[0].position()[0] = std::numeric_limits<double>::quiet_NaN();
  ASSERT_TRUE(pub.write(t));
  ASSERT_TRUE(eventually([&] { return io.targets_rejected_by_transport() == 1; }));
  EXPECT_FALSE(io.poll_targets(in));
}

TEST(DdsIo, CanModeTakesTheBaseFromTheBaseStateTopicAndDropsAStaleOne) {
  const std::string ns = "ciid_base_test_" + std::to_string(getpid());
  tr::Participant est = fake_participant(ns);
  tr::Publisher<msg::BaseStateStamped> pub(est);
  // The motors side: every motor answers with q = 0.4 (what CanIo would read).
  struct Motors final : RobotIo {
    void read(std::int64_t now, RobotState& s) noexcept override {
      for (std::size_t i = 0; i < s.q.size(); ++i) {
        s.q[i] = 0.4;
        s.replied[i] = 1;
      }
      s.stamp_ns = now;
    }
    void write(std::span<const JointCommand>, bool, Mode) noexcept override {}
  };
  CanDdsIo io(std::make_unique<Motors>(), std::make_unique<DdsIo>(options(ns, false, false)));
  ASSERT_TRUE(io.dds().wait_for_peers(0, std::chrono::milliseconds(10'000)));
  RobotState s;
  s.resize(kN);
  io.read(1, s);
  EXPECT_FALSE(s.base_valid) << "no estimator sample yet";
  EXPECT_EQ(s.q[0], 0.4);
  msg::BaseStateStamped b{};
  b.header().stamp_ns(tr::monotonic_ns());
  b.header().seq(1);
  b.base().position()[2] = 0.31;
  b.base().orientation()[3] = 1.0;
  b.base().angular_velocity()[0] = 0.2;
  // Best effort: the writer may match the reader a little after the reader matched it.
  // The base handed to a tick is the one read at the tick before (aligned with the joint state,
  // which comes from the replies to the previous tick's frames): one read later than it arrived.
  ASSERT_TRUE(eventually([&] {
    pub.write(b);
    io.read(2, s);
    return s.base_valid;
  }));
  EXPECT_EQ(s.base_q[2], 0.31);
  EXPECT_EQ(s.base_v[3], 0.2);
  EXPECT_EQ(s.q[0], 0.4);
  // The estimator stops: past the deadline (50 ms here) the base is no longer valid, from the
  // tick after the one that found it too old.
  std::this_thread::sleep_for(80ms);
  io.read(3, s);
  io.read(4, s);
  EXPECT_FALSE(s.base_valid);
}

TEST(DdsIo, TraceCarriesTheControllerReport) {
  const std::string ns = "ciid_trace_test_" + std::to_string(getpid());
  tr::Participant rec = fake_participant(ns);
  tr::SubscriberOptions<msg::Trace> so;
  so.queue = true;
  tr::Subscriber<msg::Trace> sub(rec, so);
  // A lockstep simulator's endpoints, so wait_for_peers() can wait for the trace reader too.
  tr::PublisherOptions sp;
  sp.topic = kLockState;
  tr::Publisher<msg::RobotState> state_pub(rec, sp);
  tr::SubscriberOptions<msg::MotorCommand> co;
  co.topic = kLockCommand;
  tr::Subscriber<msg::MotorCommand> cmd_sub(rec, co);
  DdsIo io(options(ns, true));
  ASSERT_TRUE(io.wait_for_peers(1, std::chrono::milliseconds(10'000)));
  RobotState s;
  s.resize(kN);
  s.base_q = {0.1, 0.2, 0.3, 0, 0, 0, 1};
  std::vector<JointCommand> cmd(kN, JointCommand{0, 0, 0, 0, 2.0});
  ControllerReport r;
  r.valid = true;
  r.solver_status = 1;
  r.inner_iterations = 42;
  r.outer_iterations = 3;
  r.primal_residual = 1e-9;
  r.solve_time_us = 123.0;
  r.n_contacts = 2;
  r.contact_mode[1] = ContactMode::kSlide;
  r.contact_impulse[1] = {0.01, 0.0, 0.04};
  r.n_tasks = 1;
  r.task_kind[0] = TaskKind::kBasePose;
  r.task_target[0] = {0, 0, 0.3, 0, 0, 0, 1};
  TraceInput t;
  t.now_ns = kLockstepEpochNs + 5'000'000;
  t.tick = 5;
  t.mode = Mode::kActive;
  t.state = &s;
  t.command = cmd;
  t.enabled = true;
  t.lockstep = true;
  t.report = &r;
  // The trace is a best-effort stream: the writer can see the reader before the reader has
  // matched the writer, and a sample sent then is lost. Send it again until one arrives, as the
  // 1 kHz stream would.
  bool got = false;
  for (int i = 0; i < 50 && !got; ++i) {
    io.trace(t);
    got = sub.wait_for_accepted(1, 100ms);
  }
  ASSERT_TRUE(got);
  msg::Trace m{};
  ASSERT_TRUE(sub.pop(m));
  EXPECT_EQ(m.tick(), 5u);
  EXPECT_EQ(m.lockstep(), 1u);
  EXPECT_DOUBLE_EQ(m.time(), 0.005) << "lockstep clock";
  EXPECT_EQ(m.solver_status(), 1u);
  EXPECT_EQ(m.inner_iterations(), 42u);
  EXPECT_EQ(m.outer_iterations(), 3u);
  EXPECT_EQ(m.primal_residual(), 1e-9);
  EXPECT_EQ(m.solve_time_us(), 123.0);
  EXPECT_EQ(m.n_contacts(), 2u);
  EXPECT_EQ(m.contact_mode()[1], msg::CONTACT_SLIDE);
  EXPECT_EQ(m.contact_impulse()[1][2], 0.04);
  EXPECT_EQ(m.n_tasks(), 1u);
  EXPECT_EQ(m.task_kind()[0], msg::TASK_BASE_POSE);
  EXPECT_EQ(m.task_target()[0][2], 0.3);
  EXPECT_EQ(m.base().position()[2], 0.3);
  EXPECT_EQ(m.tau()[0], 2.0);
  // A tick without a solve claims nothing.
  t.report = nullptr;
  t.tick = 6;
  io.trace(t);
  ASSERT_TRUE(sub.wait_for_accepted(2, 5s));
  ASSERT_TRUE(sub.pop(m));
  EXPECT_EQ(m.n_contacts(), 0u);
  EXPECT_TRUE(std::isnan(m.solve_time_us()));
}

TEST(DdsIo, DiagnosticsCarrySolverAndLockstepCounters) {
  const std::string ns = "ciid_diag_test_" + std::to_string(getpid());
  tr::Participant mon = fake_participant(ns);
  tr::SubscriberOptions<msg::Diagnostics> so;
  so.queue = true;
  tr::Subscriber<msg::Diagnostics> sub(mon, so);
  DdsIo io(options(ns, false));
  ASSERT_TRUE(sub.wait_for_matched(1, 10s));
  DiagnosticsInput in;
  in.ticks = 1000;
  in.overruns = 2;
  in.lockstep_timeouts = 2;
  in.lockstep = true;
  in.mode = Mode::kActive;
  in.core.controller_failures = 3;
  in.core.targets_accepted = 4;
  in.core.targets_rejected = 5;
  in.core.solver.valid = true;
  in.core.solver.solver_status = 2;
  in.core.solver.inner_iterations = 77;
  in.core.solver.n_contacts = 4;
  in.core.solver.dual_residual = 1e-6;
  in.core.solver.contact_mode[3] = 2;
  in.core.solver.contact_impulse[3] = {0.0, 0.0, 0.04};  // N·s over 1 ms: 40 N
  in.core.solve_time = HistogramSummary{1000, 2'000'000, 3'000'000, 4'000'000};
  // Reliable, but the writer may not have matched the reader yet: publish until one arrives.
  ASSERT_TRUE(eventually([&] {
    io.publish_diagnostics(in);
    return sub.wait_for_accepted(1, 50ms);
  }));
  msg::Diagnostics d{};
  ASSERT_TRUE(sub.pop(d));
  EXPECT_EQ(d.ticks(), 1000u);
  EXPECT_EQ(d.overruns(), 2u);
  EXPECT_EQ(d.lockstep_timeouts(), 2u);
  EXPECT_EQ(d.lockstep(), 1u);
  EXPECT_EQ(d.controller_failures(), 3u);
  EXPECT_EQ(d.targets_accepted(), 4u);
  EXPECT_EQ(d.targets_rejected(), 5u);
  EXPECT_EQ(d.solver_status(), 2u);
  EXPECT_EQ(d.inner_iterations(), 77u);
  EXPECT_EQ(d.n_contacts(), 4u);
  EXPECT_EQ(d.dual_residual(), 1e-6);
  EXPECT_EQ(d.contact_mode()[3], msg::CONTACT_STICK);
  EXPECT_DOUBLE_EQ(d.contact_force()[3][2], 40.0);
  EXPECT_EQ(d.solve_time_p50_us(), 2000.0);
  EXPECT_EQ(d.solve_time_max_us(), 4000.0);
  EXPECT_EQ(d.mode(), msg::MODE_ACTIVATE);
  EXPECT_EQ(d.listener_exceptions(), 0u);
}

namespace {
std::atomic<bool> g_corrupt_mode{false};
// A peer whose mode requests the CDR decoder refuses (the encapsulation header's first byte, 0 in
// CDR, set): fastcdr throws on it inside the daemon's listener thread.
struct CorruptingModeRequestType : msg::ModeRequestPubSubType {
  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    if (!msg::ModeRequestPubSubType::serialize(data, payload)) return false;
    if (g_corrupt_mode) payload->data[0] = 0x7F;
    return true;
  }
};
}  // namespace

TEST(DdsIo, AnUndecodableModeRequestIsCountedInDiagnosticsAndTheNextOneArrives) {
  const std::string ns = "ciid_undecodable_test_" + std::to_string(getpid());
  tr::Participant peer = fake_participant(ns);
  peer.topic(tr::TopicOf<msg::ModeRequest>::spec, std::make_unique<CorruptingModeRequestType>());
  tr::Publisher<msg::ModeRequest> mode_pub(peer);
  tr::SubscriberOptions<msg::Diagnostics> so;
  so.queue = true;
  tr::Subscriber<msg::Diagnostics> diag(peer, so);
  DdsIo io(options(ns, false));
  ASSERT_TRUE(mode_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return io.matched().mode >= 1 && diag.matched() >= 1; }, 10s));

  g_corrupt_mode = true;
  ASSERT_TRUE(mode_pub.write(request(msg::MODE_HOLD, tr::monotonic_ns())));
  g_corrupt_mode = false;
  DiagnosticsInput in;
  msg::Diagnostics d{};
  ASSERT_TRUE(eventually(
      [&] {
        io.publish_diagnostics(in);
        while (diag.pop(d)) {
          if (d.samples_rejected() == 1) return true;
        }
        return false;
      },
      10s))
      << "the daemon is alive, but the sample was not counted";
  EXPECT_EQ(d.listener_exceptions(), 0u) << "caught by the decoder, not by the listener's last resort";
  EXPECT_EQ(io.listener_exceptions(), 0u);
  EXPECT_EQ(io.poll_request(), Request::kNone);

  ASSERT_TRUE(mode_pub.write(request(msg::MODE_ACTIVATE, tr::monotonic_ns())));
  Request r = Request::kNone;
  ASSERT_TRUE(eventually([&] { return (r = io.poll_request()) != Request::kNone; }, 10s));
  EXPECT_EQ(r, Request::kActivate);
}

namespace {
const tr::TopicSpec kSchedule = tr::kTargetScheduleTopic;
// One base-pose target whose height tags it; stamped for `at` (0: now).
msg::TaskTargets base_target(std::uint64_t at, double z, std::uint64_t seq) {
  msg::TaskTargets t{};
  t.header().stamp_ns(tr::monotonic_ns());
  t.header().seq(seq);
  t.apply_at_tick(at);
  t.n(1);
  tr::set_name(t.tasks()[0].name(), "base");
  t.tasks()[0].kind(msg::TASK_BASE_POSE);
  t.tasks()[0].active(1);
  t.tasks()[0].position()[2] = z;
  t.tasks()[0].orientation()[3] = 1.0;
  t.tasks()[0].weight_scale(0.25);
  t.tasks()[0].linear_acceleration()[2] = -3.0;
  return t;
}
}  // namespace

TEST(DdsIo, ScheduledTargetsAreHeldUntilTheirTickAndAFullQueueDrops) {
  const std::string ns = "ciid_schedule_test_" + std::to_string(getpid());
  tr::Participant cli = fake_participant(ns);
  tr::PublisherOptions po;
  po.topic = kSchedule;
  tr::Publisher<msg::TaskTargets> sched(cli, po);
  tr::Publisher<msg::TaskTargets> latched(cli);
  DdsIoOptions o = options(ns, false);
  o.target_queue = 4;
  DdsIo io(o);
  ASSERT_TRUE(sched.wait_for_matched(1, 10s));
  ASSERT_TRUE(latched.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return io.matched().schedule == 1 && io.matched().targets == 1; }, 10s));
  RobotState s;
  s.resize(kN);
  TargetsInput in;
  // Out of order on the schedule topic; one on the latched topic for tick 4.
  ASSERT_TRUE(sched.write(base_target(5, 0.5, 1)));
  ASSERT_TRUE(sched.write(base_target(3, 0.3, 2)));
  ASSERT_TRUE(sched.write(base_target(0, 0.1, 3)));  // now
  ASSERT_TRUE(latched.write(base_target(4, 0.4, 1)));
  io.read(0, s);  // tick 0
  // The "now" sample is due at tick 0, the others wait.
  ASSERT_TRUE(eventually([&] { return io.poll_targets(in); }));
  EXPECT_EQ(in.tasks[0].position[2], 0.1);
  EXPECT_EQ(in.tasks[0].weight_scale, 0.25);
  EXPECT_EQ(in.tasks[0].linear_acceleration[2], -3.0);
  // Let the latched sample land too, then nothing more is due at tick 0.
  std::this_thread::sleep_for(200ms);
  EXPECT_FALSE(io.poll_targets(in));
  std::vector<double> got;  // tag of each handover, by tick
  std::vector<std::uint64_t> at;
  for (std::uint64_t tick = 1; tick <= 6; ++tick) {
    io.read(0, s);
    while (io.poll_targets(in)) {
      got.push_back(in.tasks[0].position[2]);
      at.push_back(tick);
    }
  }
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0], 0.3);
  EXPECT_EQ(at[0], 3u);
  EXPECT_EQ(got[1], 0.4);
  EXPECT_EQ(at[1], 4u);
  EXPECT_EQ(got[2], 0.5);
  EXPECT_EQ(at[2], 5u);
  EXPECT_EQ(io.targets_dropped(), 0u);
  EXPECT_EQ(io.targets_late(), 0u);
  EXPECT_GE(io.target_queue_high_water(), 3u);
  // One for tick 2, arriving at tick 6: handed over at once and counted late.
  ASSERT_TRUE(sched.write(base_target(2, 9.0, 4)));
  ASSERT_TRUE(eventually([&] { return io.poll_targets(in); }));
  EXPECT_EQ(in.tasks[0].position[2], 9.0);
  EXPECT_EQ(io.targets_late(), 1u);
  // Five for the future into a queue of four: the fifth is dropped and counted, the four kept.
  for (std::uint64_t k = 0; k < 5; ++k) ASSERT_TRUE(sched.write(base_target(100 + k, 1.0 + k, 5 + k)));
  ASSERT_TRUE(eventually([&] {
    io.poll_targets(in);  // drains; nothing is due
    return io.targets_dropped() == 1;
  }));
  for (std::uint64_t tick = 7; tick <= 104; ++tick) io.read(0, s);
  int handed = 0;
  while (io.poll_targets(in)) EXPECT_EQ(in.tasks[0].position[2], 1.0 + handed++);
  EXPECT_EQ(handed, 4);
  EXPECT_EQ(io.target_queue_high_water(), 4u);
}

TEST(DdsIo, LockstepWaitsForTheScheduledTargetsOfEachTick) {
  const std::string ns = "ciid_lockstep_targets_" + std::to_string(getpid());
  tr::Participant sim = fake_participant(ns);
  tr::PublisherOptions sp;
  sp.topic = kLockState;
  tr::Publisher<msg::RobotState> state_pub(sim, sp);
  tr::PublisherOptions po;
  po.topic = kSchedule;
  tr::Publisher<msg::TaskTargets> sched(sim, po);
  DdsIoOptions o = options(ns, true);
  o.wait_for_targets = true;
  DdsIo io(o);
  ASSERT_TRUE(state_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(sched.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return io.matched().state == 1 && io.matched().schedule == 1; }, 10s));
  std::atomic<bool> stop{false};
  RobotState s;
  s.resize(kN);
  TargetsInput in;
  // Tick 0: the state is there, the targets are not: the wait runs out (counted) and the tick
  // runs on the state.
  ASSERT_TRUE(state_pub.write(robot_state(0, 0.1)));
  auto now = static_cast<std::int64_t>(tr::monotonic_ns());
  ASSERT_TRUE(io.wait_for_tick(0, now + 300'000'000, stop));
  EXPECT_GE(static_cast<std::int64_t>(tr::monotonic_ns()) - now, 250'000'000);
  EXPECT_EQ(io.target_wait_timeouts(), 1u);
  io.read(kLockstepEpochNs, s);
  EXPECT_EQ(s.q[0], 0.1);
  EXPECT_FALSE(io.poll_targets(in));
  // Tick 1: the targets of ticks 1 and 2 come from another thread after 100 ms; the wait ends
  // when they are there, and tick 1 gets exactly its own.
  ASSERT_TRUE(state_pub.write(robot_state(1, 0.2)));
  std::thread late([&] {
    std::this_thread::sleep_for(100ms);
    sched.write(base_target(1, 1.1, 1));
    sched.write(base_target(2, 1.2, 2));
  });
  now = static_cast<std::int64_t>(tr::monotonic_ns());
  ASSERT_TRUE(io.wait_for_tick(1, now + 5'000'000'000, stop));
  const auto waited = static_cast<std::int64_t>(tr::monotonic_ns()) - now;
  late.join();
  EXPECT_GE(waited, 50'000'000);
  EXPECT_LT(waited, 4'000'000'000);
  EXPECT_EQ(io.target_wait_timeouts(), 1u);
  io.read(kLockstepEpochNs + 1'000'000, s);
  ASSERT_TRUE(io.poll_targets(in));
  EXPECT_EQ(in.tasks[0].position[2], 1.1);
  EXPECT_FALSE(io.poll_targets(in)) << "tick 2's target waits for tick 2";
  // Tick 2: its targets are already there; only the state is waited for.
  ASSERT_TRUE(state_pub.write(robot_state(2, 0.3)));
  now = static_cast<std::int64_t>(tr::monotonic_ns());
  ASSERT_TRUE(io.wait_for_tick(2, now + 5'000'000'000, stop));
  io.read(kLockstepEpochNs + 2'000'000, s);
  ASSERT_TRUE(io.poll_targets(in));
  EXPECT_EQ(in.tasks[0].position[2], 1.2);
  EXPECT_EQ(io.targets_late(), 0u);
}

TEST(DdsIo, TraceCarriesTheSimulatorsMeasuredContacts) {
  const std::string ns = "ciid_measured_test_" + std::to_string(getpid());
  tr::Participant sim = fake_participant(ns);
  tr::Publisher<msg::RobotState> state_pub(sim);
  tr::SubscriberOptions<msg::Trace> to;
  to.limits.joints = kN;
  to.queue = true;
  tr::Subscriber<msg::Trace> trace_sub(sim, to);
  DdsIo io(options(ns, false));
  ASSERT_TRUE(state_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(trace_sub.wait_for_matched(1, 10s));
  ASSERT_TRUE(eventually([&] { return io.matched().state == 1 && io.matched().trace == 1; }, 10s));
  msg::RobotState st = robot_state(7, 0.1);
  st.n_measured_contacts(2);
  st.measured_force()[0] = {1.0, 2.0, 30.0};
  st.measured_force()[1] = {0.0, 0.0, 5.0};
  st.measured_gap()[0] = -2e-4;
  st.measured_gap()[1] = 3e-3;
  RobotState s;
  s.resize(kN);
  std::vector<JointCommand> cmd(kN);
  // Best effort: sent until it lands.
  std::uint64_t seq = 1;
  ASSERT_TRUE(eventually([&] {
    st.header().seq(seq++);
    state_pub.write(st);
    std::this_thread::sleep_for(2ms);
    io.read(0, s);
    return s.replied[0] == 1;
  }));
  TraceInput ti;
  ti.state = &s;
  ti.command = cmd;
  io.trace(ti);
  msg::Trace t;
  ASSERT_TRUE(eventually([&] { return trace_sub.pop(t); }));
  EXPECT_EQ(t.measured_force_valid()[0], 1);
  EXPECT_EQ(t.measured_force_valid()[1], 1);
  EXPECT_EQ(t.measured_force_valid()[2], 0);
  EXPECT_EQ(t.measured_force()[0][2], 30.0);
  EXPECT_EQ(t.measured_force()[0][1], 2.0);
  EXPECT_EQ(t.measured_force()[1][2], 5.0);
  EXPECT_EQ(t.measured_gap()[0], -2e-4);
  // A tick without a new state claims nothing.
  io.read(0, s);
  io.trace(ti);
  ASSERT_TRUE(eventually([&] { return trace_sub.pop(t); }));
  EXPECT_EQ(t.measured_force_valid()[0], 0);
}

// io.mode can in lockstep: the simulator's contacts come with the base state
// (BaseStateStamped.measured_*), and CanDdsIo traces them with the base it hands to the tick (the
// one read at the tick before, aligned with the CAN joint state): the trace of tick k carries the
// base and the contacts of the base-state sample of tick k - 1, one simulator instant.
TEST(DdsIo, CanModeTracesTheContactsThatCameWithTheBaseItUses) {
  const std::string ns = "ciid_can_measured_test_" + std::to_string(getpid());
  tr::Participant sim = fake_participant(ns);
  tr::PublisherOptions bp;
  bp.topic = tr::TopicSpec{"ciid/base_state", tr::QosClass::diagnostics};
  tr::Publisher<msg::BaseStateStamped> base_pub(sim, bp);
  tr::SubscriberOptions<msg::MotorCommand> co;
  co.topic = kLockCommand;
  tr::Subscriber<msg::MotorCommand> cmd_sub(sim, co);
  tr::SubscriberOptions<msg::Trace> to;
  to.limits.joints = kN;
  to.queue = true;
  tr::Subscriber<msg::Trace> trace_sub(sim, to);
  struct Motors final : RobotIo {
    void read(std::int64_t now, RobotState& s) noexcept override {
      for (std::size_t i = 0; i < s.q.size(); ++i) s.replied[i] = 1;
      s.stamp_ns = now;
    }
    void write(std::span<const JointCommand>, bool, Mode) noexcept override {}
  };
  auto dds = std::make_unique<DdsIo>(options(ns, true, false));
  DdsIo& d = *dds;
  CanDdsIo io(std::make_unique<Motors>(), std::move(dds));
  ASSERT_TRUE(d.wait_for_peers(1, std::chrono::milliseconds(10'000)));
  ASSERT_TRUE(base_pub.wait_for_matched(1, 10s));
  ASSERT_TRUE(trace_sub.wait_for_matched(1, 10s));
  // Base-state sample of tick k: height 0.3 + k, contacts k + 1 (force z = 10 k + c, gap -k mm).
  auto sample = [](std::uint64_t k) {
    msg::BaseStateStamped b{};
    b.header().stamp_ns(tr::monotonic_ns());
    b.header().seq(k + 1);
    b.tick(k);
    b.base().position()[2] = 0.3 + static_cast<double>(k);
    b.base().orientation()[3] = 1.0;
    b.n_measured_contacts(static_cast<std::uint32_t>(k + 1));
    for (std::size_t c = 0; c <= k; ++c) {
      b.measured_force()[c] = {0.5, -0.5, 10.0 * static_cast<double>(k) + static_cast<double>(c)};
      b.measured_gap()[c] = -1e-3 * static_cast<double>(k);
    }
    return b;
  };
  std::atomic<bool> stop{false};
  RobotState s;
  s.resize(kN);
  std::vector<JointCommand> cmd(kN);
  TraceInput ti;
  ti.state = &s;
  ti.command = cmd;
  ti.lockstep = true;
  std::vector<msg::Trace> traces;
  for (std::uint64_t k = 0; k < 3; ++k) {
    ASSERT_TRUE(base_pub.write(sample(k)));
    const auto now = static_cast<std::int64_t>(tr::monotonic_ns());
    ASSERT_TRUE(d.wait_for_tick(k, now + 5'000'000'000, stop)) << "tick " << k;
    io.read(kLockstepEpochNs + static_cast<std::int64_t>(k) * 1'000'000, s);
    ti.tick = k;
    ti.now_ns = kLockstepEpochNs + static_cast<std::int64_t>(k) * 1'000'000;
    io.trace(ti);
    io.write(cmd, false, Mode::kConfigured);
    msg::Trace t;
    ASSERT_TRUE(eventually([&] { return trace_sub.pop(t); })) << "tick " << k;
    traces.push_back(t);
  }
  // Tick 0: no base yet (no frames went out before it), so no contacts either.
  EXPECT_EQ(traces[0].measured_force_valid()[0], 0);
  for (std::uint64_t k = 1; k < 3; ++k) {
    SCOPED_TRACE(k);
    const msg::Trace& t = traces[k];
    const std::uint64_t from = k - 1;  // the base-state sample this tick ran on
    EXPECT_EQ(t.base().position()[2], 0.3 + static_cast<double>(from));
    for (std::size_t c = 0; c < msg::MAX_CONTACTS; ++c) {
      const bool used = c <= from;
      ASSERT_EQ(t.measured_force_valid()[c], used ? 1 : 0) << "contact " << c;
      if (!used) continue;
      EXPECT_EQ(t.measured_force()[c][2], 10.0 * static_cast<double>(from) + static_cast<double>(c));
      EXPECT_EQ(t.measured_force()[c][0], 0.5);
      EXPECT_EQ(t.measured_gap()[c], -1e-3 * static_cast<double>(from));
    }
  }
}
