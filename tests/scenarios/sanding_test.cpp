// Franka sanding in closed loop (in-process lockstep): the shipped scenario within every bound,
// bit-identical across two runs, the pad's path as scripted, and a variation (another force
// target) within the same bounds.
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
  const auto b = run_scenario("franka_sanding", {}, "sand_b");
  ciid::test::expect_same_trace(a.trace, b.trace);
}

TEST(ScenarioSanding, AnotherForceTargetWithinBounds) {
  const auto r = run_scenario("franka_sanding", {"force=15"}, "sand_force");
  ciid::test::expect_within_bounds(r.summary);
  EXPECT_NEAR(r.trace.col("sim_fn").back(), 15.0, 0.15);
}

}  // namespace
