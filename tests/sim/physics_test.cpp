// Physics of the simulator on cases with known answers: resting bodies, a block on a slope
// (stick / slide at g(sin θ − μ cos θ)), a sliding block decelerating at μg, an inelastic ball
// drop, a free-floating Go2 conserving momentum, pushes, ADMM vs PGS on real steps, and no
// allocation in step().
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>

#include "alloc_counter.hpp"
#include "ciid/dynamics/urdf.hpp"
#include "ciid/sim/scene.hpp"
#include "ciid/sim/simulator.hpp"
#include "test_paths.hpp"

namespace {

using ciid::sim::Scene;
using ciid::sim::Simulator;
using ciid::sim::StepStatus;

constexpr double kG = 9.81;

Scene scene(const std::string& name, const std::vector<std::string>& overrides = {}) {
  return ciid::sim::load_scene(ciid::test::config_path("scenes/" + name), overrides);
}

double sum_normal_impulse(const Simulator& s) {
  double f = 0.0;
  for (int i = 0; i < s.num_contacts(); ++i) f += s.impulse(i).z();
  return f;
}

TEST(SimPhysics, BlockRestsOnFlatGroundCarryingItsWeight) {
  const Scene sc = scene("block_on_slope.yaml", {"slope_deg=0"});
  auto sim = ciid::sim::make_simulator(sc);
  const Eigen::VectorXd q0 = sim->q();
  double max_pen = 0.0;
  for (int k = 0; k < 1000; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk) << k;
    max_pen = std::max(max_pen, sim->last_step().max_penetration);
    ASSERT_EQ(sim->num_contacts(), 4);  // the bottom corners; top ones are beyond the margin
    EXPECT_NEAR(sum_normal_impulse(*sim), 1.0 * kG * 1e-3, 1e-9) << k;
  }
  EXPECT_LT(max_pen, 1e-4);
  EXPECT_LT((sim->q() - q0).norm(), 1e-6);
  EXPECT_LT(sim->v().norm(), 1e-9);
}

TEST(SimPhysics, BallRestsOnGroundWithNormalImpulseMgDt) {
  const Scene sc = scene("ball_drop.yaml", {"robot.initial.position=[0, 0, 0.1]", "sim.tolerance=1e-12"});
  auto sim = ciid::sim::make_simulator(sc);
  for (int k = 0; k < 500; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk);
    ASSERT_EQ(sim->num_contacts(), 1);
    EXPECT_NEAR(sim->impulse(0).z(), kG * 1e-3, 1e-10);
    EXPECT_LT(sim->last_step().max_penetration, 1e-4);
  }
  EXPECT_NEAR(sim->q()(2), 0.1, 1e-6);
}

// Slope of θ along +x (gravity tilted); the block starts at rest on it.
struct SlopeRun {
  double x_end = 0.0, v_mid = 0.0, v_end = 0.0;
};
SlopeRun run_slope(double deg, double mu, ciid::forward::Method m = ciid::forward::Method::kAdmm) {
  const Scene sc =
      scene("block_on_slope.yaml", {"slope_deg=" + std::to_string(deg), "mu=" + std::to_string(mu),
                                    std::string("sim.solver=") + ciid::forward::to_string(m)});
  auto sim = ciid::sim::make_simulator(sc);
  SlopeRun r;
  for (int k = 1; k <= 1000; ++k) {
    EXPECT_EQ(sim->step(), StepStatus::kOk);
    if (k == 500) r.v_mid = sim->v()(0);  // base-axes = world axes while the block does not turn
  }
  r.v_end = sim->v()(0);
  r.x_end = sim->q()(0);
  return r;
}

TEST(SimPhysics, BlockSticksOnASlopeWhenTanBelowMu) {
  // tan 20° = 0.364 < 0.5, and close to the limit: tan 26° = 0.488 < 0.5.
  for (double deg : {20.0, 26.0}) {
    const SlopeRun r = run_slope(deg, 0.5);
    EXPECT_LT(std::abs(r.x_end), 1e-6) << deg;
    EXPECT_LT(std::abs(r.v_end), 1e-9) << deg;
  }
}

TEST(SimPhysics, BlockSlidesDownASlopeAtCoulombAcceleration) {
  for (auto m : {ciid::forward::Method::kAdmm, ciid::forward::Method::kPgs}) {
    for (auto [deg, mu] : {std::pair{30.0, 0.3}, std::pair{35.0, 0.6}, std::pair{20.0, 0.1}}) {
      const double th = deg * std::numbers::pi / 180.0;
      const double a = kG * (std::sin(th) - mu * std::cos(th));
      const SlopeRun r = run_slope(deg, mu, m);
      // Acceleration from the velocity gained between t = 0.5 s and t = 1 s.
      const double a_meas = (r.v_end - r.v_mid) / 0.5;
      EXPECT_NEAR(a_meas / a, 1.0, 0.01) << deg << " " << mu << " " << ciid::forward::to_string(m);
      EXPECT_NEAR(r.x_end / (0.5 * a), 1.0, 0.01) << deg << " " << mu;
    }
  }
}

TEST(SimPhysics, SlidingBlockDeceleratesAtMuGAgainstTheSlipAndStops) {
  const double mu = 0.4;
  const Eigen::Vector3d v0(1.0, 0.5, 0.0);
  const Scene sc = scene("block_on_slope.yaml",
                         {"slope_deg=0", "mu=0.4", "robot.initial.linear_velocity=[1.0, 0.5, 0.0]"});
  auto sim = ciid::sim::make_simulator(sc);
  const double t_stop = v0.norm() / (mu * kG);
  int slipping_steps = 0;
  for (int k = 1; k <= 500; ++k) {
    const Eigen::Vector2d v_before = sim->v().head<2>();
    ASSERT_EQ(sim->step(), StepStatus::kOk);
    const Eigen::Vector2d v_after = sim->v().head<2>();
    if (v_after.norm() > 1e-3) {
      ++slipping_steps;
      // Deceleration μg, along −v (the direction does not turn: maximum dissipation).
      const Eigen::Vector2d dv = (v_after - v_before) / 1e-3;
      EXPECT_NEAR(dv.norm(), mu * kG, 1e-6 * mu * kG) << k;
      EXPECT_NEAR(v_after.normalized().dot(v0.head<2>().normalized()), 1.0, 1e-9) << k;
      // Every contact's friction impulse is on the cone boundary and opposes the slip.
      for (int i = 0; i < sim->num_contacts(); ++i) {
        const Eigen::Vector3d l = sim->impulse(i);
        const Eigen::Vector3d lt = sim->contact(i).frame * Eigen::Vector3d(l.x(), l.y(), 0.0);
        if (l.z() < 1e-9) continue;
        EXPECT_NEAR(lt.norm(), mu * l.z(), 1e-9) << k;
        EXPECT_NEAR(lt.head<2>().normalized().dot(v0.head<2>().normalized()), -1.0, 1e-9) << k;
      }
    }
  }
  // Stops at t = |v0| / (μ g) (to one step) and stays.
  EXPECT_NEAR(slipping_steps * 1e-3, t_stop, 2e-3);
  EXPECT_LT(sim->v().norm(), 1e-9);
  // Distance |v0|² / (2 μ g), to the O(Δt) of the scheme.
  EXPECT_NEAR(sim->q().head<2>().norm(), v0.squaredNorm() / (2 * mu * kG), 2e-3);
}

TEST(SimPhysics, DroppedBallLandsWithoutBounceOrEnergyGain) {
  // Solver tolerance 1e-12 m/s, so that "no gain" can be checked at 1e-12 J per step (a residual
  // velocity ε at rest is worth about m g Δt ε of potential energy per step).
  const Scene sc = scene("ball_drop.yaml", {"sim.tolerance=1e-12", "sim.rel_tolerance=1e-12"});
  auto sim = ciid::sim::make_simulator(sc);
  double e_prev = sim->energy();
  const double e0 = e_prev;
  bool landed = false;
  double z_min_after_landing = 1e9;
  for (int k = 0; k < 1500; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk);
    const double e = sim->energy();
    EXPECT_LE(e, e_prev + 1e-12) << "energy gain at step " << k;
    e_prev = e;
    if (sim->num_contacts() > 0 && sim->impulse(0).z() > 0) landed = true;
    if (landed) {
      z_min_after_landing = std::min(z_min_after_landing, sim->q()(2));
      EXPECT_LE(sim->v()(2), 1e-9) << "upward velocity (bounce) at step " << k;
      EXPECT_LT(sim->q()(2), z_min_after_landing + 1e-9);
    }
  }
  EXPECT_TRUE(landed);
  EXPECT_NEAR(sim->q()(2), 0.1, 1e-4);
  EXPECT_LT(sim->v().norm(), 1e-9);
  // All the drop's energy m g h (0.4 m) is gone.
  EXPECT_NEAR(e0 - sim->energy(), 1.0 * kG * 0.4, 1e-3);
}

TEST(SimPhysics, PushGivesTheImpulseItCarries) {
  // Ball in zero gravity, no ground: F = 2 N along y for 0.25 s gives Δv = F T / m = 0.5 m/s.
  const Scene sc = scene(
      "ball_drop.yaml",
      {"sim.gravity=[0, 0, 0]", "pushes=[{frame: ball, force: [0, 2, 0], start: 0.1, duration: 0.25}]"});
  auto sim = ciid::sim::make_simulator(sc);
  for (int k = 0; k < 500; ++k) ASSERT_EQ(sim->step(), StepStatus::kOk);
  EXPECT_NEAR(sim->v()(1), 0.5, 1e-12);
  EXPECT_NEAR(sim->v()(0), 0.0, 1e-15);
  // Moved 0.5 m/s × (0.5 − 0.35) s after the push, plus 0.5 · 2 · 0.25² during it.
  EXPECT_NEAR(sim->q()(1), 0.5 * 0.15 + 0.5 * 2.0 * 0.25 * 0.25, 1e-3);
}

// Free-floating Go2 for 10 s with h = Δt / substeps: the worst relative drift of the spatial
// momentum and of the energy.
std::pair<double, double> go2_free_float_drift(int substeps) {
  // No gravity, no ground, joints free (no PD, no damping, no end stops: an inelastic stop takes
  // energy by design, SimEndStops tests them): momentum and energy are exactly conserved by the
  // continuous dynamics.
  Scene sc = scene(
      "go2_drop.yaml",
      {"sim.gravity=[0, 0, 0]", "control.mode=zero", "sim.joint_limits=false", "robot.joints.damping=0",
       "robot.joints.armature=0", "sim.substeps=" + std::to_string(substeps),
       "robot.initial.linear_velocity=[0.3, -0.2, 0.1]", "robot.initial.angular_velocity=[0.5, 0.8, -0.4]"});
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int i = 6; i < sc.model->nv; ++i) sc.v0(i) = u(rng);
  sc.root.remove("environment");
  auto sim = ciid::sim::make_simulator(sc);
  const Eigen::Matrix<double, 6, 1> h0 = sim->momentum();
  const double e0 = sim->energy();
  double worst_h = 0.0, worst_e = 0.0;
  for (int k = 0; k < 10000; ++k) {
    EXPECT_EQ(sim->step(), StepStatus::kOk);
    if (k % 100 == 99) {
      worst_h = std::max(worst_h, (sim->momentum() - h0).norm() / h0.norm());
      worst_e = std::max(worst_e, std::abs(sim->energy() - e0) / e0);
      EXPECT_NEAR(sim->q().segment<4>(3).norm(), 1.0, 1e-14);
    }
  }
  return {worst_h, worst_e};
}

TEST(SimPhysics, FreeFloatingGo2ConservesMomentumAndEnergyToFirstOrder) {
  // Semi-implicit Euler conserves them up to O(h): small at h = 1 ms, and ten times smaller at
  // h = 0.1 ms (which shows the drift is the scheme's, not a modelling error).
  const auto [h1, e1] = go2_free_float_drift(1);
  const auto [h10, e10] = go2_free_float_drift(10);
  std::printf(
      "Go2 free float 10 s, relative drift: momentum %.3g (h 1 ms) %.3g (h 0.1 ms), energy %.3g / %.3g\n", h1,
      h10, e1, e10);
  RecordProperty("momentum_rel_drift_1ms", std::to_string(h1));
  RecordProperty("energy_rel_drift_1ms", std::to_string(e1));
  EXPECT_LT(h1, 1e-2);
  EXPECT_LT(e1, 2e-2);
  EXPECT_GT(h1 / h10, 7.0);
  EXPECT_LT(h1 / h10, 13.0);
  EXPECT_GT(e1 / e10, 7.0);
  EXPECT_LT(e1 / e10, 13.0);
}

TEST(SimPhysics, SubStepsCarryTheirShareOfTheWeight) {
  const Scene sc = scene("ball_drop.yaml",
                         {"robot.initial.position=[0, 0, 0.1]", "sim.substeps=5", "sim.tolerance=1e-12"});
  auto sim = ciid::sim::make_simulator(sc);
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk);
    EXPECT_NEAR(sim->impulse(0).z(), kG * 1e-3 / 5, 1e-11);  // per sub-step of h = 0.2 ms
  }
  EXPECT_NEAR(sim->time(), 0.1, 1e-12);
  EXPECT_NEAR(sim->q()(2), 0.1, 1e-9);
}

TEST(SimPhysics, JointCoulombFrictionHoldsTheArmAgainstGravity) {
  // Zero torque, no PD: with 150 N m of joint friction (above every gravity torque of the Panda in
  // this pose) the arm must not move; with none it falls.
  for (double friction : {150.0, 0.0}) {
    const Scene sc =
        scene("panda_rest.yaml", {"control.mode=zero", "robot.joints.friction=" + std::to_string(friction)});
    auto sim = ciid::sim::make_simulator(sc);
    for (int k = 0; k < 300; ++k) ASSERT_EQ(sim->step(), StepStatus::kOk);
    const double moved = (sim->q() - sc.q0).lpNorm<Eigen::Infinity>();
    if (friction > 0)
      EXPECT_LT(moved, 1e-12);
    else
      EXPECT_GT(moved, 1e-2);
  }
}

TEST(SimPhysics, MotorTorqueSaturatesAtTheEffortLimit) {
  // A PD target far away with a stiff gain asks for far more than the 12 N m of joint 7.
  const Scene sc = scene("panda_rest.yaml", {"control.target={panda_joint7: 2.5}", "control.kp=5000"});
  auto sim = ciid::sim::make_simulator(sc);
  ASSERT_EQ(sim->step(), StepStatus::kOk);
  EXPECT_DOUBLE_EQ(sim->applied_torque()(6), 12.0);
  for (int j = 0; j < 7; ++j)
    EXPECT_LE(std::abs(sim->applied_torque()(j)), sc.joints.effort_limit(j) + 1e-12);
  // A NaN command never reaches the motor.
  Eigen::VectorXd tau = Eigen::VectorXd::Zero(7);
  tau(2) = std::numeric_limits<double>::quiet_NaN();
  sim->set_torque(tau);
  ASSERT_EQ(sim->step(), StepStatus::kOk);
  EXPECT_TRUE(sim->applied_torque().allFinite());
}

TEST(SimPhysics, AdmmAndPgsAgreeOnTheContactProblemsOfRealSteps) {
  // Go2 landing: along the way the steps have 0..5 contacts in every mode; at each step with
  // contacts, solve the same problem with both methods and compare the impulses.
  const Scene sc = scene("go2_drop.yaml");
  auto sim = ciid::sim::make_simulator(sc);
  ciid::forward::Settings sa;
  sa.max_iterations = 10000;
  sa.abs_tol = sa.rel_tol = 1e-12;
  ciid::forward::Settings sp = sa;
  sp.method = ciid::forward::Method::kPgs;
  ciid::forward::Workspace ws(16);
  ciid::forward::Result ra(16), rp(16);
  int compared = 0;
  double worst = 0.0;
  for (int k = 0; k < 600; ++k) {
    ASSERT_NE(sim->step(), StepStatus::kFailed);
    const int nc = sim->num_contacts();
    if (nc == 0 || k % 5) continue;
    ASSERT_EQ(solve(sa, sim->last_delassus(), sim->last_drift(), sim->last_mu(), ws, ra),
              ciid::forward::SolveStatus::kSolved);
    ASSERT_EQ(solve(sp, sim->last_delassus(), sim->last_drift(), sim->last_mu(), ws, rp),
              ciid::forward::SolveStatus::kSolved);
    const double scale = std::max(1e-6, ra.lambda.head(3 * nc).lpNorm<Eigen::Infinity>());
    const double d = (ra.lambda.head(3 * nc) - rp.lambda.head(3 * nc)).lpNorm<Eigen::Infinity>() / scale;
    worst = std::max(worst, d);
    EXPECT_LT(d, 1e-6) << "step " << k << " with " << nc << " contacts";
    ++compared;
  }
  std::printf("compared %d steps, worst relative impulse difference %.3g\n", compared, worst);
  EXPECT_GT(compared, 50);
}

// A Panda PD re-hold after a 0.7 s fall (tests/sim/frontend_dds_test.cpp once failed at it):
// with the sanding table, the pad lands on the table 0.14 s into the fall and the arm folds over
// it. Without end stops joint 6 turned to ~4.4 rad (URDF upper limit 3.75) and joint 4 to ~-3.8
// (lower limit -3.07); from there the PD's way back pressed the pad into the table: it stuck under
// a normal force of a few hundred N, a true static equilibrium, not a solver fault. With the end
// stops the joints stay within their limits and the re-hold ends within g(q)/kp of the target,
// as it does without the table.
double rehold_after_fall(const std::vector<std::string>& overrides, double* pad_force, double* q6_max,
                         double* speed) {
  Scene sc = scene("panda_rest.yaml", overrides);
  auto sim = ciid::sim::make_simulator(sc);
  ciid::sim::PdHold off = sc.pd;
  off.enabled = false;
  sim->set_pd_hold(off);
  *q6_max = -1e9;
  for (int k = 0; k < 700; ++k) {
    EXPECT_NE(sim->step(), StepStatus::kFailed);
    *q6_max = std::max(*q6_max, sim->q()(5));
  }
  sim->set_pd_hold(sc.pd);
  for (int k = 0; k < 1500; ++k) EXPECT_NE(sim->step(), StepStatus::kFailed);
  *pad_force = sum_normal_impulse(*sim) / sc.settings.dt;
  *speed = sim->v().norm();
  return (sim->q() - sc.q0).lpNorm<Eigen::Infinity>();
}

TEST(SimPhysics, PandaFallenOntoTheTableReholdsWithEndStopsAndIsWedgedWithout) {
  constexpr double kQ6Upper = 3.7525;  // panda_joint6's URDF upper limit
  double force = 0.0, q6 = 0.0, speed = 0.0;
  const double stops = rehold_after_fall({}, &force, &q6, &speed);
  EXPECT_LE(q6, kQ6Upper + 1e-6) << "joint 6 stays within its end stop";
  EXPECT_LT(stops, 0.08) << "back at the target, within g(q)/kp";
  EXPECT_EQ(force, 0.0) << "the pad is off the table";
  const double wedged = rehold_after_fall({"sim.joint_limits=false"}, &force, &q6, &speed);
  EXPECT_GT(q6, kQ6Upper + 0.3) << "joint 6 went past where its stop would be";
  EXPECT_GT(wedged, 1.0);
  EXPECT_GT(force, 100.0) << "the PD presses the pad into the table";
  EXPECT_LT(speed, 1e-6) << "and it stays there: a static equilibrium";
  const double free =
      rehold_after_fall({"environment_file=../environments/flat_ground.yaml"}, &force, &q6, &speed);
  EXPECT_LT(free, 0.08);
  EXPECT_EQ(force, 0.0);
}

// One link on a vertical hinge (axis z, gravity along −z: no gravity torque), limits ±0.5 rad,
// I = m l² + Izz = 1·0.5² + 0.01 = 0.26 kg m² about the axis. No damping, no friction.
std::unique_ptr<Simulator> hinge(bool joint_limits) {
  const char* urdf = R"(<?xml version="1.0"?>
<robot name="hinge">
  <link name="base"/>
  <link name="arm">
    <inertial><origin xyz="0.5 0 0"/><mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="hinge" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="100" velocity="50"/>
  </joint>
</robot>)";
  auto model = std::make_shared<const ciid::dynamics::Model>(ciid::dynamics::load_urdf_string(urdf));
  ciid::sim::SimSettings st;
  st.joint_limits = joint_limits;
  st.solver.abs_tol = 1e-13;
  st.solver.rel_tol = 1e-13;
  return std::make_unique<Simulator>(model, nullptr, ciid::sim::JointProperties{}, st);
}

TEST(SimEndStops, HingeSwungIntoItsLimitStopsThereInelasticallyAndHoldsAStaticTorque) {
  constexpr double kI = 0.26, kH = 1e-3, kLimit = 0.5;
  auto sim = hinge(true);
  ASSERT_EQ(sim->max_limits(), 1);
  Eigen::VectorXd q(1), v(1), tau(1);
  q << 0.0;
  v << 2.0;  // reaches the limit after 0.25 s
  sim->set_state(q, v);
  const double e0 = sim->kinetic_energy();
  EXPECT_NEAR(e0, 0.5 * kI * 4.0, 1e-12);
  int hit = -1;
  for (int k = 0; k < 400; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk) << k;
    const double e = sim->kinetic_energy();
    ASSERT_LE(e, e0 + 1e-12) << "energy created at step " << k;
    ASSERT_LE(sim->q()(0), kLimit + 1e-12) << "through the stop at step " << k;
    if (hit >= 0) {
      // The step after the one that closed the gap: inelastic, no bounce, at rest on the stop.
      ASSERT_NEAR(sim->q()(0), kLimit, 1e-12) << k;
      ASSERT_NEAR(sim->v()(0), 0.0, 1e-10) << k;
    } else {
      ASSERT_NEAR(sim->v()(0), 2.0, 1e-12) << "free rotation until the stop, step " << k;
    }
    if (hit < 0 && sim->q()(0) >= kLimit - 1e-12) hit = k;
  }
  EXPECT_EQ(hit, 249) << "q = 2 rad/s · t reaches 0.5 exactly at t = 0.25 s (the 250th step)";
  // The impact took all the kinetic energy: 0.52 J.
  EXPECT_LT(sim->kinetic_energy(), 1e-18);

  // A torque into the stop: it stays, and the stop's impulse per step is exactly τ h.
  tau << 3.0;
  sim->set_torque(tau);
  for (int k = 0; k < 200; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk);
    ASSERT_NEAR(sim->q()(0), kLimit, 1e-12);
    ASSERT_EQ(sim->num_limits(), 1);
    EXPECT_EQ(sim->limit(0).side, -1) << "the upper limit";
    ASSERT_NEAR(sim->limit_impulse(0), 3.0 * kH, 1e-10);  // to the solver's tolerance
  }
  // A torque away from it: the stop never pulls (impulse 0), the hinge accelerates at τ/I.
  tau << -3.0;
  sim->set_torque(tau);
  for (int k = 1; k <= 20; ++k) {
    ASSERT_EQ(sim->step(), StepStatus::kOk);
    for (int i = 0; i < sim->num_limits(); ++i) EXPECT_NEAR(sim->limit_impulse(i), 0.0, 1e-13);
    EXPECT_NEAR(sim->v()(0), -3.0 / kI * kH * k, 1e-10);
  }
  EXPECT_LT(sim->q()(0), kLimit);

  // Without end stops (sim.joint_limits: false) the same swing passes the limit.
  auto free = hinge(false);
  EXPECT_EQ(free->max_limits(), 0);
  free->set_state((Eigen::VectorXd(1) << 0.0).finished(), (Eigen::VectorXd(1) << 2.0).finished());
  for (int k = 0; k < 400; ++k) ASSERT_EQ(free->step(), StepStatus::kOk);
  EXPECT_NEAR(free->q()(0), 0.8, 1e-9);
}

// The Go2 dropped with its motors off (zero torque, go2_drop.yaml): the legs fold under the
// body until the joints reach their stops, solved together with the feet's contacts. Every
// joint stays within its URDF limits; without the stops some pass them. The total energy never
// grows by more than the scheme's own error and ends far below the start.
TEST(SimEndStops, Go2DroppedWithMotorsOffFoldsOntoItsStopsNotThroughThem) {
  double worst_excess[2] = {0, 0};
  for (const bool stops : {true, false}) {
    const Scene sc = scene("go2_drop.yaml", {"control.mode=zero",
                                             std::string("sim.joint_limits=") + (stops ? "true" : "false")});
    auto sim = ciid::sim::make_simulator(sc);
    const ciid::dynamics::Model& m = sim->model();
    const double e0 = sim->energy();
    double e_max = e0;
    int with_stops = 0;
    for (int k = 0; k < 1500; ++k) {
      ASSERT_NE(sim->step(), StepStatus::kFailed) << k;
      ASSERT_TRUE(sim->q().allFinite() && sim->v().allFinite());
      for (int j = 7; j < m.nq; ++j) {
        const double over =
            std::max(m.lower_position_limit(j) - sim->q()(j), sim->q()(j) - m.upper_position_limit(j));
        worst_excess[stops ? 0 : 1] = std::max(worst_excess[stops ? 0 : 1], over);
      }
      with_stops += sim->num_limits() > 0 && sim->limit_impulse(0) > 0;
      e_max = std::max(e_max, sim->energy());
    }
    if (stops) {
      std::printf(
          "Go2 drop, motors off: %d steps pressing a stop, worst excess %.3g rad, energy %.3f -> %.3f J\n",
          with_stops, worst_excess[0], e0, sim->energy());
      EXPECT_GT(with_stops, 100) << "the legs do reach their stops";
      EXPECT_LT(worst_excess[0], 1e-6);
      EXPECT_LT(e_max, e0 + 0.05);
      EXPECT_LT(sim->energy(), e0 - 1.0);
      // Lying on its stops: steps with end-stop rows allocate nothing either.
      std::size_t allocs = 0;
      int pressing = 0;
      {
        ciid::test::AllocationScope scope;
        Eigen::internal::set_is_malloc_allowed(false);
        for (int k = 0; k < 200; ++k) {
          sim->step();
          pressing += sim->num_limits() > 0;
        }
        Eigen::internal::set_is_malloc_allowed(true);
        allocs = scope.count();
      }
      EXPECT_EQ(allocs, 0u);
      EXPECT_EQ(pressing, 200);
    }
  }
  EXPECT_GT(worst_excess[1], 0.1) << "without stops the joints pass their limits";
}

TEST(SimPhysics, StepDoesNotAllocate) {
  // With joint friction, so that its solve is covered too.
  const Scene sc = scene("go2_drop.yaml", {"robot.joints.friction=0.1"});
  auto sim = ciid::sim::make_simulator(sc);
  for (int k = 0; k < 100; ++k) sim->step();  // in the air
  std::size_t allocs = 0;
  int with_contacts = 0;
  {
    ciid::test::AllocationScope scope;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int k = 0; k < 400; ++k) {
      sim->step();
      with_contacts += sim->num_contacts() > 0;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    allocs = scope.count();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_GT(with_contacts, 100);
}

}  // namespace
