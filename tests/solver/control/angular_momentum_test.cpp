// The angular-momentum task (TaskType::kAngularMomentum, YAML `type: angular_momentum`): rows
// W½ (Ag v⁺ − Ag v − dt (kd (h_des − Ag v) + ḣ_ff − Ȧg v)) on the centroidal angular momentum.
// Checked on the Go2: standing, a dominant task gets the momentum it asks for in one tick from
// the ground forces (and none is made without it); in flight no torque can change it, so the prediction
// keeps Ag v⁺ = Ag v − dt Ȧg v whatever the task asks; configuration errors name the key.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <random>
#include <string>

#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "controller_yaml.hpp"
#include "go2_standing.hpp"
#include "test_paths.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

// go2_standing.yaml plus an angular_momentum task (its node given).
Controller go2_with(const YAML::Node& task, const std::string& tag) {
  YAML::Node c = test::shipped_controller_yaml("go2_standing.yaml");
  c["tasks"].push_back(task);
  return Controller::from_yaml(test::write_temp_yaml(c, "angular_momentum_" + tag));
}

YAML::Node momentum_task(double weight, double kd) {
  YAML::Node t;
  t["name"] = "momentum";
  t["type"] = "angular_momentum";
  t["weight"] = weight;
  t["kd"] = kd;
  return t;
}

// The Go2 at its posture target, level, feet on z = 0 (or `lift` above it), at rest.
State go2_at_rest(Controller& c, const Controller::Targets& t, double lift) {
  State s = c.make_state();
  s.q.tail(c.na()) = t[static_cast<std::size_t>(c.task_index("posture"))].joints_q;
  s.q[2] = test::go2_standing_height(c.model(), s.q.tail(c.na())) + lift;
  return s;
}

Eigen::Vector3d momentum_after(const Controller& c, const State& s, const Command& cmd) {
  dynamics::Data d(c.model());
  return dynamics::centroidal_angular_momentum_matrix(c.model(), d, s.q) * cmd.v_next;
}

// At rest Ag v = 0 and Ȧg v = 0, so the rows ask Ag v⁺ = dt kd h_des: 4, 10 and 4 N m of roll,
// pitch and yaw for one tick (kd dt = 0.5), within what the feet can push (the Go2's weight on
// ±0.19 m and ±0.05 m levers, friction for the yaw).
TEST(AngularMomentumTask, StandingTheFeetGiveTheMomentumAsked) {
  const double kd = 500.0;
  const Eigen::Vector3d h(0.004, 0.01, 0.004);
  Controller c = go2_with(momentum_task(1e4, kd), "stand");
  Controller::Targets t = c.make_targets();
  const State s = go2_at_rest(c, t, 0.0);
  c.hold(s, t);
  const auto mi = static_cast<std::size_t>(c.task_index("momentum"));
  t[mi].velocity.tail<3>() = h;
  Command cmd = c.make_command();
  ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk);
  ASSERT_EQ(cmd.num_contacts, 4);
  const Eigen::Vector3d asked = c.settings().dt * kd * h;
  const Eigen::Vector3d got = momentum_after(c, s, cmd);
  EXPECT_LT((got - asked).norm(), 1e-3 * asked.norm()) << got.transpose() << " asked " << asked.transpose();
  // (How the feet give it is the QPCC's choice: measured, two stick, one slides, one lifts.)
  // Off (weight scale 0), the standing controller keeps the robot still: no momentum.
  t[mi].weight_scale = 0.0;
  Controller c0 = go2_with(momentum_task(1e4, kd), "stand_off");
  Controller::Targets t0 = c0.make_targets();
  c0.hold(s, t0);
  t0[mi] = t[mi];
  ASSERT_EQ(c0.step(s, t0, cmd), StepStatus::kOk);
  EXPECT_LT(momentum_after(c0, s, cmd).norm(), 0.01 * asked.norm());
}

// 10 cm up, joints and base spinning: the only external force is gravity, which has no moment
// about the centre of mass, and joint torques are internal, so the task (however heavy) cannot
// move the momentum off its drift.
TEST(AngularMomentumTask, InFlightNoTorqueChangesTheMomentum) {
  Controller c = go2_with(momentum_task(1e4, 1000.0), "flight");
  Controller::Targets t = c.make_targets();
  State s = go2_at_rest(c, t, 0.1);
  c.hold(s, t);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int k = 0; k < s.v.size(); ++k) s.v[k] = U(rng);
  t[static_cast<std::size_t>(c.task_index("momentum"))].velocity.tail<3>().setZero();
  Command cmd = c.make_command();
  ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk);
  ASSERT_EQ(cmd.num_contacts, 0);
  dynamics::Data d(c.model());
  const Eigen::Vector3d L = dynamics::centroidal_angular_momentum_matrix(c.model(), d, s.q) * s.v;
  dynamics::forward_kinematics(c.model(), d, s.q, s.v, Eigen::VectorXd::Zero(s.v.size()));
  const Eigen::Vector3d expect =
      L - c.settings().dt * dynamics::centroidal_angular_momentum_drift(c.model(), d);
  ASSERT_GT(L.norm(), 0.05) << "the state spins";
  EXPECT_LT((momentum_after(c, s, cmd) - expect).norm(), 1e-9 * L.norm());
  EXPECT_TRUE(cmd.tau.allFinite());
}

TEST(AngularMomentumTask, ConfigErrorsNameTheKey) {
  const auto expect_error = [](const YAML::Node& task, const std::string& key) {
    try {
      (void)go2_with(task, "bad");
      ADD_FAILURE() << "no error for " << key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("tasks[2]." + key), std::string::npos) << e.what();
    }
  };
  YAML::Node kp = momentum_task(1.0, 10.0);
  kp["kp"] = 5.0;  // a momentum has no position error to act on
  expect_error(kp, "kp");
  YAML::Node kd = momentum_task(1.0, -1.0);
  expect_error(kd, "kd");
  YAML::Node size = momentum_task(1.0, 10.0);
  size["target"]["momentum"] = std::vector<double>{0.0, 1.0};
  expect_error(size, "target.momentum");
  YAML::Node other = momentum_task(1.0, 10.0);
  other["target"]["position"] = std::vector<double>{0.0, 0.0, 0.0};
  expect_error(other, "target");
  // A momentum target given in the file is the task's initial target.
  YAML::Node good = momentum_task(2.0, 10.0);
  good["target"]["momentum"] = std::vector<double>{0.1, -0.2, 0.3};
  Controller c = go2_with(good, "good");
  const auto i = static_cast<std::size_t>(c.task_index("momentum"));
  EXPECT_EQ(c.tasks()[i].type, TaskType::kAngularMomentum);
  EXPECT_EQ(c.tasks()[i].dim, 3);
  EXPECT_EQ(c.make_targets()[i].velocity.tail<3>(), Eigen::Vector3d(0.1, -0.2, 0.3));
}

}  // namespace
