// The polish's analytic angle Hessian (the sensitivity of a piece's solution on its own factor)
// against central differences of the envelope gradient, each point solved afresh: random pieces
// (random modes, angles, held corners and tied actuators) of random, Go2-sized, Panda-sized and
// rigid-feet problems, and the solutions' own pieces at perturbed angles. And the free-angle
// Newton's shift carried between warm solves only, its warm start between solves, and a rigid pad
// sliding on two points.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <utility>
#include <vector>

#include "alloc_counter.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "polish.hpp"
#include "qpcc_test_utils.hpp"

namespace {

using namespace ciid::qpcc;
using Eigen::Index;

// The pieces are solved far tighter than a solve needs, so that the differences measure the
// Hessian, not the solve's tolerance.
Settings tight() {
  Settings s;
  s.eps_abs = 1e-13;
  s.eps_rel = 1e-12;
  return s;
}

double max_abs(const Eigen::MatrixXd& m) { return m.size() > 0 ? m.cwiseAbs().maxCoeff() : 0.0; }

struct Tally {
  int compared = 0;  // pieces with an angle whose analytic Hessian settled
  int close = 0;     // of these, within 1e-6 relative (Hessian and tied gradient)
  int fallback = 0;  // pieces with an angle where it did not (the polish used differences there)
  int tied = 0;      // of the compared, with a tied actuator
  double worst = 0;  // largest relative difference seen
};

// Compares the Hessians (and the tied value's gradient) of the guess in w; counts it in t.
void compare(const Problem& p, Workspace& w, const char* what, int trial, Tally& t) {
  // Central differences (step 1e-4 rad: truncation ~1e-9 relative) of exactly solved pieces.
  detail::AngleHessians h;
  if (!detail::angle_hessians_for_test(p, tight(), w, 1e-4, h)) return;  // an empty piece
  bool any_angle = false;
  for (Index j = 0; j < p.dims().nc; ++j)
    any_angle |= w.pmodes[static_cast<std::size_t>(j)] == Mode::Slide && p.mu[j] > 0;
  if (!any_angle) return;
  if (!h.analytic) {
    ++t.fallback;
    return;
  }
  ++t.compared;
  // Relative to the Hessian's scale (entries of contacts without an angle are not compared).
  Eigen::MatrixXd a = h.hessian, f = h.hessian_fd;
  for (Index j = 0; j < p.dims().nc; ++j) {
    if (w.pmodes[static_cast<std::size_t>(j)] == Mode::Slide && p.mu[j] > 0) continue;
    a.row(j).setZero(), a.col(j).setZero(), f.row(j).setZero(), f.col(j).setZero();
  }
  const double scale = std::max(max_abs(f), 1e-12 * (1 + std::abs(h.objective)));
  const double rel = max_abs(a - f) / scale;
  t.worst = std::max(t.worst, rel);
  // The piece's own solve (the multiplier iteration on its stiff factor) is good to ~1e-8 in x and
  // ν; where the Hessian is a small difference of large terms that reaches ~1e-5 of it.
  EXPECT_LE(rel, 1e-4) << what << " trial " << trial << "\nanalytic\n" << a << "\ndifferences\n" << f;
  bool close = rel <= 1e-6;
  if (w.ptied >= 0) {
    ++t.tied;
    const double dscale = std::max(h.tied_gradient_fd.cwiseAbs().maxCoeff(), 1e-12);
    const double drel = (h.tied_gradient - h.tied_gradient_fd).cwiseAbs().maxCoeff() / dscale;
    t.worst = std::max(t.worst, drel);
    close &= drel <= 1e-6;
    EXPECT_LE(drel, 1e-4) << what << " trial " << trial << " tied gradient\n"
                          << h.tied_gradient.transpose() << "\n"
                          << h.tied_gradient_fd.transpose();
  }
  t.close += close;
}

// Random pieces of p: each contact slides (half of them, some held at zero speed), sticks or
// breaks (some held at σ_N = 0); actuators free or at the solution's bounds; sometimes an actuator
// tied to the angles. Then the solution's own piece at randomly perturbed angles.
Tally check_problem(const Problem& p, const char* what, unsigned seed, int trials) {
  Workspace w;
  Results r;
  init(p, w, r);
  solve(p, Settings{}, w, r);  // assembles Q0, q0, G; leaves the solution and its guess
  const Workspace solved = w;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> U(0, 1);
  std::normal_distribution<double> N(0, 1);
  const Index na = p.dims().na, nc = p.dims().nc;
  Tally t;
  for (int trial = 0; trial < trials; ++trial) {
    w = solved;
    const bool own = trial % 4 == 3 && r.polished;
    for (Index j = 0; j < nc; ++j) {
      const auto jj = static_cast<std::size_t>(j);
      if (own) {
        w.ptheta[j] += 0.2 * N(rng);
        continue;
      }
      const double u = U(rng);
      w.pmodes[jj] = u < 0.5 ? Mode::Slide : u < 0.75 ? Mode::Stick : Mode::Break;
      w.pcorner[jj] = w.pmodes[jj] != Mode::Stick && U(rng) < 0.15 ? 1 : 0;
      w.ptheta[j] = M_PI * (2 * U(rng) - 1);
    }
    if (!own && U(rng) < 0.5) std::fill(w.pact.begin(), w.pact.end(), 0);
    w.ptied = -1;
    if (U(rng) < 0.3) {
      const Index i = static_cast<Index>(U(rng) * static_cast<double>(na));
      if (i < na && w.pact[static_cast<std::size_t>(i)] == 0) {
        w.ptied = i;
        w.ptied_sign = U(rng) < 0.5 ? -1 : 1;
      }
    }
    compare(p, w, what, trial, t);
  }
  std::printf(
      "%-18s compared %3d (tied %2d, within 1e-6 %3d), fell back %2d, worst relative difference %.2e\n", what,
      t.compared, t.tied, t.close, t.fallback, t.worst);
  return t;
}

TEST(QpccPolish, AnalyticAngleHessianMatchesDifferencesOnRandomPieces) {
  int compared = 0, fallback = 0, tied = 0, close = 0;
  for (const Index nc : {1, 2, 4, 8}) {
    for (unsigned seed = 1; seed <= 3; ++seed) {
      std::mt19937 rng(seed + 100 * static_cast<unsigned>(nc));
      const Problem p = ciid::qpcc::test::random_problem(rng, 12, nc, 18, true);
      char what[40];
      std::snprintf(what, sizeof what, "random nc=%d s%u", static_cast<int>(nc), seed);
      const Tally t = check_problem(p, what, seed, 40);
      compared += t.compared, fallback += t.fallback, tied += t.tied, close += t.close;
    }
  }
  EXPECT_GE(close, 0.9 * compared);  // most to 1e-6 (all to 1e-4, above)
  // Unstructured rows are independent: the sensitivity always settles there.
  EXPECT_EQ(fallback, 0);
  EXPECT_GE(compared, 200);
  EXPECT_GE(tied, 20);
}

// The bench's robot-sized problems: Go2 (na 12, nc 4, m 18), Panda (na 7, nc 1 and 4, m 6).
TEST(QpccPolish, AnalyticAngleHessianMatchesDifferencesOnRobotSizedPieces) {
  int compared = 0, close = 0;
  const struct {
    const char* name;
    Index na, nc, m;
  } cases[] = {{"go2 nc=4", 12, 4, 18}, {"panda nc=1", 7, 1, 6}, {"panda nc=4", 7, 4, 6}};
  for (const auto& c : cases) {
    for (unsigned seed : {1234u, 99u}) {
      std::mt19937 rng(seed);
      const Problem p = ciid::qpcc::test::random_problem(rng, c.na, c.nc, c.m, true);
      const Tally t = check_problem(p, c.name, seed, 40);
      compared += t.compared, close += t.close;
    }
  }
  EXPECT_GE(compared, 100);
  EXPECT_GE(close, 0.9 * compared);
}

// Points on rigid feet: their rows are redundant, and a piece whose sliding points on one foot
// point different ways can turn inconsistent with an angle (the analytic iteration does not settle
// and the polish falls back to differences); where it settles it must agree.
TEST(QpccPolish, AnalyticAngleHessianMatchesDifferencesOnRigidFeet) {
  int compared = 0, close = 0;
  for (const Index nc : {4, 8, 16}) {
    std::mt19937 rng(1234);
    const Problem p = ciid::qpcc::test::patch_problem(rng, nc);
    char what[40];
    std::snprintf(what, sizeof what, "4 feet nc=%d", static_cast<int>(nc));
    const Tally t = check_problem(p, what, 7, 60);
    compared += t.compared, close += t.close;
  }
  EXPECT_GE(compared, 30);
  EXPECT_GE(close, 0.9 * compared);
}

}  // namespace

// The free-angle Newton carries its first Levenberg–Marquardt shift from one warm solve to the
// next; a cold solve must not see it: after warm ticks of random nc = 16 (free angles on every
// tick) and reset_warm_start(), the solve equals a fresh workspace's, bit for bit.
TEST(QpccPolish, ColdSolveAfterWarmTicksEqualsAFreshOne) {
  std::mt19937 rng(1234);
  const Problem base = ciid::qpcc::test::random_problem(rng, 12, 16, 18, true);
  const auto tick = [&](Problem& p, int k) {
    p.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
    p.g = base.g;
    p.g.array() += 0.005 * std::sin(0.02 * k);
  };
  Solver warm(base.dims());
  warm.problem = base;
  int free_angle_ticks = 0;
  for (int k = 0; k < 20; ++k) {
    tick(warm.problem, k);
    warm.solve();
    free_angle_ticks += warm.work.plm > 0;
  }
  ASSERT_GT(free_angle_ticks, 5);  // the shift was carried
  warm.reset_warm_start();
  tick(warm.problem, 20);
  warm.solve();
  Solver fresh(base.dims());
  fresh.problem = warm.problem;
  fresh.solve();
  EXPECT_EQ(warm.results.status, fresh.results.status);
  EXPECT_EQ(warm.results.iterations_inner, fresh.results.iterations_inner);
  EXPECT_EQ(warm.results.lambda_a, fresh.results.lambda_a);
  EXPECT_EQ(warm.results.lambda_c, fresh.results.lambda_c);
}

// With the analytic Hessian on, a warm Go2-sized sequence (the bench's) reaches the same optima
// as with differences, every tick solved, in fewer polish solves (one per sliding contact less on
// every Newton step).
TEST(QpccPolish, AnalyticHessianReachesTheSameOptimaInFewerSolves) {
  std::mt19937 rng(1234);
  const Problem base = ciid::qpcc::test::random_problem(rng, 12, 4, 18, true);
  long solves[2] = {0, 0};
  std::vector<double> objective[2];
  for (const int analytic : {0, 1}) {
    Solver s(base.dims());
    s.problem = base;
    s.settings.polish_analytic_hessian = analytic != 0;
    s.settings.polish_reuse_hessian = false;  // against the plain differences
    for (int k = 0; k < 100; ++k) {
      s.problem.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
      s.problem.g = base.g;
      s.problem.g.array() += 0.005 * std::sin(0.02 * k);
      ASSERT_EQ(s.solve(), Status::Solved) << "tick " << k << " analytic " << analytic;
      solves[analytic] += s.results.polish_solves;
      objective[analytic].push_back(s.results.objective);
    }
  }
  for (std::size_t k = 0; k < objective[0].size(); ++k)
    EXPECT_NEAR(objective[1][k], objective[0][k], 1e-6 * (1 + std::abs(objective[0][k]))) << "tick " << k;
  std::printf("polish solves over 100 warm ticks: differences %ld, analytic %ld\n", solves[0], solves[1]);
  EXPECT_LT(solves[1], solves[0]);
}

namespace {

// The bench's warm sequence of a problem (targets and drift varying slowly), solved with the kept
// angle Hessian on and off: per tick its status, objective and polish solves.
struct SequenceRun {
  std::vector<Status> status;
  std::vector<double> objective;
  long solves = 0;
  int sliding_ticks = 0;  // ticks ending with a sliding contact
};

SequenceRun run_sequence(const Problem& base, bool reuse, int ticks) {
  Solver s(base.dims());
  s.problem = base;
  s.settings.polish_reuse_hessian = reuse;
  SequenceRun r;
  for (int k = 0; k < ticks; ++k) {
    s.problem.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
    s.problem.g = base.g;
    s.problem.g.array() += 0.005 * std::sin(0.02 * k);
    r.status.push_back(s.solve());
    r.objective.push_back(s.results.objective);
    r.solves += s.results.polish_solves;
    r.sliding_ticks += std::count(s.results.modes.begin(), s.results.modes.end(), Mode::Slide) > 0 ? 1 : 0;
  }
  return r;
}

}  // namespace

// Warm ticks with several contacts sliding start their angle Newton from the kept Hessian of the
// same piece instead of one re-solve per sliding contact: the same optima (to the polish's
// tolerance) in far fewer solves. On 4 rigid feet with 16 points (three sliding) a tick took five
// solves, one evaluation, three differences and the line search.
TEST(QpccPolish, KeptHessianReachesTheSameOptimaInFewerSolves) {
  for (const Index nc : {8, 16}) {
    std::mt19937 rng(1234);
    const Problem base = ciid::qpcc::test::patch_problem(rng, nc);
    const SequenceRun off = run_sequence(base, false, 200), on = run_sequence(base, true, 200);
    int solved = 0;
    for (std::size_t k = 0; k < off.status.size(); ++k) {
      ASSERT_EQ(on.status[k], off.status[k]) << "nc " << nc << " tick " << k;
      if (off.status[k] != Status::Solved) continue;
      ++solved;
      EXPECT_NEAR(on.objective[k], off.objective[k], 1e-9 * (1 + std::abs(off.objective[k])))
          << "nc " << nc << " tick " << k;
    }
    EXPECT_GE(solved, 190) << "nc " << nc;
    std::printf("4 feet nc = %d: polish solves over 200 warm ticks: fresh Hessian %ld, kept %ld\n",
                static_cast<int>(nc), off.solves, on.solves);
    if (nc == 16)
      EXPECT_LT(static_cast<double>(on.solves), 0.7 * static_cast<double>(off.solves));
    else
      EXPECT_LE(on.solves, off.solves);
  }
}

// With one sliding angle the differences cost one re-solve, no more than the kept Hessian would
// save: such ticks are solved exactly as without it (the Panda pad slides on one point).
TEST(QpccPolish, OneSlidingAngleIgnoresTheKeptHessian) {
  // (seed, contacts) whose sequences slide one contact on most ticks, never two.
  const std::pair<unsigned, Index> cases[] = {{2, 1}, {3, 1}, {4, 1}, {1, 2}, {3, 2}};
  for (const auto& [seed, nc] : cases) {
    std::mt19937 rng(seed);
    const Problem base = ciid::qpcc::test::random_problem(rng, 7, nc, 6, true);
    const SequenceRun off = run_sequence(base, false, 300), on = run_sequence(base, true, 300);
    EXPECT_GT(off.sliding_ticks, 100) << "seed " << seed << ": the case needs a sliding contact";
    EXPECT_EQ(on.solves, off.solves) << "seed " << seed;
    for (std::size_t k = 0; k < off.status.size(); ++k) {
      ASSERT_EQ(on.status[k], off.status[k]) << "seed " << seed << " tick " << k;
      EXPECT_EQ(on.objective[k], off.objective[k]) << "seed " << seed << " tick " << k;
    }
  }
}

// The free-angle Newton's warm start between solves (Workspace::pfa_*): on random nc = 16, whose
// pieces are empty at fixed angles on every tick, the last solves' multipliers and the point they
// predict reach the same optima as a Newton started afresh on every tick (its warm state dropped
// before each solve), at least as many ticks solved, in about half the polish solves (measured
// 752 against 1455; each also cheaper: no failed factorization on the first step), and without
// allocating.
TEST(QpccPolish, FreeAngleWarmStartReachesTheSameOptimaInFewerSolves) {
  std::mt19937 rng(1234);
  const Problem base = ciid::qpcc::test::random_problem(rng, 12, 16, 18, true);
  constexpr int kTicks = 200, kCounted = 10;  // allocations counted from the warm ticks on
  SequenceRun run[2];
  std::size_t allocations = 0;
  for (const int kept : {0, 1}) {
    Solver s(base.dims());
    s.problem = base;
    run[kept].status.reserve(kTicks);
    run[kept].objective.reserve(kTicks);
    for (int k = 0; k < kTicks; ++k) {
      if (k == kCounted) {
        ciid::test::start_counting_allocations();
        Eigen::internal::set_is_malloc_allowed(false);
      }
      s.problem.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
      s.problem.g = base.g;
      s.problem.g.array() += 0.005 * std::sin(0.02 * k);
      if (kept == 0) s.work.pfa_count = 0;
      run[kept].status.push_back(s.solve());
      run[kept].objective.push_back(s.results.objective);
      run[kept].solves += s.results.polish_solves;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    const std::size_t counted = ciid::test::stop_counting_allocations();
    if (kept == 1) allocations = counted;
  }
  int solved[2] = {0, 0}, compared = 0;
  double worst = 0;  // relative objective difference
  const auto uz = [](int k) { return static_cast<std::size_t>(k); };
  for (int k = 0; k < kTicks; ++k) {
    for (const int kept : {0, 1}) solved[kept] += run[kept].status[uz(k)] == Status::Solved;
    if (run[0].status[uz(k)] != Status::Solved || run[1].status[uz(k)] != Status::Solved) continue;
    ++compared;
    const double f0 = run[0].objective[uz(k)], f1 = run[1].objective[uz(k)];
    worst = std::max(worst, std::abs(f1 - f0) / (1 + std::abs(f0)));
    // The same optimum to the polish's tolerance: its rows are met to ~1e-9 of their scale, which
    // moves the objective by their multipliers times that (measured: up to ~2e-9 relative).
    EXPECT_NEAR(f1, f0, 1e-8 * (1 + std::abs(f0))) << "tick " << k;
  }
  std::printf(
      "random nc = 16, %d warm ticks: solved %d afresh, %d kept; polish solves %ld afresh, %ld kept; "
      "objectives apart by %.1e relative at most\n",
      kTicks, solved[0], solved[1], run[0].solves, run[1].solves, worst);
  EXPECT_GE(compared, 180);
  EXPECT_GE(solved[1], solved[0]);
  EXPECT_LT(static_cast<double>(run[1].solves), 0.6 * static_cast<double>(run[0].solves));
  EXPECT_EQ(allocations, 0u);
}

// Two sliding points of one rigid body: a pad pressed on a table by a 7-joint arm and slid along
// x, both points loaded (test::pad_problem). Their directions are nearly equal and tied by the
// body, which makes the angle Hessian nearly singular (eigenvalues ~2e4 and ~0.2 measured on the
// flat sanding pad, docs/qpcc.md). Every warm tick of 10 seeds × 300 is solved by the polish
// alone, with the differences and with the analytic Hessian, both points sliding, NCP-feasible.
// (With three points, 17 of 3,000 ticks fall back to the augmented Lagrangian: docs/qpcc.md.)
TEST(QpccPolish, TwoSlidingPointsOfOneRigidPadAreSolvedWarm) {
  for (const bool analytic : {false, true}) {
    long solves = 0;
    for (unsigned seed = 1; seed <= 10; ++seed) {
      std::mt19937 rng(seed);
      const Problem base = ciid::qpcc::test::pad_problem(rng, 2, 0.01, 1e-3);
      Solver s(base.dims());
      s.problem = base;
      s.settings.polish_analytic_hessian = analytic;
      for (int k = 0; k < 300; ++k) {
        s.problem.b = base.b;
        s.problem.b.head(6).array() += 0.01 * std::sin(0.01 * k);
        s.problem.g = base.g;
        s.problem.g.array() += 0.0005 * std::sin(0.02 * k);
        const Status st = s.solve();
        if (k == 0) continue;  // cold
        const Results& r = s.results;
        ASSERT_EQ(st, Status::Solved) << "seed " << seed << " tick " << k << " analytic " << analytic;
        EXPECT_EQ(r.iterations_inner, 0) << "seed " << seed << " tick " << k << " analytic " << analytic;
        ASSERT_EQ(r.modes[0], Mode::Slide) << "seed " << seed << " tick " << k;
        ASSERT_EQ(r.modes[1], Mode::Slide) << "seed " << seed << " tick " << k;
        // Nearly one direction (the pad spins at 0.01 rad/s while sliding at ~5 cm/s).
        const double a0 = std::atan2(r.sigma[1], r.sigma[0]), a1 = std::atan2(r.sigma[4], r.sigma[3]);
        EXPECT_LT(std::abs(std::remainder(a0 - a1, 2 * M_PI)), 0.05) << "seed " << seed << " tick " << k;
        const double scale =
            1 + r.lambda_c.lpNorm<Eigen::Infinity>() * (1 + r.sigma.lpNorm<Eigen::Infinity>());
        EXPECT_LE(r.complementarity, 1e-6 * scale) << "seed " << seed << " tick " << k;
        solves += r.polish_solves;
      }
    }
    std::printf("pad on two sliding points, %s Hessian: %.2f polish solves a warm tick\n",
                analytic ? "analytic" : "difference", static_cast<double>(solves) / (10.0 * 299.0));
  }
}
