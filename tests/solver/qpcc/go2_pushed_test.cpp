// Problems of the Go2 pushed sideways (go2_standing_push, t = 0.373, 0.375, 0.407 s: one foot
// sticking, the others sliding), written by the controller as `ciid solve` reads them
// (data/go2_pushed_*.json, the scenario's settings in data/go2_pushed_settings.yaml). At the
// scenario's tolerance (1e-10) the polish's finite-difference angle steps stopped decreasing the
// objective short of it, and the augmented Lagrangian ran to max_iter: 48 ticks of 5 ms in the
// scenario, and these three cold. The polish now goes on with the analytic angle Hessian.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "ciid/qpcc/problem_json.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "ciid/qpcc/settings_yaml.hpp"

namespace {

using namespace ciid::qpcc;

std::string data_path(const std::string& name) {
  return std::string(CIID_SOURCE_DIR) + "/tests/solver/qpcc/data/" + name;
}

// As `ciid solve` reads it (the same reader, the same checks).
Problem load(const std::string& name) { return read_problem_json(data_path(name)); }

// The settings file beside the problems, read by `ciid solve --settings`'s reader.
Settings scenario_settings() { return read_settings_yaml(data_path("go2_pushed_settings.yaml")); }

const char* const kFiles[] = {"go2_pushed_t0373.json", "go2_pushed_t0375.json", "go2_pushed_t0407.json"};

TEST(QpccGo2Pushed, ColdSolvesMeetTheScenariosToleranceOnThePolish) {
  for (const char* f : kFiles) {
    SCOPED_TRACE(f);
    const Problem p = load(f);
    ASSERT_EQ(p.dims(), (Dims{12, 4, p.dims().m}));
    Solver s(p.dims(), scenario_settings());
    s.problem = p;
    ASSERT_EQ(s.solve(), Status::Solved);
    EXPECT_TRUE(s.results.polished);
    // Before: 2000 iterations (max_iter) and ~400 polish solves on each.
    EXPECT_LE(s.results.iterations_inner, 50);
    EXPECT_LT(s.results.complementarity, 1e-12);
    int sliding = 0;
    for (const Mode m : s.results.modes) sliding += m == Mode::Slide;
    EXPECT_GE(sliding, 2) << "the pushed feet slide";
  }
}

// The same optimum from the analytic Hessian alone, and no better one among the pieces one contact
// mode away (the neighbourhood search).
TEST(QpccGo2Pushed, TheAnalyticHessianAndTheNeighbourhoodSearchAgree) {
  for (const char* f : kFiles) {
    SCOPED_TRACE(f);
    const Problem p = load(f);
    Solver base(p.dims(), scenario_settings());
    base.problem = p;
    ASSERT_EQ(base.solve(), Status::Solved);
    Settings analytic = scenario_settings();
    analytic.polish_analytic_hessian = true;
    Solver a(p.dims(), analytic);
    a.problem = p;
    ASSERT_EQ(a.solve(), Status::Solved);
    // Relative to the objective at zero impulses: the optimum itself is close to 0 (the tasks are
    // nearly met), so its own size is no scale.
    const double scale = 0.5 * p.b.squaredNorm();
    EXPECT_NEAR(a.results.objective, base.results.objective, 1e-9 * scale);
    Settings search = scenario_settings();
    search.explore_cold = true;
    Solver e(p.dims(), search);
    e.problem = p;
    ASSERT_EQ(e.solve(), Status::Solved);
    EXPECT_GE(e.results.objective, base.results.objective - 1e-9 * scale);
  }
}

// Warm from one to the next, as in the loop: each solved on the polish, without ALM iterations
// beyond a few.
TEST(QpccGo2Pushed, WarmSequenceSolvesEachOnThePolish) {
  Problem p = load(kFiles[0]);
  Solver s(p.dims(), scenario_settings());
  for (const char* f : kFiles) {
    SCOPED_TRACE(f);
    s.problem = load(f);
    ASSERT_EQ(s.solve(), Status::Solved);
    EXPECT_TRUE(s.results.polished);
    EXPECT_LE(s.results.iterations_inner, 50);
  }
}

}  // namespace
