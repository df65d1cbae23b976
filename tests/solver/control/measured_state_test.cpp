// The controller's measured-state handling (ControllerSettings::measured_state): the one-tick
// prediction (an identity with the previous step's v+), the quantization cell, the contact
// velocity projection, configuration errors naming the key, and no allocation with all of it on.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <string>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "controller_yaml.hpp"
#include "go2_standing.hpp"
#include "own_plant.hpp"
#include "panda_at_rest.hpp"
#include "test_paths.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

// A shipped controller config with `measured_state` set, written to a temporary file (paths made
// absolute so it loads from there).
Controller with_measured_state(const std::string& name, const YAML::Node& ms, const std::string& tag) {
  YAML::Node c = test::shipped_controller_yaml(name);
  c["measured_state"] = ms;
  return Controller::from_yaml(test::write_temp_yaml(c, "measured_state_" + tag));
}

// The Panda at rest in a pose away from its limits and singularities.

State go2_on_ground(Controller& c, const Controller::Targets& t) {
  const dynamics::Model& m = c.model();
  State s = c.make_state();
  s.q.tail(c.na()) = t[static_cast<std::size_t>(c.task_index("posture"))].joints_q;
  s.q[2] = test::go2_standing_height(m, s.q.tail(c.na()));
  return s;
}

// With delay_ticks 1 and the measurement as is, a step given the same state twice runs the second
// time on that state moved one tick by the first step's own prediction: v = v+, q = q ⊕ dt v+.
TEST(MeasuredState, OneTickPredictionIsThePreviousStepsVPlus) {
  YAML::Node ms;
  ms["delay_ticks"] = 1;
  Controller c = with_measured_state("panda_free_space.yaml", ms, "delay");
  Controller::Targets t = c.make_targets();
  State s = test::panda_at_rest(c);
  s.v.tail(c.na()) << 0.2, -0.1, 0.05, 0.3, -0.2, 0.1, 0.4;
  c.hold(s, t);
  t[0].position.x() += 0.02;  // something to do
  Command cmd = c.make_command();
  ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk);
  EXPECT_EQ((c.estimated().q - s.q).norm(), 0.0) << "first tick: nothing predicted yet";
  const Eigen::VectorXd v1 = cmd.v_next;
  Eigen::VectorXd q1(s.q.size());
  dynamics::integrate(c.model(), s.q, v1, c.settings().dt, q1);
  ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk);
  EXPECT_LT((c.estimated().v - v1).norm(), 1e-12);
  EXPECT_LT((c.estimated().q - q1).norm(), 1e-12);
  EXPECT_GT((v1 - s.v).norm(), 1e-3) << "the prediction moved the state";
  // A reset starts from the measurement again.
  c.reset_warm_start();
  ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk);
  EXPECT_EQ((c.estimated().v - s.v).norm(), 0.0);
}

// Gain 0 with a step: the estimate is the prediction held within ±step of each reading.
TEST(MeasuredState, EstimateStaysInTheQuantizationCell) {
  YAML::Node ms;
  ms["joint_position_gain"] = 0.0;
  ms["joint_position_step"] = 1e-3;
  ms["joint_velocity_gain"] = 0.0;
  ms["joint_velocity_step"] = 0.01;
  Controller c = with_measured_state("panda_free_space.yaml", ms, "cell");
  Controller::Targets t = c.make_targets();
  State s = test::panda_at_rest(c);
  c.hold(s, t);
  Command cmd = c.make_command();
  ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk);
  // The prediction from rest under gravity compensation barely moves: inside the cell of the same
  // reading it is kept as it is.
  Eigen::VectorXd qp(s.q.size());
  dynamics::integrate(c.model(), s.q, cmd.v_next, c.settings().dt, qp);
  const Eigen::VectorXd vp = cmd.v_next;
  ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk);
  EXPECT_LT((c.estimated().q - qp).norm(), 1e-12);
  EXPECT_LT((c.estimated().v - vp).norm(), 1e-12);
  // A reading 5 mrad and 0.1 rad/s away: the estimate moves to the edge of its cell, no further.
  State far = s;
  far.q.tail(c.na()).array() += 5e-3;
  far.v.tail(c.na()).array() -= 0.1;
  ASSERT_TRUE(c.step(far, t, cmd) == StepStatus::kOk);
  const Eigen::VectorXd dq = c.estimated().q.tail(c.na()) - far.q.tail(c.na());
  const Eigen::VectorXd dv = c.estimated().v.tail(c.na()) - far.v.tail(c.na());
  for (int j = 0; j < c.na(); ++j) {
    EXPECT_NEAR(dq[j], -1e-3, 1e-12) << j;
    EXPECT_NEAR(dv[j], 0.01, 1e-12) << j;
  }
}

// A steady model error: the readings stay at rest while every step predicts motion (a target
// 2 cm away). With gain 0 the estimate is the prediction held in the cell, so the error walks to
// the cell's edge and stays there (what made the sanding's pad hover over CAN, docs/controller.md).
// With gain k it is v_next + k (reading - v_next) each tick (inside the cell), so it settles at
// (1 - k)/k times the per-tick prediction, inside the cell.
TEST(MeasuredState, AGainBoundsTheDriftThatGainZeroLeavesAtTheCellsEdge) {
  constexpr double kStep = 0.05;
  const double gains[2] = {0.0, 0.3};
  double settled_error[2] = {0.0, 0.0};
  for (int i = 0; i < 2; ++i) {
    const double gain = gains[i];
    YAML::Node ms;
    ms["joint_velocity_gain"] = gain;
    ms["joint_velocity_step"] = kStep;
    Controller c = with_measured_state("panda_free_space.yaml", ms, "drift" + std::to_string(i));
    Controller::Targets t = c.make_targets();
    State s = test::panda_at_rest(c);
    c.hold(s, t);
    t[0].position.x() += 0.02;
    Command cmd = c.make_command();
    double largest_prediction = 0.0;
    for (int k = 0; k < 300; ++k) {
      const Eigen::VectorXd v_next = cmd.v_next;
      ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk) << k;
      const Eigen::VectorXd e = c.estimated().v.tail(c.na()) - s.v.tail(c.na());
      if (k > 0 && gain > 0.0 && e.cwiseAbs().maxCoeff() < kStep) {
        // The update itself: v_next + k (0 - v_next), the reading being 0.
        const Eigen::VectorXd want = (1.0 - gain) * v_next.tail(c.na());
        EXPECT_LT((c.estimated().v.tail(c.na()) - want).cwiseAbs().maxCoeff(), 1e-12) << k;
      }
      largest_prediction = std::max(largest_prediction, (cmd.v_next - c.estimated().v).cwiseAbs().maxCoeff());
    }
    settled_error[i] = (c.estimated().v - s.v).tail(c.na()).cwiseAbs().maxCoeff();
    if (gain > 0.0) {
      EXPECT_LE(settled_error[i], (1.0 - gain) / gain * largest_prediction + 1e-12);
    }
  }
  EXPECT_NEAR(settled_error[0], kStep, 1e-12) << "gain 0: the error sits on the cell's edge";
  EXPECT_LT(settled_error[1], 0.5 * kStep) << "gain 0.3: well inside the cell";
}

// The Go2 on four loaded feet, measured with a 1 cm/s downward base velocity: the projection takes
// the feet's normal velocity out of the estimate (the ground stops them), to 1e-9.
TEST(MeasuredState, LoadedContactsDoNotMoveAlongTheirNormal) {
  YAML::Node ms;
  ms["project_contacts"] = true;
  Controller c = with_measured_state("go2_standing.yaml", ms, "project");
  Controller::Targets t = c.make_targets();
  State s = go2_on_ground(c, t);
  c.hold(s, t);
  Command cmd = c.make_command();
  ASSERT_TRUE(c.step(s, t, cmd) == StepStatus::kOk);
  ASSERT_EQ(cmd.num_contacts, 4);
  for (int i = 0; i < 4; ++i) ASSERT_GT(cmd.lambda_c[3 * i + 2], 0.0) << "foot " << i << " loaded";
  State moving = s;
  moving.v[2] = -0.01;  // base z (body axes = world axes: level base)
  ASSERT_TRUE(c.step(moving, t, cmd) == StepStatus::kOk);
  const Eigen::MatrixXd& J = c.contacts().jacobian();
  const Eigen::VectorXd& v = c.estimated().v;
  double raw = 0.0;
  for (int i = 0; i < 4; ++i) {
    raw = std::max(raw, std::abs(J.row(3 * i + 2).dot(moving.v)));
    EXPECT_LT(std::abs(J.row(3 * i + 2).dot(v)), 1e-9) << "foot " << i;
  }
  EXPECT_GT(raw, 5e-3) << "the measurement had the feet moving into the ground";
}

TEST(MeasuredState, ConfigErrorsNameTheKey) {
  const auto expect_key = [](const YAML::Node& ms, const std::string& key, const std::string& tag) {
    try {
      with_measured_state("panda_free_space.yaml", ms, tag);
      ADD_FAILURE() << "no error for " << key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  YAML::Node a;
  a["delay_ticks"] = 2;
  expect_key(a, "measured_state.delay_ticks", "e1");
  YAML::Node b;
  b["joint_velocity_gain"] = 1.5;
  expect_key(b, "measured_state.joint_velocity_gain", "e2");
  YAML::Node d;
  d["joint_position_step"] = std::vector<double>{1e-3, 1e-3};  // 7 joints
  expect_key(d, "measured_state.joint_position_step", "e3");
  YAML::Node e;
  e["joint_position_gain"] = 0.0;  // no step: the reading would be unused
  expect_key(e, "measured_state", "e4");
  YAML::Node f;
  f["delay"] = 1;
  expect_key(f, "measured_state.delay", "e5");
}

// Every part on, through closed loops with the contacts made and kept: no allocation in step.
// The plant is the controller's own prediction, read one tick late when delay_ticks is 1. Two
// configurations: that plant lets loaded feet move along their normal (the QPCC's gap
// correction), which the projection (a rigid contact's model) rightly removes from the estimate.
TEST(MeasuredState, StepWithEstimationNeverAllocates) {
  for (const int delay : {1, 0}) {
    YAML::Node ms;
    ms["delay_ticks"] = delay;
    ms["joint_position_gain"] = 0.5;
    ms["joint_position_step"] = 2.5e-4;
    ms["joint_velocity_gain"] = 0.3;
    ms["joint_velocity_step"] = 0.03;
    ms["project_contacts"] = delay == 0;
    Controller c = with_measured_state("go2_standing.yaml", ms, "alloc" + std::to_string(delay));
    Controller::Targets t = c.make_targets();
    State s = go2_on_ground(c, t);
    c.hold(s, t);
    t[0].position.z() += 0.01;
    State x = s, measured = s;
    int ok = 0, in_contact = 0;
    const std::size_t allocations = test::run_as_own_plant(
        c, t, x, 1000,
        [&](const State& now) -> const State& {
          if (delay == 0) measured = now;
          return measured;
        },
        [&](const Command& cmd) {
          ok += cmd.ok();
          in_contact += cmd.num_contacts == 4;
          if (delay == 1) measured = x;  // read by the next tick: one tick old
        });
    EXPECT_EQ(allocations, 0u) << "delay " << delay;
    EXPECT_GT(ok, 990) << "delay " << delay;
    EXPECT_GT(in_contact, 990) << "delay " << delay;
  }
}

}  // namespace
