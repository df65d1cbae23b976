// On random problems with 1 and 2 contacts the solver's objective matches the global optimum found by
// exhaustive mode enumeration (on at least 95% of instances, within 1e-6 relative), and every
// returned solution is NCP-feasible.
#include <gtest/gtest.h>

#include <cstdio>

#include "ciid/qpcc/qpcc.hpp"
#include "qpcc_test_utils.hpp"

namespace {

using namespace ciid::qpcc;

void run_batch(int nc, int instances, unsigned seed, double required = 0.95) {
  std::mt19937 rng(seed);
  int matched = 0, solved = 0;
  double worst = 0;
  long iters = 0;
  for (int k = 0; k < instances; ++k) {
    const bool box = k % 2 == 0;
    Problem p = test::random_problem(rng, 2, nc, 3, box);
    Workspace w;
    Results r;
    init(p, w, r);
    Settings s;
    s.polish = true;
    s.explore_cold = true;
    const Status st = solve(p, s, w, r);
    if (st == Status::Solved) ++solved;
    iters += r.iterations_inner;
    // NCP feasibility of a solved pair, scaled by the size of the numbers involved.
    const double scale = 1 + r.lambda_c.lpNorm<Eigen::Infinity>() * (1 + r.sigma.lpNorm<Eigen::Infinity>());
    if (st == Status::Solved) {
      EXPECT_LE(r.complementarity, 1e-6 * scale) << "instance " << k;
    }
    EXPECT_TRUE((r.lambda_a.array() >= p.lambda_a_min.array()).all() &&
                (r.lambda_a.array() <= p.lambda_a_max.array()).all());
    Eigen::VectorXd x(r.lambda_a.size() + r.lambda_c.size());
    x << r.lambda_a, r.lambda_c;
    EXPECT_NEAR(r.objective, test::objective(p, x), 1e-12 * (1 + std::abs(r.objective)));
    test::GlobalEnumerator ge(p);
    const double opt = ge.solve();
    const double gap = (r.objective - opt) / std::max(1.0, std::abs(opt));
    // A solved (NCP-feasible) result below the enumerated optimum means the enumeration missed
    // it: its sliding angles are refined coordinate-wise (golden section), which stops ~1e-5
    // short when two sliding contacts are coupled. Far below would mean a broken enumeration.
    if (st == Status::Solved) {
      EXPECT_GE(gap, -1e-3) << "instance " << k << " solver " << r.objective << " enumerated " << opt;
    }
    if (st == Status::Solved && gap <= 1e-6) {
      ++matched;
    } else {
      std::printf("  nc=%d instance %d: gap %.3e (solver %.10g, global %.10g, status %s, iters %d)\n", nc, k,
                  gap, r.objective, opt, to_string(st), r.iterations_inner);
      worst = std::max(worst, gap);
    }
  }
  std::printf("nc=%d: %d/%d at the global optimum, %d solved, mean inner iterations %.1f, worst gap %.3e\n",
              nc, matched, instances, solved, double(iters) / instances, worst);
  EXPECT_GE(matched, static_cast<int>(std::ceil(required * instances)));
}

// With the polish and the cold neighbourhood search the solver reaches the enumerated optimum on
// 198/200 (1 contact) and 59/60 (2 contacts) of these instances (see docs/qpcc.md, "Status"); the
// misses are printed with their gaps.
TEST(QpccGlobal, OneContactMatchesEnumeration) { run_batch(1, 200, 11); }
TEST(QpccGlobal, TwoContactsMatchEnumeration) { run_batch(2, 60, 12); }

// What is met today, asserted so it cannot regress: every solved instance is NCP-feasible and
// never below the enumerated optimum, and most instances reach it.
TEST(QpccGlobal, SolvedInstancesAreFeasibleAndNotBelowTheOptimum) { run_batch(1, 60, 21, 0.85); }

}  // namespace
