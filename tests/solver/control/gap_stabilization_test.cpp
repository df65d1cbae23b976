// The contact row's gap stabilization (ControllerSettings::gap_stabilization, YAML
// contact.gap_stabilization): a loaded contact's normal velocity is exactly −β·gap/Δt (the
// complementarity of the QPCC row σ_N = J_n v⁺ + β·gap/Δt), for gaps and penetrations, with the
// paper's β = 1 when the key is absent; configuration errors name the key; no allocation.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <optional>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "controller_yaml.hpp"
#include "go2_standing.hpp"
#include "own_plant.hpp"
#include "test_paths.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

// go2_standing.yaml with contact.gap_stabilization set (absent when beta is empty), written to a
// temporary file with absolute paths.
Controller go2(std::optional<YAML::Node> beta, const std::string& tag) {
  YAML::Node c = test::shipped_controller_yaml("go2_standing.yaml");
  if (beta) c["contact"]["gap_stabilization"] = *beta;
  return Controller::from_yaml(test::write_temp_yaml(c, "gap_stab_" + tag));
}

// The Go2 at its posture target, level, feet `gap` above z = 0 (negative: into the ground), at rest.
State go2_at_gap(Controller& c, const Controller::Targets& t, double gap) {
  State s = c.make_state();
  s.q.tail(c.na()) = t[static_cast<std::size_t>(c.task_index("posture"))].joints_q;
  s.q[2] = test::go2_standing_height(c.model(), s.q.tail(c.na())) + gap;
  return s;
}

// Each loaded foot moves along its normal by exactly β of its gap in the tick: J_n v⁺ = −β·gap/Δt.
// 2 µm is well inside what the stance can close (free fall alone is 9.8 mm/s a tick), so all four
// feet stay loaded with either sign.
TEST(GapStabilization, LoadedContactsCloseBetaOfTheirGapPerTick) {
  struct Case {
    std::optional<YAML::Node> key;
    double beta;
  };
  for (const Case& k : {Case{std::nullopt, 1.0}, Case{YAML::Node(1.0), 1.0}, Case{YAML::Node(0.25), 0.25},
                        Case{YAML::Node(0.01), 0.01}}) {
    Controller c = go2(k.key, "beta" + std::to_string(k.beta));
    EXPECT_EQ(c.settings().gap_stabilization, k.beta);
    for (const double gap : {2e-6, -2e-6}) {
      Controller::Targets t = c.make_targets();
      const State s = go2_at_gap(c, t, gap);
      c.hold(s, t);
      c.reset_warm_start();
      Command cmd = c.make_command();
      ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk) << k.beta << " " << gap;
      ASSERT_EQ(cmd.num_contacts, 4);
      const double dt = c.settings().dt;
      const Eigen::MatrixXd& J = c.contacts().jacobian();
      for (int i = 0; i < 4; ++i) {
        ASSERT_GT(cmd.lambda_c[3 * i + 2], 0.0) << "foot " << i << " loaded";
        EXPECT_NEAR(c.contacts()[i].gap, gap, 1e-9) << "foot " << i;
        const double vn = J.row(3 * i + 2).dot(cmd.v_next);
        // Scale: β·gap/Δt is 2e-3 (β = 1) to 2e-5 m/s (β = 0.01); the polished optimum meets its
        // rows to ~1e-12.
        EXPECT_NEAR(vn, -k.beta * c.contacts()[i].gap / dt, 1e-9)
            << "beta " << k.beta << " gap " << gap << " foot " << i;
      }
    }
  }
}

TEST(GapStabilization, ConfigErrorsNameTheKey) {
  for (const YAML::Node& bad : {YAML::Node(0.0), YAML::Node(1.5), YAML::Node(-0.5), YAML::Node("soft")}) {
    try {
      go2(bad, "bad");
      ADD_FAILURE() << "no error for " << YAML::Dump(bad);
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("contact.gap_stabilization"), std::string::npos) << e.what();
    }
  }
}

// The gap observer: after a tick at gap 0 with the feet loaded (so the predicted gap is 0 + Δt·J_n v⁺
// = 0), a reading with the base δ higher gives each foot a measured gap δ and the row uses
// clamp(0, δ − c, δ + c), c = Σ_j |J_n,j|·step_j over the leg joints: inside the band the loaded
// feet do not move along their normal; beyond it they close δ − c.
TEST(GapStabilization, ObserverKeepsThePredictedGapWithinTheQuantizationBand) {
  // Small enough that closing 3 bands in a tick (≈ 5 mm/s) is slower than free fall (9.8 mm/s a tick):
  // the feet stay loaded.
  const double step = 1e-5;
  for (const double band_fraction : {0.5, 3.0}) {
    YAML::Node cfgy = test::shipped_controller_yaml("go2_standing.yaml");
    cfgy["contact"]["gap_observer"] = true;
    cfgy["measured_state"]["joint_position_step"] = step;
    Controller c = Controller::from_yaml(test::write_temp_yaml(cfgy, "gap_observer"));
    Controller::Targets t = c.make_targets();
    const State s0 = go2_at_gap(c, t, 0.0);
    c.hold(s0, t);
    Command cmd = c.make_command();
    ASSERT_EQ(c.step(s0, t, cmd), StepStatus::kOk);
    ASSERT_EQ(cmd.num_contacts, 4);
    const Eigen::MatrixXd& J = c.contacts().jacobian();
    double cmin = 1e9, cmax = 0.0;
    for (int i = 0; i < 4; ++i) {
      ASSERT_GT(cmd.lambda_c[3 * i + 2], 0.0);
      const double ci = step * J.row(3 * i + 2).tail(c.na()).cwiseAbs().sum();
      cmin = std::min(cmin, ci);
      cmax = std::max(cmax, ci);
    }
    ASSERT_GT(cmin, 1e-6) << "the legs' joints move the feet along the normal";
    const double delta = band_fraction < 1.0 ? band_fraction * cmin : band_fraction * cmax;
    const State s1 = go2_at_gap(c, t, delta);
    ASSERT_EQ(c.step(s1, t, cmd), StepStatus::kOk);
    ASSERT_EQ(cmd.num_contacts, 4);
    const double dt = c.settings().dt;
    for (int i = 0; i < 4; ++i) {
      ASSERT_GT(cmd.lambda_c[3 * i + 2], 0.0) << "foot " << i;
      EXPECT_NEAR(c.contacts()[i].gap, delta, 1e-9) << "the measured gap";
      const double ci = step * J.row(3 * i + 2).tail(c.na()).cwiseAbs().sum();
      const double expected_gap = std::clamp(0.0, delta - ci, delta + ci);
      EXPECT_NEAR(J.row(3 * i + 2).dot(cmd.v_next), -expected_gap / dt, 1e-9)
          << "band fraction " << band_fraction << " foot " << i;
      if (band_fraction > 1.0) {
        EXPECT_GT(expected_gap, 0.5 * delta);
      }
    }
  }
  // The band needs the readings' resolution.
  try {
    go2(YAML::Node(1.0), "noobs");  // gap_stabilization only: fine
  } catch (const ConfigError& e) {
    ADD_FAILURE() << e.what();
  }
  YAML::Node cfgy = test::shipped_controller_yaml("go2_standing.yaml");
  cfgy["contact"]["gap_observer"] = true;
  const std::string out = test::write_temp_yaml(cfgy, "gap_observer_bad");
  try {
    (void)Controller::from_yaml(out);
    ADD_FAILURE() << "no error without measured_state.joint_position_step";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("contact.gap_observer"), std::string::npos) << e.what();
  }
}

// β < 1 through a closed loop (the plant the controller's own prediction, the feet 1 mm up at the
// start): the contacts are made and kept and step() does not allocate.
TEST(GapStabilization, StepNeverAllocates) {
  Controller c = go2(YAML::Node(0.1), "alloc");
  Controller::Targets t = c.make_targets();
  State x = go2_at_gap(c, t, 1e-3);
  c.hold(x, t);
  int ok = 0, in_contact = 0;
  EXPECT_EQ(test::run_as_own_plant(c, t, x, 500,
                                   [&](const Command& cmd) {
                                     ok += cmd.ok();
                                     in_contact += cmd.num_contacts == 4;
                                   }),
            0u);
  EXPECT_GT(ok, 490);
  EXPECT_GT(in_contact, 490);
  // The closed loop closed the 1 mm: each tick takes β of what is left (0.9^500 ≈ 1e-23).
  EXPECT_LT(std::abs(c.contacts()[0].gap), 1e-6);
}

}  // namespace
