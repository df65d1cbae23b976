// Scenario files: parameter substitution and ${expressions}, --set overrides (parameters and
// dotted keys), the generated controller config and scene, and errors naming the key.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <tuple>
#include <utility>

#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/scenario/scenario.hpp"
#include "test_paths.hpp"

namespace {

using namespace ciid;

std::filesystem::path tmp(const std::string& tag) {
  return std::filesystem::temp_directory_path() / ("ciid_scenario_load_" + tag);
}

TEST(ScenarioLoad, Expressions) {
  YAML::Node p = YAML::Load("{a: 2.0, b: 0.5}");
  EXPECT_DOUBLE_EQ(scenario::evaluate("a + b * 4", p, "f", "k"), 4.0);
  EXPECT_DOUBLE_EQ(scenario::evaluate("-(a - b) / 3", p, "f", "k"), -0.5);
  EXPECT_DOUBLE_EQ(scenario::evaluate("pi", p, "f", "k"), M_PI);
  EXPECT_THROW(scenario::evaluate("a +", p, "f", "k"), ConfigError);
  EXPECT_THROW(scenario::evaluate("c", p, "f", "k"), ConfigError);
  EXPECT_THROW(scenario::evaluate("a / 0", p, "f", "k"), ConfigError);
}

TEST(ScenarioLoad, ParametersReachTheControllerAndTheScene) {
  const auto dir = tmp("params");
  const scenario::Scenario sc = scenario::load_scenario(test::config_path("scenarios/franka_sanding.yaml"),
                                                        {"table_height=0.25", "mu=0.7"}, dir);
  // The table box: top at the parameter, friction in both generated files.
  for (const auto& f : {sc.controller_file, sc.scene_file}) {
    const YAML::Node n = YAML::LoadFile(f.string());
    const YAML::Node table = n["environment"]["objects"][1];
    EXPECT_DOUBLE_EQ(table["position"][2].as<double>(), 0.125) << f;
    EXPECT_DOUBLE_EQ(table["size"][2].as<double>(), 0.25) << f;
    EXPECT_DOUBLE_EQ(table["mu"].as<double>(), 0.7) << f;
  }
  // The initial state: the pad 2 cm above the table by IK.
  scenario::Harness h(sc);
  h.tick();
  EXPECT_NEAR(h.trace().col("frame_z")[0], 0.27, 1e-6);
  EXPECT_EQ(sc.phases.size(), 11u);
  std::filesystem::remove_all(dir);
}

// A ramp as long as its phase reaches its value when the phase ends: the sanding's velocity is
// exactly the speed through slide_x (ramped up over accelerate) and exactly zero through rest
// (ramped down over stop), and the resting target stays where it is. Before, the last update of a
// phase saw its ramp one tick short (smooth profile: 1 - 3.7e-7), and the rest phase kept a
// velocity of ~1e-8 m/s, so a task's rest hold never saw its target at rest.
TEST(ScenarioLoad, RampsEndOnTheirValueAtThePhaseEnd) {
  const auto dir = tmp("ramps");
  const scenario::Scenario sc =
      scenario::load_scenario(test::config_path("scenarios/franka_sanding.yaml"), {}, dir);
  control::Controller c = control::Controller::from_yaml(sc.controller_file.string());
  scenario::TargetScript script(sc, c);
  const int xy = c.task_index("pad_xy");
  ASSERT_GE(xy, 0);
  const control::State s = c.make_state();
  const double dt = c.settings().dt;
  int slide_ticks = 0, rest_ticks = 0;
  Eigen::Vector3d rest_position = Eigen::Vector3d::Constant(std::nan(""));
  for (long k = 0; k < 8000; ++k) {
    script.update(k, static_cast<double>(k) * dt, s);
    script.observe(k, true, 100.0);  // ends the touch phase at its minimum duration
    const control::TaskTarget& x = script.targets()[static_cast<std::size_t>(xy)];
    const std::string& phase = sc.phases[static_cast<std::size_t>(script.phase())].name;
    if (phase == "slide_x") {
      ++slide_ticks;
      EXPECT_EQ(x.velocity[0], 0.05) << "tick " << k;
      EXPECT_EQ(x.acceleration.head<3>().norm(), 0.0) << "tick " << k;
    }
    if (phase == "rest") {
      if (rest_ticks++ == 0) rest_position = x.position;
      EXPECT_EQ(x.velocity.norm(), 0.0) << "tick " << k;
      EXPECT_EQ(x.acceleration.norm(), 0.0) << "tick " << k;
      EXPECT_EQ((x.position - rest_position).norm(), 0.0) << "tick " << k;
    }
  }
  EXPECT_EQ(slide_ticks, 1600);
  EXPECT_GT(rest_ticks, 1000);
  std::filesystem::remove_all(dir);
}

// `until: lift_off` ends a phase once the predicted normal force has stayed below the threshold
// for 5 ticks (after the phase's `duration`), or at its timeout. A phase its event ends ends on
// its ramps' final values: the next phase's move starts from the top of the push, whenever the
// feet left.
TEST(ScenarioLoad, LiftOffEndsAPhaseOnItsRampsFinalValues) {
  const auto dir = tmp("lift_off");
  const std::string script =
      "script=[{name: push, duration: 0.05, until: lift_off, threshold: 1.0, timeout: 0.2,"
      " tasks: {base: {move: [0.0, 0.0, 0.15], ramp: 0.2}}},"
      " {name: flight, duration: 1.0, tasks: {base: {move: [0.0, 0.0, -0.1], ramp: 0.0}}}]";
  const scenario::Scenario sc =
      scenario::load_scenario(test::config_path("scenarios/go2_jumping.yaml"), {script}, dir);
  ASSERT_EQ(sc.phases.size(), 2u);
  EXPECT_EQ(sc.phases[0].until, scenario::Until::kLiftOff);
  control::Controller c = control::Controller::from_yaml(sc.controller_file.string());
  const int base = c.task_index("base");
  ASSERT_GE(base, 0);
  const control::State s = c.make_state();
  const double dt = c.settings().dt;
  // lift_off_tick: the first tick the controller predicts less than 1 N (-1: never).
  auto run = [&](long lift_off_tick, bool ok) {
    scenario::TargetScript script_run(sc, c);
    long flight_start = -1;
    double z0 = 0.0, z_push_end = 0.0, z_flight = 0.0;
    for (long k = 0; k < 400 && flight_start < 0; ++k) {
      script_run.update(k, static_cast<double>(k) * dt, s);
      const double z = script_run.targets()[static_cast<std::size_t>(base)].position.z();
      if (k == 0) z0 = z;
      if (script_run.phase() == 1) {
        flight_start = k;
        z_flight = z;
      } else {
        z_push_end = z;
      }
      script_run.observe(k, ok, lift_off_tick >= 0 && k >= lift_off_tick ? 0.2 : 150.0);
    }
    return std::tuple{flight_start, z0, z_push_end, z_flight};
  };
  // Lift-off at tick 80 (0.08 s into the push): the streak of 5 ticks ends the push at tick 85.
  {
    const auto [start, z0, z_end, z_flight] = run(80, true);
    EXPECT_EQ(start, 85);
    EXPECT_LT(z_end - z0, 0.15 - 0.01) << "the push's ramp was not done when the feet left";
    EXPECT_NEAR(z_flight, z0 + 0.15 - 0.1, 1e-12) << "the flight's move starts from the top of the push";
  }
  // A lift-off before the phase's duration (0.05 s) ends it at its duration.
  EXPECT_EQ(std::get<0>(run(10, true)), 50);
  // No lift-off: the timeout (0.2 s). Failed steps never count toward the event.
  for (const auto& [tick, ok] : {std::pair{-1L, true}, std::pair{80L, false}}) {
    const auto [start, z0, z_end, z_flight] = run(tick, ok);
    EXPECT_EQ(start, 200);
    EXPECT_NEAR(z_flight, z0 + 0.15 - 0.1, 1e-12);
  }
  std::filesystem::remove_all(dir);
}

TEST(ScenarioLoad, OverridesAndErrorsNameTheKey) {
  const auto file = test::config_path("scenarios/go2_jumping.yaml");
  const auto dir = tmp("errors");
  const scenario::Scenario sc =
      scenario::load_scenario(file, {"duration=0.5", "metrics.apex_error.max=0.5"}, dir);
  EXPECT_DOUBLE_EQ(sc.duration, 0.5);
  auto key_of = [&](const std::vector<std::string>& sets) -> std::string {
    try {
      scenario::load_scenario(file, sets, dir);
    } catch (const ConfigError& e) {
      return e.key();
    }
    return "<none>";
  };
  EXPECT_EQ(key_of({"no_such_param=1"}), "no_such_param");
  EXPECT_EQ(key_of({"metrics.apex_error.maxx=1"}), "metrics.apex_error.maxx");
  EXPECT_EQ(key_of({"script=[{name: x, tasks: {nope: {weight: 1}}, duration: 1}]"}), "script[0].tasks.nope");
  EXPECT_EQ(key_of({"script=[{name: x}]"}), "script[0].duration");
  EXPECT_EQ(key_of({"script=[{name: x, duration: 1, until: landing}]"}), "script[0].until");
  EXPECT_EQ(key_of({"jump_height=fast"}), "parameters.jump_height");  // read by an expression
  std::filesystem::remove_all(dir);
}

TEST(ScenarioLoad, TraceRoundTripsThroughCsv) {
  scenario::Trace t;
  const int a = t.add_column("a"), b = t.add_column("b");
  for (int r = 0; r < 3; ++r) {
    t.set(a, r * 0.1);
    t.set(b, -1.0 / (r + 3));
    t.commit();
  }
  const auto path = std::filesystem::temp_directory_path() / "ciid_trace_roundtrip.csv";
  t.write_csv(path);
  const scenario::Trace u = scenario::Trace::read_csv(path);
  ASSERT_EQ(u.rows(), 3u);
  for (int r = 0; r < 3; ++r) EXPECT_NEAR(u.col("b")[static_cast<std::size_t>(r)], -1.0 / (r + 3), 1e-10);
  std::filesystem::remove(path);
}

}  // namespace
