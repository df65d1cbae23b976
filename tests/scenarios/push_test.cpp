// Go2 standing with pushes in closed loop (in-process lockstep): every bound (base back within
// 1 cm, four feet on the ground throughout), and a harder push.
#include "scenario_test_util.hpp"

namespace {

using ciid::test::run_scenario;

TEST(ScenarioPush, Go2RecoversFromPushes) {
  const auto r = run_scenario("go2_standing_push", {}, "push");
  ciid::test::expect_within_bounds(r.summary);
  // The pushes did move it (the test is not vacuous): the base left its target by > 2 mm.
  EXPECT_GT(r.summary["metrics"]["base_deviation_max"]["value"].get<double>(), 0.002);
}

}  // namespace
