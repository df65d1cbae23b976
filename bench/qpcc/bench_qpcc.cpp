// bench_qpcc: QPCC solve times on fixed sets of Go2-sized (na = 12, nc = 4) and Panda-sized
// (na = 7, nc = 1 and nc = 4) problems, cold and warm, and the growth with the number of contacts
// (1, 2, 4, 8, 16). Prints median / p99 / max solve time and iterations per case, then runs the
// Google Benchmark loops (mean time per warm solve).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "ciid/qpcc/qpcc.hpp"
#include "qpcc_test_utils.hpp"

namespace {

using namespace ciid::qpcc;

// A fixed set: a random robot-shaped problem whose targets and drift vary slowly from tick to tick,
// as in a 1 kHz loop (warm start follows the sequence).
struct Sequence {
  Problem base;
  std::vector<Eigen::VectorXd> b, g;
};

Sequence make_sequence(Eigen::Index na, Eigen::Index nc, Eigen::Index m, int ticks, unsigned seed,
                       bool patch = false) {
  std::mt19937 rng(seed);
  Sequence s{patch ? test::patch_problem(rng, nc) : test::random_problem(rng, na, nc, m, true), {}, {}};
  for (int k = 0; k < ticks; ++k) {
    s.b.push_back(s.base.b * (1 + 0.02 * std::sin(0.01 * k)));
    Eigen::VectorXd g = s.base.g;
    g.array() += 0.005 * std::sin(0.02 * k);
    s.g.push_back(g);
  }
  return s;
}

bool g_polish = true;  // the polish (the default) and the cold neighbourhood search, or the ALM alone
// --analytic-hessian: Settings::polish_analytic_hessian on (measuring a default that is off).
bool g_analytic_hessian = false;

double pct(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

// Cold solves of `count` independent problems (seeds 0..count-1): how many end Solved, and their
// median time. A controller solves cold on its first tick and after a reset only, but a cold solve
// that fails leaves the next warm start nothing good to start from.
void report_cold(const char* name, Eigen::Index nc, bool patch, bool polish, int count = 20) {
  std::vector<double> t;
  int solved = 0;
  for (int seed = 0; seed < count; ++seed) {
    const Problem p = make_sequence(12, nc, 18, 0, static_cast<unsigned>(1234 + seed), patch).base;
    Solver solver(p.dims());
    solver.problem = p;
    solver.settings.polish = polish;
    solver.settings.polish_analytic_hessian = g_analytic_hessian;
    const auto t0 = std::chrono::steady_clock::now();
    solved += solver.solve() == Status::Solved;
    t.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
  }
  std::printf("%-22s cold solved %3d/%d  time us: median %8.1f max %8.1f\n", name, solved, count, pct(t, 0.5),
              *std::max_element(t.begin(), t.end()));
}

// A real-time daemon's view (Settings::time_limit_us): 20 problems, each solved cold and then on 50
// warm ticks of its slowly varying sequence, every solve limited. Counts the solves that end
// Solved and those stopped at the limit, the longest solve (the limit plus the last step's
// overshoot), and how many ticks a problem needed before its first Solved (limited solves go on
// from each other, so a cold solve that needs several budgets gets them).
void report_time_limited(const char* name, Eigen::Index nc, bool patch, double limit_us, int count = 20,
                         int ticks = 50) {
  int solved = 0, limited = 0, other = 0, never = 0;
  double longest = 0;
  std::vector<double> first;
  for (int seed = 0; seed < count; ++seed) {
    const Sequence seq = make_sequence(12, nc, 18, ticks, static_cast<unsigned>(1234 + seed), patch);
    Solver solver(seq.base.dims());
    solver.problem = seq.base;
    solver.settings.time_limit_us = limit_us;
    int first_solved = -1;
    for (int k = 0; k <= ticks; ++k) {
      if (k > 0) {  // tick k - 1 of its sequence
        solver.problem.b = seq.b[static_cast<std::size_t>(k - 1)];
        solver.problem.g = seq.g[static_cast<std::size_t>(k - 1)];
      }
      const Status st = solver.solve();
      solved += st == Status::Solved;
      limited += st == Status::TimeLimit;
      other += st != Status::Solved && st != Status::TimeLimit;
      longest = std::max(longest, solver.results.solve_time_us);
      if (st == Status::Solved && first_solved < 0) first_solved = k;
    }
    if (first_solved < 0) {
      ++never;
    } else {
      first.push_back(first_solved);
    }
  }
  const int total = count * (ticks + 1);
  std::printf(
      "%-22s time limit %4s us: solved %4d/%d, at the limit %4d, other %d; longest %7.1f us; first solved "
      "at tick: median %s max %s, never %d/%d\n",
      name, limit_us > 0 ? std::to_string(static_cast<int>(limit_us)).c_str() : "none", solved, total,
      limited, other, longest,
      first.empty() ? "-" : std::to_string(static_cast<int>(pct(first, 0.5))).c_str(),
      first.empty() ? "-"
                    : std::to_string(static_cast<int>(*std::max_element(first.begin(), first.end()))).c_str(),
      never, count);
}

void report(const char* name, Eigen::Index na, Eigen::Index nc, Eigen::Index m, bool warm, int ticks = 500,
            bool patch = false) {
  const Sequence seq = make_sequence(na, nc, m, ticks, 1234, patch);
  Solver solver(seq.base.dims());
  solver.problem = seq.base;
  solver.settings.warm_start = warm;
  solver.settings.polish = g_polish;
  solver.settings.explore_cold = g_polish;
  solver.settings.polish_analytic_hessian = g_analytic_hessian;
  std::vector<double> t, it, ps;
  int solved = 0;
  for (int k = 0; k < ticks; ++k) {
    solver.problem.b = seq.b[static_cast<std::size_t>(k)];
    solver.problem.g = seq.g[static_cast<std::size_t>(k)];
    const auto t0 = std::chrono::steady_clock::now();
    solved += solver.solve() == Status::Solved;
    const auto t1 = std::chrono::steady_clock::now();
    t.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    it.push_back(solver.results.iterations_inner);
    ps.push_back(solver.results.polish_solves);
  }
  std::printf(
      "%-22s %-4s solved %3d/%d  time us: median %8.1f p99 %8.1f max %8.1f   iterations: median %5.0f p99 "
      "%5.0f max %5.0f   polish solves: median %4.0f p99 %4.0f max %4.0f\n",
      name, warm ? "warm" : "cold", solved, ticks, pct(t, 0.5), pct(t, 0.99),
      *std::max_element(t.begin(), t.end()), pct(it, 0.5), pct(it, 0.99),
      *std::max_element(it.begin(), it.end()), pct(ps, 0.5), pct(ps, 0.99),
      *std::max_element(ps.begin(), ps.end()));
}

void BM_Warm(benchmark::State& state) {
  const Eigen::Index na = state.range(0), nc = state.range(1), m = state.range(2);
  const Sequence seq = make_sequence(na, nc, m, 200, 99);
  Solver solver(seq.base.dims());
  solver.problem = seq.base;
  solver.settings.polish = state.range(3) != 0;
  solver.settings.polish_analytic_hessian = g_analytic_hessian;
  std::size_t k = 0;
  for (auto _ : state) {
    solver.problem.b = seq.b[k % seq.b.size()];
    solver.problem.g = seq.g[k % seq.g.size()];
    benchmark::DoNotOptimize(solver.solve());
    ++k;
  }
}
BENCHMARK(BM_Warm)
    ->Args({12, 4, 18, 1})
    ->Args({7, 1, 6, 1})
    ->Args({7, 4, 6, 1})
    ->Args({12, 4, 18, 0})
    ->Unit(benchmark::kMicrosecond);

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i)
    if (std::string(argv[i]) == "--analytic-hessian") {
      g_analytic_hessian = true;
      for (int k = i; k + 1 < argc; ++k) argv[k] = argv[k + 1];  // not Google Benchmark's
      --argc;
      break;
    }
  if (g_analytic_hessian) std::printf("polish_analytic_hessian: on\n");
  for (bool polish : {true, false}) {
    g_polish = polish;
    std::printf("\n=== %s ===\n",
                polish ? "defaults (polish on) + explore_cold" : "ALM only (polish: false)");
    std::printf("QPCC solve (per tick of a slowly varying sequence of 500 problems)\n");
    for (bool warm : {false, true}) {
      report("go2 na=12 nc=4", 12, 4, 18, warm);
      report("panda na=7 nc=1", 7, 1, 6, warm);
      report("panda na=7 nc=4", 7, 4, 6, warm);
    }
    // Random rows: nc = 16 gives 48 independent contact rows on 15 velocities. Its solutions slide
    // about 10 contacts: 20 velocity rows on rank 15, so a piece at fixed sliding angles is empty
    // except at angles consistent with the velocities; the polish then lets the directions follow
    // the velocities (free-angle Newton, docs/qpcc.md). No robot has such rows; the patch problems
    // spread the points over four rigid feet instead.
    std::printf("\nScaling with the number of contacts (na = 12, m = 18, warm, 200 ticks)\n");
    for (int nc : {1, 2, 4, 8, 16}) {
      char name[40];
      std::snprintf(name, sizeof name, "random nc=%d", nc);
      report(name, 12, nc, 18, true, 200);
    }
    for (int nc : {1, 2, 4, 8, 16}) {
      char name[40];
      std::snprintf(name, sizeof name, "4 feet nc=%d", nc);
      report(name, 12, nc, 18, true, 200, true);
    }
    std::printf("\nCold solves of 20 independent problems per size (na = 12, m = 18, default settings)\n");
    for (bool patch : {false, true}) {
      for (int nc : {1, 2, 4, 8, 16}) {
        char name[40];
        std::snprintf(name, sizeof name, "%s nc=%d", patch ? "4 feet" : "random", nc);
        report_cold(name, nc, patch, g_polish);
      }
    }
    if (polish) {
      std::printf(
          "\nTime limit (a real-time daemon's setting): 20 problems per size, cold then 50 warm ticks\n");
      for (bool patch : {false, true}) {
        for (int nc : {4, 8, 16}) {
          char name[40];
          std::snprintf(name, sizeof name, "%s nc=%d", patch ? "4 feet" : "random", nc);
          report_time_limited(name, nc, patch, 500);
        }
      }
      report_time_limited("random nc=16", 16, false, 0);  // the same without a limit, for comparison
    }
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
}
