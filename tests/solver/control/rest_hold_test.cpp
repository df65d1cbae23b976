// The rest hold of frame and CoM tasks (YAML `hold: {error, velocity, release}`): while the target
// is at rest, a task within its bands asks for J v+ = 0 instead of the PD's correction. Checked on
// the Panda in free space (panda_free_space.yaml's pad pose split into a position and an
// orientation task): the predicted pad velocity is zero when held and the PD's own otherwise; the
// hold stays on past the velocity band until the error passes the release; the holds on one frame
// act together; a moving target never holds; configuration errors name the key; no allocation.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <limits>
#include <string>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "controller_yaml.hpp"
#include "panda_at_rest.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

YAML::Node hold_node(double error, double velocity) {
  YAML::Node h;
  h["error"] = error;
  h["velocity"] = velocity;
  return h;
}

// The free-space Panda with pad_xyz (frame_position) and pad_ori (frame_orientation) on the pad;
// a null node leaves that task without a hold.
YAML::Node panda_yaml(const YAML::Node& pos_hold, const YAML::Node& ori_hold) {
  YAML::Node c = test::shipped_controller_yaml("panda_free_space.yaml");
  YAML::Node tasks;
  for (const char* type : {"frame_position", "frame_orientation"}) {
    YAML::Node t;
    const bool pos = std::string(type) == "frame_position";
    t["name"] = pos ? "pad_xyz" : "pad_ori";
    t["type"] = type;
    t["frame"] = "sanding_pad";
    t["weight"] = 100.0;
    t["kp"] = 100.0;
    t["kd"] = 20.0;
    const YAML::Node& h = pos ? pos_hold : ori_hold;
    if (h.IsMap()) t["hold"] = h;
    tasks.push_back(t);
  }
  tasks.push_back(c["tasks"][1]);  // posture
  c["tasks"] = tasks;
  return c;
}

Controller panda(const YAML::Node& pos_hold, const YAML::Node& ori_hold, const std::string& tag) {
  return Controller::from_yaml(test::write_temp_yaml(panda_yaml(pos_hold, ori_hold), "rest_hold_" + tag));
}

// The pad's spatial velocity (linear, angular; world axes) at v.
dynamics::Vector6d pad_velocity(const Controller& c, const State& s, const Eigen::VectorXd& v) {
  dynamics::Data d(c.model());
  dynamics::forward_kinematics(c.model(), d, s.q, v);
  dynamics::update_frame_placements(c.model(), d);
  return dynamics::frame_velocity(c.model(), d, dynamics::find_frame(c.model(), "sanding_pad"));
}

// The state moved so that the pad has a small linear and angular velocity: v = J⁺ (lin, ang).
State with_pad_velocity(const Controller& c, State s, const Eigen::Vector3d& lin,
                        const Eigen::Vector3d& ang) {
  dynamics::Data d(c.model());
  dynamics::compute_joint_jacobians(c.model(), d, s.q);
  dynamics::update_frame_placements(c.model(), d);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, c.model().nv);
  dynamics::frame_jacobian(c.model(), d, dynamics::find_frame(c.model(), "sanding_pad"), J);
  dynamics::Vector6d w;
  w << lin, ang;
  s.v = J.completeOrthogonalDecomposition().solve(w);
  return s;
}

Eigen::VectorXd step_v(Controller& c, const State& s, const Controller::Targets& t) {
  Command cmd = c.make_command();
  EXPECT_EQ(c.step(s, t, cmd), StepStatus::kOk);
  return cmd.v_next;
}

// The pad tasks with both holds and the same controller without them, targets held at one state.
struct HeldAndPd {
  explicit HeldAndPd(const std::string& tag)
      : held(panda(hold_node(1e-3, 5e-3), hold_node(0.02, 0.05), tag)),
        pd(panda(YAML::Node(), YAML::Node(), tag + "_pd")),
        th(held.make_targets()),
        tp(pd.make_targets()),
        s0(test::panda_at_rest(held)) {
    held.hold(s0, th);
    pd.hold(s0, tp);
  }
  // The same target change on both.
  template <class Edit>
  void edit(Edit&& f) {
    f(th);
    f(tp);
  }
  Controller held, pd;
  Controller::Targets th, tp;
  State s0;
};

// 0.3 mm off and moving at 1 mm/s, 0.01 rad/s: within both bands, the held rows ask v+ = 0; the PD
// asks (1 − kd dt) v + kp dt e ≈ 1.0 mm/s. The held pad moves at under 1e-3 of that (measured
// 9e-8 m/s: the posture task and the torque regularization are all that is left to pull).
TEST(RestHold, WithinTheBandsTheTasksAskForZeroVelocity) {
  HeldAndPd c("held");
  c.edit([](Controller::Targets& t) { t[0].position.x() += 3e-4; });
  const State s = with_pad_velocity(c.held, c.s0, {1e-3, 0.0, 0.0}, {0.0, 0.01, 0.0});
  ASSERT_NEAR(pad_velocity(c.held, s, s.v)[0], 1e-3, 1e-12);
  const dynamics::Vector6d vh = pad_velocity(c.held, s, step_v(c.held, s, c.th));
  const dynamics::Vector6d vp = pad_velocity(c.pd, s, step_v(c.pd, s, c.tp));
  EXPECT_LT(vh.head<3>().norm(), 1e-6) << vh.transpose();
  EXPECT_LT(vh.tail<3>().norm(), 1e-6) << vh.transpose();
  EXPECT_NEAR(vp[0], 0.98e-3 + 1e-3 * 100.0 * 3e-4, 2e-5) << "the PD continues the motion";
  EXPECT_NEAR(vp[4], 0.98 * 0.01, 2e-4);
}

// Outside the bands (or with the target moving) the held controller is the PD, to the last bit.
TEST(RestHold, OutsideTheBandsOrMovingItIsThePd) {
  struct Case {
    double dx, vx, target_vx;
    const char* what;
  };
  for (const Case& k :
       {Case{3e-3, 1e-3, 0.0, "error beyond the band"}, Case{3e-4, 8e-3, 0.0, "velocity beyond the band"},
        Case{3e-4, 1e-3, 0.05, "target moving"}}) {
    HeldAndPd c("out");
    c.edit([&](Controller::Targets& t) {
      t[0].position.x() += k.dx;
      t[0].velocity[0] = k.target_vx;
    });
    const State s = with_pad_velocity(c.held, c.s0, {k.vx, 0.0, 0.0}, Eigen::Vector3d::Zero());
    EXPECT_EQ((step_v(c.held, s, c.th) - step_v(c.pd, s, c.tp)).norm(), 0.0) << k.what;
  }
}

// Engaged, the hold stays on when the velocity leaves its band (the hold is what stops it) and goes
// off when the error passes the release (here the default, twice the error band) or the velocity
// passes the release velocity (default four times the velocity band).
TEST(RestHold, LatchesUntilTheErrorPassesTheRelease) {
  Controller held = panda(hold_node(1e-3, 5e-3), YAML::Node(), "latch");
  Controller::Targets t = held.make_targets();
  const State s0 = test::panda_at_rest(held);
  held.hold(s0, t);
  t[0].position.x() += 5e-4;
  // Engage: within both bands.
  const State slow = with_pad_velocity(held, s0, {1e-3, 0.0, 0.0}, Eigen::Vector3d::Zero());
  EXPECT_LT(pad_velocity(held, slow, step_v(held, slow, t)).head<3>().norm(), 1e-6);
  // 8 mm/s: beyond the velocity band, still held.
  const State fast = with_pad_velocity(held, s0, {8e-3, 0.0, 0.0}, Eigen::Vector3d::Zero());
  EXPECT_LT(pad_velocity(held, fast, step_v(held, fast, t)).head<3>().norm(), 1e-6);
  // 1.5 mm off: within the release, still held; 2.5 mm: released, the PD pulls toward the target.
  t[0].position.x() += 1e-3;
  EXPECT_LT(pad_velocity(held, fast, step_v(held, fast, t)).head<3>().norm(), 1e-6);
  t[0].position.x() += 1e-3;
  const dynamics::Vector6d v = pad_velocity(held, fast, step_v(held, fast, t));
  EXPECT_NEAR(v[0], 0.98 * 8e-3 + 1e-3 * 100.0 * 2.5e-3, 2e-5);
  // Back within the release but the velocity beyond the band: not re-engaged.
  t[0].position.x() -= 2e-3;
  EXPECT_GT(pad_velocity(held, fast, step_v(held, fast, t))[0], 7e-3);
  // Re-engaged at 1 mm/s, then 25 mm/s: past the release velocity (default 4 × 5 mm/s), the PD's
  // request again. Held, a velocity glitch of the estimate asked a stop within one tick, and on the
  // sanding the torques saturated and the solves hit the iteration limit.
  EXPECT_LT(pad_velocity(held, slow, step_v(held, slow, t)).head<3>().norm(), 1e-6);
  const State glitch = with_pad_velocity(held, s0, {25e-3, 0.0, 0.0}, Eigen::Vector3d::Zero());
  EXPECT_NEAR(pad_velocity(held, glitch, step_v(held, glitch, t))[0], 0.98 * 25e-3 + 1e-3 * 100.0 * 5e-4,
              2e-5);
}

// The two tasks on the pad hold together: the orientation out of its band keeps the position
// task's hold off as well.
TEST(RestHold, TheHoldsOnOneFrameActTogether) {
  HeldAndPd c("together");
  c.edit([](Controller::Targets& t) {
    t[0].position.x() += 3e-4;
    t[1].rotation = Eigen::AngleAxisd(0.05, Eigen::Vector3d::UnitX()).toRotationMatrix() * t[1].rotation;
  });
  const State s = with_pad_velocity(c.held, c.s0, {1e-3, 0.0, 0.0}, Eigen::Vector3d::Zero());
  EXPECT_EQ((step_v(c.held, s, c.th) - step_v(c.pd, s, c.tp)).norm(), 0.0);
}

TEST(RestHold, ConfigErrorsNameTheKey) {
  struct Bad {
    YAML::Node hold;
    std::string key;
  };
  YAML::Node no_velocity, negative, release_low, release_velocity_low, unknown, not_finite;
  no_velocity["error"] = 1e-3;
  negative = hold_node(-1e-3, 5e-3);
  release_low = hold_node(1e-3, 5e-3);
  release_low["release"] = 5e-4;
  release_velocity_low = hold_node(1e-3, 5e-3);
  release_velocity_low["release_velocity"] = 1e-3;
  unknown = hold_node(1e-3, 5e-3);
  unknown["gain"] = 1.0;
  not_finite = hold_node(1e-3, std::numeric_limits<double>::infinity());
  for (const Bad& b : {Bad{no_velocity, "hold.velocity"}, Bad{negative, "hold.error"},
                       Bad{release_low, "hold.release"}, Bad{release_velocity_low, "hold.release_velocity"},
                       Bad{unknown, "hold.gain"}, Bad{not_finite, "hold.velocity"}}) {
    try {
      (void)panda(b.hold, YAML::Node(), "bad");
      ADD_FAILURE() << "no error for " << b.key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("tasks[0]." + b.key), std::string::npos) << e.what();
    }
  }
  // Posture tasks have no hold.
  YAML::Node c = panda_yaml(YAML::Node(), YAML::Node());
  c["tasks"][2]["hold"] = hold_node(1e-3, 5e-3);
  try {
    (void)Controller::from_yaml(test::write_temp_yaml(c, "rest_hold_posture"));
    ADD_FAILURE() << "no error for a posture hold";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("tasks[2].hold"), std::string::npos) << e.what();
  }
}

// 2,000 ticks in and out of the hold (the pad's velocity alternating across the velocity band, the
// error across the release) without allocating.
TEST(RestHold, StepNeverAllocates) {
  Controller held = panda(hold_node(1e-3, 5e-3), hold_node(0.02, 0.05), "alloc");
  Controller::Targets t = held.make_targets();
  const State s0 = test::panda_at_rest(held);
  held.hold(s0, t);
  const State slow = with_pad_velocity(held, s0, {1e-3, 0.0, 0.0}, Eigen::Vector3d::Zero());
  const State fast = with_pad_velocity(held, s0, {8e-3, 0.0, 0.0}, Eigen::Vector3d::Zero());
  const Eigen::Vector3d p0 = t[0].position;
  Command cmd = held.make_command();
  int ok = 0;
  std::size_t allocs = 0;
  {
    test::AllocationScope scope;
    for (int k = 0; k < 2000; ++k) {
      t[0].position.x() = p0.x() + ((k / 7) % 2 ? 3e-3 : 3e-4);
      ok += held.step(k % 3 ? slow : fast, t, cmd) == StepStatus::kOk ? 1 : 0;
    }
    allocs = scope.count();
  }
  EXPECT_EQ(allocs, 0u);
  EXPECT_EQ(ok, 2000);
}

}  // namespace
