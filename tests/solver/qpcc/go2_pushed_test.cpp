// Problems of the Go2 pushed sideways (go2_standing_push, t = 0.373, 0.375, 0.407 s: one foot
// sticking, the others sliding), written by the controller as `ciid solve` reads them
// (data/go2_pushed_*.json, the scenario's settings in data/go2_pushed_settings.yaml). At the
// scenario's tolerance (1e-10) the polish's finite-difference angle steps stopped decreasing the
// objective short of it, and the augmented Lagrangian ran to max_iter: 48 ticks of 5 ms in the
// scenario, and these three cold. The polish now goes on with the analytic angle Hessian.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "ciid/qpcc/qpcc.hpp"
#include "ciid/qpcc/settings_yaml.hpp"

namespace {

using namespace ciid::qpcc;
using Eigen::Index;
using nlohmann::json;

Eigen::MatrixXd matrix(const json& j, Index rows, Index cols) {
  Eigen::MatrixXd m(rows, cols);
  for (Index r = 0; r < rows; ++r)
    for (Index c = 0; c < cols; ++c)
      m(r, c) = j.at(static_cast<std::size_t>(r)).at(static_cast<std::size_t>(c));
  return m;
}

Eigen::VectorXd vector(const json& j) {
  Eigen::VectorXd v(static_cast<Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) v[static_cast<Index>(i)] = j[i];
  return v;
}

std::string data_path(const std::string& name) {
  return std::string(CIID_SOURCE_DIR) + "/tests/solver/qpcc/data/" + name;
}

Problem load(const std::string& name) {
  const std::string path = data_path(name);
  std::ifstream in(path);
  EXPECT_TRUE(in) << path;
  const json j = json::parse(in);
  const Index na = j.at("na"), nc = j.at("nc"), m = static_cast<Index>(j.at("A").size());
  Problem p(Dims{na, nc, m});
  p.A = matrix(j.at("A"), m, na);
  p.B = matrix(j.at("B"), m, 3 * nc);
  p.b = vector(j.at("b"));
  p.C = matrix(j.at("C"), 3 * nc, na);
  p.D = matrix(j.at("D"), 3 * nc, 3 * nc);
  p.g = vector(j.at("g"));
  p.mu = vector(j.at("mu"));
  p.lambda_a_min = vector(j.at("lambda_a_min"));
  p.lambda_a_max = vector(j.at("lambda_a_max"));
  p.Wa = vector(j.at("Wa"));
  p.lambda_a_ref = vector(j.at("lambda_a_ref"));
  p.Wc = vector(j.at("Wc"));
  p.lambda_c_ref = vector(j.at("lambda_c_ref"));
  return p;
}

// The settings file beside the problems, read as `ciid solve --settings` reads it.
Settings scenario_settings() {
  const std::string path = data_path("go2_pushed_settings.yaml");
  Settings s;
  apply_settings_yaml(YAML::LoadFile(path), s, path, "");
  return s;
}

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
