// The contact-velocity task (TaskType::kContactVelocity, YAML `type: contact_velocity`): rows
// W½ (J_c v⁺ − (0, 0, −kp·max(gap, 0))) for each present contact of its links, in the contact's
// basis. Checked on a Go2 hovering a few mm above the ground (all four feet contact candidates,
// none loaded): with a dominant normal weight each listed foot comes down at exactly kp·gap, the
// unlisted ones fall with the base; with a dominant tangential weight the listed feet stop
// sliding while the base moves on; configuration errors name the key; no allocation.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "controller_yaml.hpp"
#include "go2_standing.hpp"
#include "own_plant.hpp"
#include "test_paths.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

// go2_standing.yaml plus a contact_velocity task on `links`.
Controller go2_with_task(const std::vector<std::string>& links, const std::vector<double>& weight, double kp,
                         const std::string& tag, double gap_stabilization = 1.0) {
  YAML::Node c = test::shipped_controller_yaml("go2_standing.yaml");
  c["contact"]["gap_stabilization"] = gap_stabilization;
  YAML::Node t;
  t["name"] = "stance";
  t["type"] = "contact_velocity";
  for (const std::string& l : links) t["links"].push_back(l);
  for (const double w : weight) t["weight"].push_back(w);
  t["kp"] = kp;
  c["tasks"].push_back(t);
  return Controller::from_yaml(test::write_temp_yaml(c, "contact_velocity_" + tag));
}

// The Go2 at its posture target, level, feet `gap` above z = 0, base moving at (vx, 0, 0).
State go2_hovering(Controller& c, const Controller::Targets& t, double gap, double vx) {
  State s = c.make_state();
  s.q.tail(c.na()) = t[static_cast<std::size_t>(c.task_index("posture"))].joints_q;
  s.q[2] = test::go2_standing_height(c.model(), s.q.tail(c.na())) + gap;
  s.v[0] = vx;
  return s;
}

int frame_of(const Controller& c, const std::string& link) { return dynamics::find_frame(c.model(), link); }

// Normal: kp = 40 /s at a 3 mm gap asks for −120 mm/s, three times what the standing controller
// alone gives a hovering foot in one tick (measured −25 to −38 mm/s), so the listed foot's v⁺ says
// the task acted.
TEST(ContactVelocityTask, ListedFeetComeDownAtKpTimesTheirGap) {
  const double gap = 3e-3, kp = 40.0;
  Controller c = go2_with_task({"FL_foot", "RR_foot"}, {0.0, 0.0, 1e6}, kp, "normal");
  Controller::Targets t = c.make_targets();
  const State s = go2_hovering(c, t, gap, 0.0);
  c.hold(s, t);
  Command cmd = c.make_command();
  ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk);
  ASSERT_EQ(cmd.num_contacts, 4) << "every foot within the 1 cm margin";
  const Eigen::MatrixXd& J = c.contacts().jacobian();
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(c.contacts()[i].gap, gap, 1e-9);
    EXPECT_EQ(cmd.lambda_c[3 * i + 2], 0.0) << "no foot can be loaded 3 mm up";
    const double vn = J.row(3 * i + 2).dot(cmd.v_next);
    const int f = c.contacts()[i].frame;
    if (f == frame_of(c, "FL_foot") || f == frame_of(c, "RR_foot")) {
      // The task's weight is 1e4 times the base's: its rows are met to ~1e-4 relative.
      EXPECT_NEAR(vn, -kp * gap, 1e-3 * kp * gap) << "listed foot " << i;
    } else {
      EXPECT_GT(vn, -0.5 * kp * gap) << "unlisted foot " << i << " is not driven down";
      EXPECT_LT(vn, 0.0) << "it falls with the base";
    }
  }
  // Weight scale 0 switches the task off: the listed feet fall with the base as the others do.
  t[static_cast<std::size_t>(c.task_index("stance"))].weight_scale = 0.0;
  c.reset_warm_start();
  ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk);
  for (int i = 0; i < 4; ++i) EXPECT_GT(J.row(3 * i + 2).dot(cmd.v_next), -0.5 * kp * gap) << "foot " << i;
}

// Tangential: with the base moving at 5 cm/s and every foot hovering, the feet move with it unless
// the task holds them; with a dominant tangential weight each foot's tangential v⁺ is ~0 (the legs
// swing back under the moving base).
TEST(ContactVelocityTask, TangentialWeightStopsTheFeetSliding) {
  const double vx = 0.05;
  for (const bool on : {false, true}) {
    Controller c =
        go2_with_task({"FL_foot", "FR_foot", "RL_foot", "RR_foot"}, {on ? 1e6 : 0.0, on ? 1e6 : 0.0, 0.0},
                      0.0, on ? "tangential_on" : "tangential_off");
    Controller::Targets t = c.make_targets();
    const State s = go2_hovering(c, t, 2e-3, vx);
    c.hold(s, t);
    Command cmd = c.make_command();
    ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk);
    ASSERT_EQ(cmd.num_contacts, 4);
    const Eigen::MatrixXd& J = c.contacts().jacobian();
    for (int i = 0; i < 4; ++i) {
      const double vt = std::hypot(J.row(3 * i).dot(cmd.v_next), J.row(3 * i + 1).dot(cmd.v_next));
      if (on)
        EXPECT_LT(vt, 1e-3 * vx) << "foot " << i;
      else
        EXPECT_GT(vt, 0.5 * vx) << "foot " << i << " moves with the base";
    }
  }
}

TEST(ContactVelocityTask, ConfigErrorsNameTheKey) {
  struct Bad {
    std::vector<std::string> links;
    std::vector<double> weight;
    double kp;
    std::string key;
  };
  for (const Bad& b :
       {Bad{{"base"}, {1, 1, 1}, 1.0, "links[0]"},  // a link that is no contact link
        Bad{{"FL_foot"}, {1, 1, 1}, -1.0, "kp"}, Bad{{"FL_foot"}, {1, 1}, 1.0, "weight"},
        Bad{{"FL_foot"}, {1, -1, 1}, 1.0, "weight"}, Bad{{"no_such_link"}, {1, 1, 1}, 1.0, "links[0]"}}) {
    try {
      (void)go2_with_task(b.links, b.weight, b.kp, "bad");
      ADD_FAILURE() << "no error for " << b.key;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("tasks[2]." + b.key), std::string::npos) << e.what();
    }
  }
  // Keys of other task types are refused.
  YAML::Node c = test::shipped_controller_yaml("go2_standing.yaml");
  YAML::Node t;
  t["name"] = "stance";
  t["type"] = "contact_velocity";
  t["links"].push_back("FL_foot");
  t["target"]["position"] = std::vector<double>{0, 0, 0};
  c["tasks"].push_back(t);
  try {
    (void)Controller::from_yaml(test::write_temp_yaml(c, "contact_velocity_key"));
    ADD_FAILURE() << "no error for target";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("tasks[2].target"), std::string::npos) << e.what();
  }
}

// Closed over the controller's own prediction from 1 mm up, as the gap-stabilization test's loop
// (β 0.1), with the jump's setting (normal weight 3, kp 10): the task's rows are built every tick
// without allocating, and every command is finite. Not asserted: that loop then keeps the landing.
// Measured (session 8): with normal weight 0 or 0.1 the feet land and stay (gaps < 1e-5 m after
// 500 ticks), with 1 they end up to 1 cm up, with 3 no foot is left within the margin, with 10 it
// diverges (open, docs/controller.md; the jump runs the simulator as the plant, where 1-5 work).
TEST(ContactVelocityTask, StepNeverAllocates) {
  Controller c =
      go2_with_task({"FL_foot", "FR_foot", "RL_foot", "RR_foot"}, {0.0, 0.0, 3.0}, 10.0, "alloc", 0.1);
  Controller::Targets t = c.make_targets();
  State x = go2_hovering(c, t, 1e-3, 0.0);
  c.hold(x, t);
  int finite = 0;
  EXPECT_EQ(test::run_as_own_plant(c, t, x, 500,
                                   [&](const Command& cmd) { finite += cmd.tau.allFinite() ? 1 : 0; }),
            0u);
  EXPECT_EQ(finite, 500);
  double g = 0.0;
  for (int i = 0; i < c.contacts().size(); ++i) g = std::max(g, std::abs(c.contacts()[i].gap));
  std::printf("contacts %d, largest |gap| after 500 ticks %.3g m\n", c.contacts().size(), g);
}

}  // namespace
