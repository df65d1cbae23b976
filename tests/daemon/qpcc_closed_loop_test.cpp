// controller.type qpcc in the daemon's tick (DaemonCore::step, not the real-time thread), closed
// over the Go2 of the simulator library in lockstep: sim state → tick → torques → sim step.
// Standing for 2 s, no allocation in the tick, solver failures reaching the fault monitor, a
// lost target stream (safety.target_timeout_ms) held or damped as configured, and the problems of
// unsolved ticks dumped to files (controller.dump_problems).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <regex>

#include <stdlib.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/daemon/qpcc_controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/qpcc/problem_json.hpp"
#include "ciid/sim/scene.hpp"
#include "go2_standing.hpp"
#include "test_paths.hpp"

using namespace ciid;
using namespace ciid::daemon;

namespace {

constexpr std::int64_t kPeriod = 1'000'000;

// The robot side in lockstep: read() hands the simulator's current state over, write() keeps
// the filtered command; the test applies it and steps the simulator between ticks.
struct SimIo final : RobotIo {
  sim::Simulator& sim;
  std::vector<int> motor_to_sim;  // motor i → joint index in the simulator's model
  std::vector<JointCommand> last;
  bool enabled = false;
  bool base_valid = true;
  Eigen::VectorXd tau;
  SimIo(sim::Simulator& s, std::vector<int> map)
      : sim(s),
        motor_to_sim(std::move(map)),
        last(motor_to_sim.size()),
        tau(Eigen::VectorXd::Zero(s.model().nv - 6)) {}
  void read(std::int64_t now, RobotState& st) noexcept override {
    const Eigen::VectorXd& q = sim.q();
    const Eigen::VectorXd& v = sim.v();
    for (std::size_t i = 0; i < motor_to_sim.size(); ++i) {
      st.q[i] = q[7 + motor_to_sim[i]];
      st.dq[i] = v[6 + motor_to_sim[i]];
      st.tau[i] = tau[motor_to_sim[i]];
      st.replied[i] = 1;
    }
    for (int k = 0; k < 7; ++k) st.base_q[static_cast<std::size_t>(k)] = q[k];
    for (int k = 0; k < 6; ++k) st.base_v[static_cast<std::size_t>(k)] = v[k];
    st.base_valid = base_valid;
    st.stamp_ns = now;
  }
  void write(std::span<const JointCommand> c, bool enable, Mode) noexcept override {
    enabled = enable;
    for (std::size_t i = 0; i < c.size(); ++i) last[i] = c[i];
  }
  // Targets as a DDS transport hands them to the tick: once per sample.
  TargetsInput targets{};
  bool targets_pending = false;
  bool poll_targets(TargetsInput& out) noexcept override {
    if (!targets_pending) return false;
    out = targets;
    targets_pending = false;
    return true;
  }
  void send(const TargetsInput& t) {
    targets = t;
    targets_pending = true;
  }
  // What a motor driver does with the command (MIT law), per simulator joint.
  void apply() noexcept {
    const Eigen::VectorXd& q = sim.q();
    const Eigen::VectorXd& v = sim.v();
    for (std::size_t i = 0; i < motor_to_sim.size(); ++i) {
      const int j = motor_to_sim[i];
      const JointCommand& c = last[i];
      tau[j] = enabled ? c.tau + c.kp * (c.q - q[7 + j]) + c.kd * (c.dq - v[6 + j]) : 0.0;
    }
    sim.set_torque(tau);
  }
};

std::vector<std::string> without_time_limit(std::vector<std::string> overrides) {
  overrides.insert(overrides.begin(), "controller.solver.time_limit_us=0");
  return overrides;
}

struct Rig {
  DaemonConfig cfg;
  std::unique_ptr<QpccController> ctrl;
  sim::Scene scene;
  std::unique_ptr<sim::Simulator> sim;
  std::unique_ptr<SimIo> io;
  std::unique_ptr<DaemonCore> core;
  std::int64_t now = 0;
  double z_target = 0;

  // overrides: --set key=value of the shipped go2_qpcc.yaml, after one of the rig's own: no
  // solver time limit (the shipped 500 µs would make these tests' outcomes depend on the machine's
  // load; the time limit's own test sets one).
  explicit Rig(const std::vector<std::string>& overrides = {})
      : cfg(load_config(test::config_path("daemon/go2_qpcc.yaml"), without_time_limit(overrides))),
        ctrl(QpccController::from_config(cfg)) {
    // Start standing: the posture target of the controller, feet (r = 0.022) touching z = 0.
    const control::Controller& c = ctrl->controller();
    const dynamics::Model& m = c.model();
    const auto& t = ctrl->targets();
    const double z0 =
        test::go2_standing_height(m, t[static_cast<std::size_t>(c.task_index("posture"))].joints_q);
    z_target = t[static_cast<std::size_t>(c.task_index("base"))].position.z();
    std::vector<std::string> ov = {"control.mode=zero",
                                   "robot.initial.position=[0, 0, " + std::to_string(z0) + "]"};
    scene = sim::load_scene(test::config_path("scenes/go2_drop.yaml"), ov);
    sim = sim::make_simulator(scene);
    std::vector<int> map;
    for (const auto& mc : cfg.motors) {
      int j = -1;
      for (std::size_t k = 0; k < sim->model().joint_names.size(); ++k)
        if (sim->model().joint_names[k] == mc.joint) j = static_cast<int>(k);
      map.push_back(j);
    }
    io = std::make_unique<SimIo>(*sim, map);
    core = std::make_unique<DaemonCore>(make_core_settings(cfg), *io, *ctrl);
  }
  bool tick() {
    const bool more = core->step(now);
    now += kPeriod;
    return more;
  }
  // Activates without moving the robot (the simulator waits for the daemon to take over).
  void activate() {
    for (int k = 0; k < 10 && core->mode() != Mode::kActive; ++k) {
      core->requests().post(Request::kActivate);
      tick();
    }
    ASSERT_EQ(core->mode(), Mode::kActive);
  }
  void sim_step() {
    io->apply();
    ASSERT_NE(sim->step(), sim::StepStatus::kFailed);
  }
};

TaskTargetInput base_target(double z) {
  TaskTargetInput t;
  std::snprintf(t.name.data(), t.name.size(), "base");
  t.kind = TaskKind::kBasePose;
  t.position = {0.0, 0.0, z};
  t.orientation = {0, 0, 0, 1};
  return t;
}
TargetsInput one(const TaskTargetInput& t) {
  TargetsInput in;
  in.n = 1;
  in.tasks[0] = t;
  return in;
}

TEST(DaemonQpcc, Go2StandsTwoSecondsInLockstepWithTheSimulator) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  const double z0 = r.sim->q()[2];
  double max_dev = 0, max_tau_ratio = 0;
  int not_stick = 0;
  std::vector<double> total_us;  // the controller's own step time, reported (not asserted)
  int max_iter = 0;
  for (int k = 0; k < 2000; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
    ASSERT_EQ(r.core->mode(), Mode::kActive) << "tick " << k;
    const control::Command& cmd = r.ctrl->last_command();
    ASSERT_TRUE(cmd.ok()) << k << " " << control::to_string(cmd.diagnostics.status);
    ASSERT_EQ(cmd.num_contacts, 4) << k;
    total_us.push_back(cmd.diagnostics.t_total_us);
    max_iter = std::max(max_iter, cmd.diagnostics.iterations);
    for (int i = 0; i < 4; ++i) not_stick += cmd.modes[static_cast<std::size_t>(i)] != qpcc::Mode::Stick;
    for (std::size_t i = 0; i < r.cfg.motors.size(); ++i) {
      const JointCommand& c = r.core->last_command()[i];
      ASSERT_TRUE(std::isfinite(c.tau)) << k;
      EXPECT_EQ(c.kp, 0.0);
      EXPECT_EQ(c.kd, 0.0);
      max_tau_ratio = std::max(max_tau_ratio, std::abs(c.tau) / r.cfg.motors[i].command.tau_max);
    }
    ASSERT_TRUE(r.sim->q().allFinite() && r.sim->v().allFinite()) << k;
    // After the first 0.5 s the base is where the task puts it.
    if (k >= 500) max_dev = std::max(max_dev, std::abs(r.sim->q()[2] - r.z_target));
  }
  RecordProperty("z_start", std::to_string(z0));
  RecordProperty("max_height_error_m", std::to_string(max_dev));
  std::sort(total_us.begin(), total_us.end());
  RecordProperty("step_us_p50", std::to_string(total_us[total_us.size() / 2]));
  RecordProperty("step_us_p99", std::to_string(total_us[total_us.size() * 99 / 100]));
  RecordProperty("step_us_max", std::to_string(total_us.back()));
  RecordProperty("max_iterations", std::to_string(max_iter));
  EXPECT_EQ(not_stick, 0);
  EXPECT_LT(max_dev, 3e-3) << "start " << z0 << " target " << r.z_target;
  EXPECT_LE(max_tau_ratio, 1.0);
  EXPECT_GT(max_tau_ratio, 0.02);  // it does carry the weight
  EXPECT_LT(r.sim->v().head<6>().norm(), 1e-2);
  EXPECT_EQ(r.core->diagnostics().controller_failures, 0u);
  EXPECT_EQ(r.core->diagnostics().filter.nonfinite, 0u);
}

TEST(DaemonQpcc, TickDoesNotAllocateOverThousandsOfTicks) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  for (int k = 0; k < 50; ++k) {  // warm: first contacts, first second solve
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  std::size_t allocations = 0;
  for (int k = 0; k < 3000; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    // Targets now and then (a good one and a bad one): their intake allocates nothing either.
    if (k % 100 == 10) r.io->send(one(base_target(0.30)));
    if (k % 100 == 60) r.io->send(one(base_target(std::nan(""))));
    test::start_counting_allocations();
    r.tick();
    allocations += test::stop_counting_allocations();
  }
  EXPECT_EQ(r.core->mode(), Mode::kActive);
  EXPECT_EQ(allocations, 0u);
}

TEST(DaemonQpcc, ReportCarriesSolverContactsAndTasksAndImpulsesCarryTheWeight) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  for (int k = 0; k < 300; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  const ControllerReport* rep = r.ctrl->report();
  ASSERT_NE(rep, nullptr);
  ASSERT_TRUE(rep->valid);
  const control::Command& cmd = r.ctrl->last_command();
  EXPECT_EQ(rep->status, static_cast<std::uint32_t>(cmd.diagnostics.status));
  EXPECT_EQ(rep->solver_status, static_cast<std::uint32_t>(cmd.diagnostics.solver_status));
  EXPECT_EQ(rep->inner_iterations, static_cast<std::uint32_t>(cmd.diagnostics.iterations));
  EXPECT_EQ(rep->primal_residual, cmd.diagnostics.primal_residual);
  EXPECT_GT(rep->solve_time_us, 0.0);
  ASSERT_EQ(rep->n_contacts, 4u);
  // Standing still: the predicted contact impulses over one tick carry the weight, m g dt, and
  // have no net horizontal part (world axes, rotated out of each contact frame).
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t c = 0; c < 4; ++c) {
    EXPECT_TRUE(rep->contact_mode[c] == ContactMode::kStick || rep->contact_mode[c] == ContactMode::kSlide);
    for (int k = 0; k < 3; ++k) sum[k] += rep->contact_impulse[c][static_cast<std::size_t>(k)];
  }
  for (std::size_t c = 4; c < kMaxContacts; ++c) EXPECT_EQ(rep->contact_mode[c], ContactMode::kNone);
  const double mg_dt = r.ctrl->controller().model().total_mass() * 9.81 * 1e-3;
  EXPECT_NEAR(sum.z(), mg_dt, 0.1 * mg_dt);
  EXPECT_LT(std::hypot(sum.x(), sum.y()), 0.05 * mg_dt);
  // Tasks: base (base_pose: position then quaternion) and posture (no values).
  const control::Controller& c = r.ctrl->controller();
  ASSERT_EQ(rep->n_tasks, c.tasks().size());
  const auto b = static_cast<std::size_t>(c.task_index("base"));
  EXPECT_EQ(rep->task_kind[b], TaskKind::kBasePose);
  EXPECT_EQ(rep->task_target[b][2], 0.30);
  EXPECT_EQ(rep->task_target[b][6], 1.0);  // identity orientation: w = 1
  EXPECT_EQ(rep->task_measured[b][2], r.sim->q()[2]) << "measured = the state the tick ran on";
  const auto p = static_cast<std::size_t>(c.task_index("posture"));
  EXPECT_EQ(rep->task_kind[p], TaskKind::kPosture);
  EXPECT_TRUE(std::isnan(rep->task_target[p][0]));
}

TEST(DaemonQpcc, TargetsReachTheControllerAndMoveTheRobot) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  for (int k = 0; k < 200; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  // Two samples before one tick: the freshest wins (the transport keeps only the latest).
  r.io->send(one(base_target(0.25)));
  r.io->send(one(base_target(0.28)));
  const auto b = static_cast<std::size_t>(r.ctrl->controller().task_index("base"));
  for (int k = 0; k < 1200; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
    ASSERT_EQ(r.core->mode(), Mode::kActive) << k;
  }
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.28);
  EXPECT_EQ(r.ctrl->targets_accepted(), 1u);
  EXPECT_EQ(r.core->diagnostics().targets_accepted, 1u);
  EXPECT_NEAR(r.sim->q()[2], 0.28, 3e-3) << "the base went to the new height";
  EXPECT_EQ(r.ctrl->report()->task_target[b][2], 0.28);
}

TEST(DaemonQpcc, MalformedTargetsAreDroppedWholeAndCounted) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  const control::Controller& c = r.ctrl->controller();
  const auto b = static_cast<std::size_t>(c.task_index("base"));
  const auto p = static_cast<std::size_t>(c.task_index("posture"));
  const Eigen::VectorXd posture0 = r.ctrl->targets()[p].joints_q;
  std::vector<TargetsInput> bad;
  {
    TaskTargetInput t = base_target(0.2);
    std::snprintf(t.name.data(), t.name.size(), "no_such_task");
    bad.push_back(one(t));
  }
  {
    TaskTargetInput t = base_target(0.2);
    t.kind = TaskKind::kCom;  // not the task's kind
    bad.push_back(one(t));
  }
  {
    TaskTargetInput t = base_target(0.2);
    t.gains_override = true;
    bad.push_back(one(t));
  }
  {
    TaskTargetInput t = base_target(0.2);
    t.orientation = {0, 0, 0, 2};  // not a unit quaternion
    bad.push_back(one(t));
  }
  {
    // A good posture entry followed by a bad base entry: nothing of the sample is applied.
    TaskTargetInput post;
    std::snprintf(post.name.data(), post.name.size(), "posture");
    post.kind = TaskKind::kPosture;
    post.joint_positions.fill(0.1);
    TaskTargetInput base = base_target(std::nan(""));
    TargetsInput in;
    in.n = 2;
    in.tasks[0] = post;
    in.tasks[1] = base;
    bad.push_back(in);
  }
  for (const auto& in : bad) {
    r.io->send(in);
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  EXPECT_EQ(r.ctrl->targets_rejected(), bad.size());
  EXPECT_EQ(r.ctrl->targets_accepted(), 0u);
  EXPECT_EQ(r.core->diagnostics().targets_rejected, bad.size());
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.30);
  EXPECT_EQ(r.ctrl->targets()[p].joints_q, posture0);
  EXPECT_EQ(r.core->mode(), Mode::kActive) << "a dropped sample is not a fault";
  // A good posture sample is applied (actuated joints in model order), the base target kept.
  TaskTargetInput post;
  std::snprintf(post.name.data(), post.name.size(), "posture");
  post.kind = TaskKind::kPosture;
  for (std::size_t j = 0; j < 12; ++j)
    post.joint_positions[j] = posture0[static_cast<Eigen::Index>(j)] + 0.01;
  r.io->send(one(post));
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  EXPECT_EQ(r.ctrl->targets_accepted(), 1u);
  EXPECT_NEAR((r.ctrl->targets()[p].joints_q - posture0).maxCoeff(), 0.01, 1e-15);
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.30);
}

TEST(DaemonQpcc, HoldDiscardsTargetsThatArriveMeanwhile) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  const auto b = static_cast<std::size_t>(r.ctrl->controller().task_index("base"));
  r.core->requests().post(Request::kHold);
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  ASSERT_EQ(r.core->mode(), Mode::kHold);
  r.io->send(one(base_target(0.27)));
  for (int k = 0; k < 3; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.30);
  r.core->requests().post(Request::kActivate);  // resume
  for (int k = 0; k < 3; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  ASSERT_EQ(r.core->mode(), Mode::kActive);
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.30) << "a target from the hold is not replayed";
  r.io->send(one(base_target(0.27)));
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.27);
}

TEST(DaemonQpcc, MissingBaseStateIsASolverFailureThatHoldsThenDamps) {
  Rig r;
  ASSERT_NO_FATAL_FAILURE(r.activate());
  for (int k = 0; k < 20; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  const std::vector<JointCommand> good(r.core->last_command().begin(), r.core->last_command().end());
  r.io->base_valid = false;  // the controller cannot run: update() fails every tick
  const auto n = r.cfg.safety.thresholds.solver_failure_ticks;
  int first_damping = -1;
  for (int k = 0; k < static_cast<int>(n) + 5; ++k) {
    r.tick();
    if (r.core->mode() == Mode::kActive) {
      // Failed solves before the threshold: the last safe command is held, unchanged.
      for (std::size_t i = 0; i < good.size(); ++i)
        EXPECT_EQ(r.core->last_command()[i].tau, good[i].tau) << k;
    }
    if (first_damping < 0 && r.core->mode() == Mode::kDamping) first_damping = k;
  }
  EXPECT_GE(first_damping, static_cast<int>(n) - 1);
  EXPECT_LE(first_damping, static_cast<int>(n) + 1);
  EXPECT_GE(r.ctrl->failures(), n);
  for (const auto& c : r.core->last_command()) EXPECT_EQ(c.tau, 0.0);  // damping: no feed-forward
}

// controller.not_converged: with every solve stopped at its limit (one ALM iteration, no polish),
// `use` (the default) sends the iterate's torques and stays active; `hold` sends none: the filter
// holds the last safe command and the fault monitor damps after solver_failure_ticks of them.
TEST(DaemonQpcc, NotConvergedSolvesAreUsedOrHeldAsConfigured) {
  const std::vector<std::string> limited = {"controller.solver.max_iter=1", "controller.solver.polish=false"};
  {
    Rig r(limited);
    ASSERT_NO_FATAL_FAILURE(r.activate());
    for (int k = 0; k < 30; ++k) {
      ASSERT_NO_FATAL_FAILURE(r.sim_step());
      r.tick();
      ASSERT_EQ(r.core->mode(), Mode::kActive) << k;
    }
    EXPECT_EQ(r.ctrl->last_command().diagnostics.status, control::StepStatus::kNotConverged);
    EXPECT_EQ(r.ctrl->failures(), 0u);
    EXPECT_EQ(r.ctrl->not_converged_held(), 0u);
    // The iterate's torques went out: the motors' feed-forward is the controller's.
    const control::Command& cmd = r.ctrl->last_command();
    double sent = 0;
    for (const auto& c : r.core->last_command()) sent = std::max(sent, std::abs(c.tau));
    EXPECT_GT(sent, 0.1);
    EXPECT_GT(cmd.tau.cwiseAbs().maxCoeff(), 0.1);
  }
  std::vector<std::string> held = limited;
  held.push_back("controller.not_converged=hold");
  Rig r(held);
  ASSERT_NO_FATAL_FAILURE(r.activate());
  const auto n = r.cfg.safety.thresholds.solver_failure_ticks;
  int first_damping = -1;
  for (int k = 0; k < static_cast<int>(n) + 5; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
    if (first_damping < 0 && r.core->mode() == Mode::kDamping) first_damping = k;
  }
  EXPECT_GE(first_damping, 0) << "held solves count as failures";
  EXPECT_LE(first_damping, static_cast<int>(n) + 1);
  EXPECT_GE(r.ctrl->not_converged_held(), n);
  EXPECT_EQ(r.ctrl->failures(), r.ctrl->not_converged_held());
  for (const auto& c : r.core->last_command()) EXPECT_EQ(c.tau, 0.0);  // damping: no feed-forward
}

void expect_sane(const Rig& r, int k);

// The shipped real-time config limits the solve per tick (lockstep ones do not: their runs must
// repeat). With a limit already past at the first check (1 ns), every solve of a tick stops after
// one iteration: the tick is not converged, sends the iterate's torques (in the box and the cones,
// finite, within the motors' limits) and stays active, and the next tick's solve goes on from it.
TEST(DaemonQpcc, TimeLimitedTicksSendTheIterateAndStayActive) {
  EXPECT_EQ(QpccController::from_config(load_config(test::config_path("daemon/go2_qpcc.yaml")))
                ->controller()
                .settings()
                .solver.time_limit_us,
            500.0);
  for (const char* name : {"daemon/go2_qpcc_lockstep.yaml", "daemon/go2_qpcc_lockstep_vcan.yaml"})
    EXPECT_EQ(QpccController::from_config(load_config(test::config_path(name)))
                  ->controller()
                  .settings()
                  .solver.time_limit_us,
              0.0)
        << name;

  Rig r({"controller.solver.time_limit_us=0.001"});
  ASSERT_NO_FATAL_FAILURE(r.activate());
  std::size_t allocations = 0;
  for (int k = 0; k < 50; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    test::start_counting_allocations();  // the limited, resumed solves and the counts included
    r.tick();
    allocations += test::stop_counting_allocations();
    ASSERT_EQ(r.core->mode(), Mode::kActive) << k;
    ASSERT_NO_FATAL_FAILURE(expect_sane(r, k));
    const control::Diagnostics& d = r.ctrl->last_command().diagnostics;
    ASSERT_EQ(d.solver_status, qpcc::Status::TimeLimit) << k;
    EXPECT_EQ(d.status, control::StepStatus::kNotConverged) << k;
    EXPECT_EQ(d.iterations, d.solves) << "one iteration per solve, tick " << k;
  }
  EXPECT_EQ(r.ctrl->failures(), 0u);
  double sent = 0;
  for (const auto& c : r.core->last_command()) sent = std::max(sent, std::abs(c.tau));
  EXPECT_GT(sent, 0.1);
  // Counted by outcome in the diagnostics (ciidd's status line shows them).
  const CoreDiagnostics diag = r.core->diagnostics();
  EXPECT_EQ(allocations, 0u);
  EXPECT_GE(diag.solver_status_ticks[static_cast<std::size_t>(qpcc::Status::TimeLimit)], 50u);
  EXPECT_EQ(diag.solver_status_ticks[static_cast<std::size_t>(qpcc::Status::Solved)], 0u);
}

// Every command the filter let out is within the motor's limits and finite; the simulator too.
void expect_sane(const Rig& r, int k) {
  for (std::size_t i = 0; i < r.cfg.motors.size(); ++i) {
    const JointCommand& c = r.core->last_command()[i];
    const CommandLimits& l = r.cfg.motors[i].command;
    ASSERT_TRUE(std::isfinite(c.q) && std::isfinite(c.dq) && std::isfinite(c.kp) && std::isfinite(c.kd) &&
                std::isfinite(c.tau))
        << "tick " << k << " motor " << i;
    ASSERT_LE(std::abs(c.tau), l.tau_max) << "tick " << k << " motor " << i;
    ASSERT_LE(c.kd, l.kd_max) << "tick " << k;
    ASSERT_LE(c.kp, l.kp_max) << "tick " << k;
  }
  ASSERT_TRUE(r.sim->q().allFinite() && r.sim->v().allFinite()) << "tick " << k;
}

// A user streams base height targets (a 10 ms period, going down 0.30 → 0.28 m), then stops.
// Returns the tick index of the last target sent and its height.
void stream_then_stop(Rig& r, int ticks, double& z_last, int& last_tick) {
  for (int k = 0; k < ticks; ++k) {
    if (k % 10 == 0) {
      z_last = 0.30 - 0.02 * static_cast<double>(k) / ticks;
      r.io->send(one(base_target(z_last)));
      last_tick = k;
    }
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
    ASSERT_EQ(r.core->mode(), Mode::kActive) << "the stream is live: no fault, tick " << k;
    ASSERT_NO_FATAL_FAILURE(expect_sane(r, k));
  }
}

// The shipped qpcc configs turn the detector off (targets are latched there): 1.5 s without any
// target stays active. The 2 s standing test above runs on the same config.
TEST(DaemonQpccTargetLost, OffInTheShippedConfig) {
  Rig r;
  ASSERT_EQ(r.cfg.safety.thresholds.target_timeout_ns, 0);
  ASSERT_NO_FATAL_FAILURE(r.activate());
  for (int k = 0; k < 1500; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  EXPECT_EQ(r.core->mode(), Mode::kActive);
  EXPECT_EQ(r.core->diagnostics().occurrences[static_cast<std::size_t>(FaultKind::kTargetLost)], 0u);
}

// Reaction hold: on the first tick past the timeout the daemon holds; the controller keeps running
// on the last accepted target (the robot stays at that height), targets sent in hold are
// discarded, and once the stream is back a resume makes the daemon active again.
TEST(DaemonQpccTargetLost, HoldKeepsTheLastTarget) {
  Rig r({"safety.target_timeout_ms=50", "safety.reactions.target_lost=hold"});
  const auto b = static_cast<std::size_t>(r.ctrl->controller().task_index("base"));
  ASSERT_NO_FATAL_FAILURE(r.activate());
  double z_last = 0;
  int last = -1;
  ASSERT_NO_FATAL_FAILURE(stream_then_stop(r, 600, z_last, last));
  ASSERT_EQ(r.ctrl->targets()[b].position.z(), z_last);
  // The last target arrived at tick `last`; ticks 600.. carry on without any.
  int held_at = -1;
  double max_err = 0;
  for (int k = 600; k < 1600; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
    ASSERT_NO_FATAL_FAILURE(expect_sane(r, k));
    if (held_at < 0 && r.core->mode() != Mode::kActive) held_at = k;
    if (held_at >= 0) {
      ASSERT_EQ(r.core->mode(), Mode::kHold) << k;
      ASSERT_TRUE(r.ctrl->last_command().ok()) << "the controller runs in hold, tick " << k;
      ASSERT_EQ(r.ctrl->targets()[b].position.z(), z_last) << k;
      if (k >= held_at + 500) max_err = std::max(max_err, std::abs(r.sim->q()[2] - z_last));
    }
  }
  // Documented: the first tick past the timeout, i.e. 51 ticks (of 1 ms) after the last target.
  EXPECT_EQ(held_at, last + 51);
  EXPECT_TRUE(r.core->monitor().current().has(FaultKind::kTargetLost)) << "the reason for the hold";
  EXPECT_EQ(r.core->diagnostics().occurrences[static_cast<std::size_t>(FaultKind::kTargetLost)], 1u);
  EXPECT_LT(max_err, 3e-3) << "the robot stays at the last target's height";
  EXPECT_EQ(r.core->diagnostics().controller_failures, 0u);
  EXPECT_EQ(r.core->diagnostics().filter.nonfinite, 0u);

  // A resume while the stream is still lost is refused.
  r.core->requests().post(Request::kResume);
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  EXPECT_EQ(r.core->mode(), Mode::kHold);
  // The stream comes back: that sample is discarded (hold), the fault clears, resume is accepted,
  // and the next sample moves the target.
  r.io->send(one(base_target(0.26)));
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), z_last) << "a target from the hold is not applied";
  EXPECT_FALSE(r.core->monitor().current().has(FaultKind::kTargetLost));
  r.core->requests().post(Request::kResume);
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  ASSERT_EQ(r.core->mode(), Mode::kActive);
  r.io->send(one(base_target(0.29)));
  ASSERT_NO_FATAL_FAILURE(r.sim_step());
  r.tick();
  EXPECT_EQ(r.ctrl->targets()[b].position.z(), 0.29);
  EXPECT_EQ(r.core->mode(), Mode::kActive);
}

// Reaction damp: on the first tick past the timeout the daemon damps (zero feed-forward, zero
// stiffness, damping_kd) for safety.damping_time_s, then disables the motors.
TEST(DaemonQpccTargetLost, DampDampsThenDisablesTheMotors) {
  Rig r({"safety.target_timeout_ms=50", "safety.reactions.target_lost=damp", "safety.damping_time_s=0.5"});
  ASSERT_NO_FATAL_FAILURE(r.activate());
  double z_last = 0;
  int last = -1;
  ASSERT_NO_FATAL_FAILURE(stream_then_stop(r, 300, z_last, last));
  int damping_at = -1, disabled_at = -1;
  for (int k = 300; k < 1000; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
    ASSERT_NO_FATAL_FAILURE(expect_sane(r, k));
    if (damping_at < 0 && r.core->mode() != Mode::kActive) damping_at = k;
    if (damping_at < 0) continue;
    ASSERT_EQ(r.core->mode(), Mode::kDamping) << k;
    if (r.io->enabled) {
      for (std::size_t i = 0; i < r.cfg.motors.size(); ++i) {
        const JointCommand& c = r.core->last_command()[i];
        ASSERT_EQ(c.tau, 0.0) << k;
        ASSERT_EQ(c.kp, 0.0) << k;
        ASSERT_EQ(c.kd, r.cfg.motors[i].command.damping_kd) << k;
      }
    } else if (disabled_at < 0) {
      disabled_at = k;
    }
    if (disabled_at >= 0) {
      ASSERT_FALSE(r.io->enabled) << "motors stay off, tick " << k;
    }
  }
  EXPECT_EQ(damping_at, last + 51);
  EXPECT_TRUE(r.core->diagnostics().cause.has(FaultKind::kTargetLost));
  EXPECT_EQ(disabled_at, damping_at + 500) << "damping_time_s = 0.5";
  EXPECT_GT(r.cfg.motors[0].command.damping_kd, 0.0);
}

// controller.dump_problems ------------------------------------------------------------------------

// A fresh folder under TMPDIR, removed with everything in it.
struct TempDir {
  std::filesystem::path path;
  TempDir() {
    std::string tmpl = (std::filesystem::temp_directory_path() / "ciid_dump_test_XXXXXX").string();
    if (mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path = tmpl;
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path, ec);
  }
};

std::vector<std::filesystem::path> entries(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> v;
  for (const auto& e : std::filesystem::directory_iterator(dir)) v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

std::vector<std::string> dump_overrides(const std::filesystem::path& dir, int max_files, int ring) {
  return {"controller.dump_problems.dir=" + dir.string(),
          "controller.dump_problems.max_files=" + std::to_string(max_files),
          "controller.dump_problems.ring=" + std::to_string(ring)};
}

const std::vector<std::string> kOneIteration = {"controller.solver.max_iter=1",
                                                "controller.solver.polish=false"};

std::vector<std::string> operator+(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// Every solve stops at max_iter = 1: the first max_files of them are written, in tick order, each
// a problem `ciid solve` reads with the controller's dims and its meta, and each one the
// controller's own settings solve cold. The rest are skipped and counted.
TEST(DaemonQpccDumpProblems, NotConvergedSolvesAreWrittenUpToMaxFiles) {
  TempDir tmp;
  const std::filesystem::path dir = tmp.path / "problems";  // not there yet: configure creates it
  std::uint64_t offered = 0, taken = 0, skipped = 0, dropped = 0;
  int controller_ticks = 0;
  qpcc::Dims dims;
  std::string run_id;
  {
    Rig r(kOneIteration + dump_overrides(dir, 5, 8));
    ASSERT_TRUE(std::filesystem::is_directory(dir)) << "created at configure time";
    ASSERT_NE(r.ctrl->problem_dump(), nullptr);
    ASSERT_NO_FATAL_FAILURE(r.activate());
    controller_ticks = 1;  // the activating tick runs the controller too
    for (int k = 0; k < 30; ++k) {
      ASSERT_NO_FATAL_FAILURE(r.sim_step());
      r.tick();
      ASSERT_EQ(r.core->mode(), Mode::kActive) << k;
      ASSERT_EQ(r.ctrl->last_command().diagnostics.solver_status, qpcc::Status::MaxIterations) << k;
      ++controller_ticks;
    }
    dims = r.ctrl->controller().problem().dims();
    const ProblemDump& d = *r.ctrl->problem_dump();
    run_id = d.run_id();
    offered = d.offered();
    taken = d.taken();
    skipped = d.skipped();
    dropped = d.dropped();
  }  // the controller goes: its writer writes what is queued, then stops
  EXPECT_EQ(offered, static_cast<std::uint64_t>(controller_ticks));
  EXPECT_EQ(taken, 5u);
  EXPECT_EQ(dropped, 0u) << "a ring of 8 holds 5";
  EXPECT_EQ(skipped, offered - 5);

  const auto files = entries(dir);
  ASSERT_EQ(files.size(), 5u) << "exactly max_files, and no temporary left";
  // problem-<UTC start time>-<pid>-<tick>.json: a restarted daemon does not overwrite them.
  EXPECT_TRUE(std::regex_match(run_id, std::regex("[0-9]{8}T[0-9]{6}Z-[0-9]+"))) << run_id;
  const auto run_file = [&](std::uint64_t tick) {
    return dir / ("problem-" + run_id + "-" + std::to_string(tick) + ".json");
  };
  // The controller's own settings (the shipped config, no overrides), cold as `ciid solve` runs.
  const auto normal = QpccController::from_config(load_config(test::config_path("daemon/go2_qpcc.yaml")));
  const qpcc::Settings settings = normal->controller().settings().solver;
  std::vector<std::uint64_t> ticks;
  for (const auto& f : files) {
    SCOPED_TRACE(f.string());
    std::optional<qpcc::ProblemMeta> meta;
    const qpcc::Problem p = qpcc::read_problem_json(f.string(), &meta);
    EXPECT_EQ(p.dims(), dims);
    ASSERT_TRUE(meta.has_value());
    EXPECT_EQ(f, run_file(meta->tick)) << "named by run and tick";
    EXPECT_EQ(meta->time_ns, static_cast<std::int64_t>(meta->tick) * kPeriod) << "the tick's own time";
    EXPECT_EQ(meta->status, qpcc::Status::MaxIterations);
    EXPECT_STREQ(qpcc::to_string(meta->status), "max_iterations");
    EXPECT_EQ(meta->iterations_inner, 1);
    EXPECT_TRUE(std::isfinite(meta->primal_residual) && meta->primal_residual > 0);
    EXPECT_GT(meta->solve_time_us, 0.0);
    ticks.push_back(meta->tick);
    qpcc::Solver s(p.dims(), settings);
    s.problem = p;
    EXPECT_EQ(s.solve(), qpcc::Status::Solved);
  }
  std::sort(ticks.begin(), ticks.end());
  for (std::size_t i = 1; i < ticks.size(); ++i) EXPECT_EQ(ticks[i], ticks[0] + i) << "the first 5, in a row";
  // The first solve after activation is cold, the ones after it warm (the replay is always cold).
  std::optional<qpcc::ProblemMeta> first, second;
  qpcc::read_problem_json(run_file(ticks[0]).string(), &first);
  qpcc::read_problem_json(run_file(ticks[1]).string(), &second);
  EXPECT_FALSE(first->warm_started);
  EXPECT_TRUE(second->warm_started);
}

TEST(DaemonQpccDumpProblems, SolvedTicksWriteNothing) {
  TempDir tmp;
  {
    Rig r(dump_overrides(tmp.path, 100, 8));
    ASSERT_NO_FATAL_FAILURE(r.activate());
    for (int k = 0; k < 30; ++k) {
      ASSERT_NO_FATAL_FAILURE(r.sim_step());
      r.tick();
      ASSERT_EQ(r.ctrl->last_command().diagnostics.solver_status, qpcc::Status::Solved) << k;
    }
    EXPECT_EQ(r.ctrl->problem_dump()->offered(), 0u);
  }
  EXPECT_TRUE(entries(tmp.path).empty());
}

// The copy into the ring on every tick (every solve at max_iter; the writer kept ahead so no
// problem is dropped): still no allocation on the tick's thread. max_iter 20 without the polish
// never reaches 1e-10 here, and unlike max_iter 1 (damping after ~570 ticks) it keeps the Go2 up.
TEST(DaemonQpccDumpProblems, TickDoesNotAllocateWhileCopyingEveryProblem) {
  TempDir tmp;
  Rig r(std::vector<std::string>{"controller.solver.max_iter=20", "controller.solver.polish=false"} +
        dump_overrides(tmp.path, 100'000, 64));
  ASSERT_NO_FATAL_FAILURE(r.activate());
  for (int k = 0; k < 50; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    r.tick();
  }
  ProblemDump& d = *r.ctrl->problem_dump();
  d.wait_until_written();
  const std::uint64_t taken0 = d.taken();
  constexpr int kTicks = 2000;
  std::size_t allocations = 0;
  for (int k = 0; k < kTicks; ++k) {
    ASSERT_NO_FATAL_FAILURE(r.sim_step());
    test::start_counting_allocations();
    r.tick();
    allocations += test::stop_counting_allocations();
    ASSERT_EQ(r.core->mode(), Mode::kActive) << k;
    if (k % 32 == 31) d.wait_until_written();  // outside the count: keeps the ring of 64 from filling
  }
  EXPECT_EQ(allocations, 0u);
  EXPECT_EQ(d.taken() - taken0, static_cast<std::uint64_t>(kTicks)) << "every tick copied its problem";
  EXPECT_EQ(d.dropped(), 0u);
  EXPECT_EQ(d.skipped(), 0u);
  d.wait_until_written();
  EXPECT_EQ(d.written(), d.taken());
  EXPECT_EQ(d.write_errors(), 0u);
}

ConfigError config_error(const std::vector<std::string>& overrides,
                         const std::filesystem::path& file = test::config_path("daemon/go2_qpcc.yaml")) {
  try {
    QpccController::from_config(load_config(file, overrides));
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted";
  return ConfigError("", "", "");
}

TEST(DaemonQpccDumpProblems, BadSettingsAreRejectedNamingTheKey) {
  TempDir tmp;
  const std::string d = "controller.dump_problems.";
  EXPECT_EQ(config_error({d + "max_files=5"}).key(), "controller.dump_problems.dir");
  EXPECT_EQ(config_error({"controller.dump_problems=yes"}).key(), "controller.dump_problems");
  EXPECT_EQ(config_error({d + "dir=" + tmp.path.string(), d + "files=5"}).key(),
            "controller.dump_problems.files");
  EXPECT_EQ(config_error({d + "dir=" + tmp.path.string(), d + "max_files=0"}).key(),
            "controller.dump_problems.max_files");
  EXPECT_EQ(config_error({d + "dir=" + tmp.path.string(), d + "ring=many"}).key(),
            "controller.dump_problems.ring");
  // Not a folder, and a folder that cannot be made (under a regular file).
  const auto plain = tmp.path / "plain";
  std::ofstream(plain) << "x";
  const ConfigError e1 = config_error({d + "dir=" + plain.string()});
  EXPECT_EQ(e1.key(), "controller.dump_problems.dir");
  EXPECT_THAT(e1.reason(), testing::HasSubstr("not a directory"));
  const ConfigError e2 = config_error({d + "dir=" + (plain / "sub").string()});
  EXPECT_EQ(e2.key(), "controller.dump_problems.dir");
  EXPECT_THAT(e2.reason(), testing::HasSubstr("cannot create"));
  EXPECT_THAT(e2.file(), testing::HasSubstr("go2_qpcc.yaml"));
  // The unknown-key message of the controller lists the option.
  EXPECT_THAT(config_error({"controller.dump=1"}).reason(), testing::HasSubstr("dump_problems"));
}

// A relative dir is relative to the daemon config's folder, as controller.file.
TEST(DaemonQpccDumpProblems, RelativeDirIsRelativeToTheDaemonConfig) {
  TempDir tmp;
  std::filesystem::create_directories(tmp.path / "etc");
  const auto cfg = tmp.path / "etc" / "daemon.yaml";
  std::filesystem::copy_file(test::config_path("daemon/go2_qpcc.yaml"), cfg);
  const std::vector<std::string> ov = {
      "robot.model=" + test::config_path("robots/go2/go2.urdf").string(),
      "controller.file=" + test::config_path("controllers/go2_standing_daemon.yaml").string(),
      "controller.dump_problems.dir=problems"};
  const auto c = QpccController::from_config(load_config(cfg, ov));
  ASSERT_NE(c->problem_dump(), nullptr);
  EXPECT_EQ(c->problem_dump()->settings().dir, tmp.path / "etc" / "problems");
  EXPECT_TRUE(std::filesystem::is_directory(tmp.path / "etc" / "problems"));
  EXPECT_EQ(c->problem_dump()->settings().max_files, 100u);  // the defaults
  EXPECT_EQ(c->problem_dump()->settings().ring, 8u);
}

}  // namespace
