// Settings::time_limit_us: where a solve stops, what it returns, and that the next warm solve goes
// on from it. The limit used is 1 ns, already past at the first check of every loop, so each solve
// makes exactly one inner iteration and no polish: the tests do not depend on the machine's speed.
#include <gtest/gtest.h>

#include <random>

#include "alloc_counter.hpp"
#include "ciid/qpcc/projection.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "qpcc_test_utils.hpp"

namespace {

using namespace ciid::qpcc;
using Eigen::Index;

constexpr double kPastAtOnce = 1e-3;  // µs

// The returned copies are exactly in the box and the cones, and σ is recomputed from them.
void expect_safe_result(const Problem& p, const Results& r) {
  ASSERT_TRUE(r.lambda_a.allFinite() && r.lambda_c.allFinite() && r.sigma.allFinite());
  EXPECT_TRUE((r.lambda_a.array() >= p.lambda_a_min.array()).all());
  EXPECT_TRUE((r.lambda_a.array() <= p.lambda_a_max.array()).all());
  for (Index i = 0; i < p.mu.size(); ++i) {
    const Eigen::Vector3d l = r.lambda_c.segment<3>(3 * i);
    EXPECT_LE(l.head<2>().norm(), p.mu[i] * l[2] + 1e-12 * (1 + l.norm())) << "contact " << i;
    EXPECT_GE(l[2], 0) << "contact " << i;
  }
  const Eigen::VectorXd sigma = p.C * r.lambda_a + p.D * r.lambda_c + p.g;
  EXPECT_LE((sigma - r.sigma).lpNorm<Eigen::Infinity>(), 1e-12 * (1 + sigma.lpNorm<Eigen::Infinity>()));
}

// A cold solve of 8 unstructured contacts takes hundreds of iterations; with the limit already
// past it stops after its first, with a finite iterate in the box and the cones.
TEST(QpccTimeLimit, ColdSolveStopsAfterOneIterationWithASafeIterate) {
  std::mt19937 rng(1234);
  const Problem p = test::random_problem(rng, 12, 8, 18, true);
  Solver s(p.dims());
  s.problem = p;
  ASSERT_EQ(s.solve(), Status::Solved);
  const int unlimited = s.results.iterations_inner;
  EXPECT_GT(unlimited, 10);
  s.reset_warm_start();
  s.settings.time_limit_us = kPastAtOnce;
  EXPECT_EQ(s.solve(), Status::TimeLimit);
  EXPECT_EQ(s.results.iterations_inner, 1);
  EXPECT_EQ(s.results.polish_solves, 0);
  expect_safe_result(p, s.results);
}

// A warm solve whose polish would succeed: the polish stops at its first check too, and the
// solve returns the iterate after one augmented-Lagrangian iteration.
TEST(QpccTimeLimit, WarmPolishStopsAtTheLimit) {
  std::mt19937 rng(12);
  const Problem p = test::random_problem(rng, 12, 4, 18, true);
  Solver s(p.dims());
  s.problem = p;
  ASSERT_EQ(s.solve(), Status::Solved);
  s.problem.b *= 1.001;
  Solver unlimited = s;
  ASSERT_EQ(unlimited.solve(), Status::Solved);
  EXPECT_GT(unlimited.results.polish_solves, 0);
  EXPECT_EQ(unlimited.results.iterations_inner, 0);  // the warm polish alone solved it
  s.settings.time_limit_us = kPastAtOnce;
  EXPECT_EQ(s.solve(), Status::TimeLimit);
  EXPECT_EQ(s.results.polish_solves, 0);
  EXPECT_EQ(s.results.iterations_inner, 1);
  expect_safe_result(s.problem, s.results);
}

// A solve stopped by its limit leaves its whole outer-loop state (penalty raises, BCL tolerances,
// the multipliers before the returned copies moved them, where the inner loop was) for the next
// warm solve, which goes on from it: a chain of one-iteration solves of a fixed problem makes the
// iterations of one unlimited solve, to the same point (the augmented Lagrangian alone, polish
// off, which the 1 ns limit would stop anyway). Keeping the penalties and tolerances alone was not
// enough: the stops skipped the BCL updates and finish() moved the multipliers every solve, and
// the chain took 470 solves for seed 8's 299 iterations and did not solve seed 9 in 12,000.
TEST(QpccTimeLimit, LimitedSolvesGoOnWhereTheLastStopped) {
  for (const unsigned seed : {8u, 9u, 10u}) {
    std::mt19937 rng(seed);
    const Problem p = test::random_problem(rng, 3, 2, 4, true);
    Solver one(p.dims());
    one.problem = p;
    one.settings.polish = false;
    ASSERT_EQ(one.solve(), Status::Solved) << "seed " << seed;
    const int needed = one.results.iterations_inner;
    EXPECT_GT(needed, 50) << "seed " << seed;

    Solver chain(p.dims());
    chain.problem = p;
    chain.settings.polish = false;
    chain.settings.time_limit_us = kPastAtOnce;
    int solves = 0;
    Status st = Status::NotRun;
    while (solves < 2 * needed && (st = chain.solve()) == Status::TimeLimit) {
      ++solves;
      EXPECT_EQ(chain.results.iterations_inner, 1);
      expect_safe_result(p, chain.results);
    }
    ASSERT_EQ(st, Status::Solved) << "seed " << seed << " after " << solves
                                  << " solves (one solve: " << needed << " iterations)";
    EXPECT_EQ(solves + 1, needed) << "seed " << seed;
    EXPECT_NEAR(chain.results.objective, one.results.objective, 1e-12 * (1 + std::abs(one.results.objective)))
        << "seed " << seed;
    EXPECT_NEAR((chain.results.lambda_c - one.results.lambda_c).lpNorm<Eigen::Infinity>(), 0,
                1e-12 * (1 + one.results.lambda_c.lpNorm<Eigen::Infinity>()))
        << "seed " << seed;
  }
}

// The stops, the kept state and the resumed solves do not allocate: 3000 ticks of a varying
// problem, limited (1 ns) on two ticks of three and unlimited on the third (whose warm start is
// then a resumed one).
TEST(QpccTimeLimit, LimitedAndResumedSolvesDoNotAllocate) {
  std::mt19937 rng(1234);
  const Problem base = test::random_problem(rng, 12, 8, 18, true);
  Solver s(base.dims());
  s.problem = base;
  s.solve();
  int limited = 0, solved = 0;
  ciid::test::AllocationScope scope;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int k = 0; k < 3000; ++k) {
    s.problem.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
    s.problem.g = base.g;
    s.problem.g.array() += 0.005 * std::sin(0.02 * k);
    s.settings.time_limit_us = k % 3 == 2 ? 0.0 : kPastAtOnce;
    const Status st = s.solve();
    limited += st == Status::TimeLimit;
    solved += st == Status::Solved;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GE(limited, 1900);  // (an iteration that meets the tolerances ends solved, limit or not)
  EXPECT_GT(solved, 900);
}

// reset_warm_start also drops the state kept for resuming: the next solve is cold.
TEST(QpccTimeLimit, ResetDropsTheResumedState) {
  std::mt19937 rng(1234);
  const Problem p = test::random_problem(rng, 12, 8, 18, true);
  Solver s(p.dims());
  s.problem = p;
  s.settings.time_limit_us = kPastAtOnce;
  ASSERT_EQ(s.solve(), Status::TimeLimit);
  EXPECT_TRUE(s.work.resume);
  s.reset_warm_start();
  EXPECT_FALSE(s.work.resume);
  ASSERT_EQ(s.solve(), Status::TimeLimit);
  EXPECT_FALSE(s.results.warm_started);
}

}  // namespace
