// Go2 jumping in closed loop (in-process lockstep): the shipped scenario within every bound (the
// controller breaks all four contacts itself, flies, lands, stands on four feet), bit-identical
// across two runs, and a lower jump within the same bounds.
#include "scenario_test_util.hpp"

namespace {

using ciid::test::run_scenario;

TEST(ScenarioJumping, WithinBoundsAndDeterministic) {
  const auto a = run_scenario("go2_jumping", {}, "jump_a");
  ciid::test::expect_within_bounds(a.summary);
  // Ballistic flight: with no foot force the centre of mass falls freely at g, over 50 ms around the
  // apex (1%: the semi-implicit step conserves momentum in the configuration it starts from, and
  // J_com changes with q as the legs swing, about 0.2% per tick here).
  const auto& fn = a.trace.col("sim_fn");
  const auto& vz = a.trace.col("com_vz");
  const auto& z = a.trace.col("com_z");
  std::size_t apex = 0;
  for (std::size_t r = 0; r < z.size(); ++r)
    if (z[r] > z[apex]) apex = r;
  ASSERT_GT(apex, 25u);
  ASSERT_LT(apex + 25, z.size());
  for (std::size_t r = apex - 25; r < apex + 25; ++r) {
    ASSERT_LE(fn[r], 1e-3) << "foot force near the apex, tick " << r;
    EXPECT_NEAR(vz[r + 1] - vz[r], -9.81e-3, 5e-5) << r;
  }
  EXPECT_NEAR((vz[apex + 25] - vz[apex - 25]) / 0.05, -9.81, 0.1);
  const auto b = run_scenario("go2_jumping", {}, "jump_b");
  ciid::test::expect_same_trace(a.trace, b.trace);
}

TEST(ScenarioJumping, LowerJumpWithinBounds) {
  const auto r = run_scenario("go2_jumping", {"jump_height=0.07"}, "jump_low");
  ciid::test::expect_within_bounds(r.summary);
  EXPECT_LT(r.summary["metrics"]["apex_error"]["value"].get<double>(), 0.03);
}

}  // namespace
