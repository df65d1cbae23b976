// Franka sanding in closed loop (in-process lockstep): the shipped scenario within every bound,
// bit-identical across two runs, the pad's path as scripted, and a variation (another force
// target, a lower table, a higher friction) within the same bounds; Panda free-space tracking.
#include <algorithm>

#include "scenario_test_util.hpp"

namespace {

using ciid::test::run_scenario;

TEST(ScenarioSanding, WithinBoundsDeterministicAndOnThePath) {
  const auto a = run_scenario("franka_sanding", {}, "sand_a");
  ciid::test::expect_within_bounds(a.summary);
  // The script's L path: x by speed·(0.3/2 + 1.6 + 0.6/2), y by speed·(0.6/2 + 1.2 + 0.3/2) from the
  // start, at 5 cm/s (velocity ramps of the smooth profile cover half their duration).
  const auto& fx = a.trace.col("frame_x");
  const auto& fy = a.trace.col("frame_y");
  const auto& fz = a.trace.col("frame_z");
  EXPECT_NEAR(fx.back() - fx.front(), 0.05 * (0.15 + 1.6 + 0.3), 1e-3);
  EXPECT_NEAR(fy.back() - fy.front(), 0.05 * (0.3 + 1.2 + 0.15), 1e-3);
  EXPECT_NEAR(fz.back(), 0.30, 1e-3);  // on the table top
  // At rest the simulator's normal force is the target (20 N) to 1%.
  EXPECT_NEAR(a.trace.col("sim_fn").back(), 20.0, 0.2);
  // phase_duration: the ticks from the touch phase's first to the engage phase's first. Today the
  // touch ends on its 2 s timeout (the predicted force stays at 0: configs/scenarios/franka_sanding.yaml).
  const auto& ph = a.trace.col("phase");
  const auto first = [&](double p) { return std::find(ph.begin(), ph.end(), p) - ph.begin(); };
  const double touch_s = static_cast<double>(first(3) - first(2)) * 1e-3;
  EXPECT_NEAR(a.summary["metrics"]["touch_duration"]["value"].get<double>(), touch_s, 1e-12);
  EXPECT_NEAR(touch_s, 2.0, 1e-9);
  const auto b = run_scenario("franka_sanding", {}, "sand_b");
  ciid::test::expect_same_trace(a.trace, b.trace);
}

TEST(ScenarioSanding, AnotherForceTargetWithinBounds) {
  const auto r = run_scenario("franka_sanding", {"force=30"}, "sand_force");
  ciid::test::expect_within_bounds(r.summary);
  EXPECT_NEAR(r.trace.col("sim_fn").back(), 30.0, 0.3);
}

TEST(ScenarioSanding, LowerTableWithinBounds) {
  const auto r = run_scenario("franka_sanding", {"table_height=0.25"}, "sand_table");
  ciid::test::expect_within_bounds(r.summary);
  EXPECT_NEAR(r.trace.col("frame_z").back(), 0.25, 1e-3);
}

TEST(ScenarioSanding, HigherFrictionWithinBounds) {
  const auto r = run_scenario("franka_sanding", {"mu=0.6"}, "sand_mu");
  ciid::test::expect_within_bounds(r.summary);
  // Sliding at 5 cm/s the simulator's friction is on the cone: |f_T| = mu f_N (1%).
  const auto& ph = r.trace.col("phase");
  const auto& fn = r.trace.col("sim_fn");
  const auto& ft = r.trace.col("sim_ft");
  int checked = 0;
  for (std::size_t k = 0; k < ph.size(); ++k)
    if (ph[k] == 6 && k % 50 == 0) {  // slide_x
      EXPECT_NEAR(ft[k], 0.6 * fn[k], 0.01 * fn[k]) << k;
      ++checked;
    }
  EXPECT_GT(checked, 20);
}

TEST(ScenarioFreeSpace, PandaTracksTheSquareWithoutContact) {
  const auto r = run_scenario("panda_free_space", {}, "free");
  ciid::test::expect_within_bounds(r.summary);
  // The square closes: back at the start.
  const auto& fx = r.trace.col("frame_x");
  const auto& fz = r.trace.col("frame_z");
  EXPECT_NEAR(fx.back(), fx.front(), 1e-4);
  EXPECT_NEAR(fz.back(), fz.front(), 1e-4);
}

}  // namespace
