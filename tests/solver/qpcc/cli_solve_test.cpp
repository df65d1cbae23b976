// `ciid solve` end to end (runs the built client on problem files written to a temp dir):
// single-contact problems with analytic answers (stick, slide, lift-off), the printed result's
// identities (sigma and objective recomputed from the printed numbers, 17-digit round trip, the
// issue's keys), the actuator box and its unbounded markers, --settings, and malformed files
// (error naming file and key on stderr, exit 2, nothing on stdout).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

namespace ciid::test {
namespace {

using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;
using nlohmann::json;
using testing::HasSubstr;

struct CliRun {
  int code;
  std::string out, err;
};

std::string slurp(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A problem as the test knows it; empty optional vectors are left out of the file.
struct Prob {
  MatrixXd A, B, C, D;
  VectorXd b, g, mu;
  VectorXd lo, hi, Wa, ra, Wc, rc;
  Eigen::Index na() const { return A.cols(); }
  Eigen::Index nc() const { return g.size() / 3; }
};

json rows(const MatrixXd& M) {
  json j = json::array();
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    json row = json::array();
    for (Eigen::Index c = 0; c < M.cols(); ++c) row.push_back(M(r, c));
    j.push_back(row);
  }
  return j;
}

json values(const VectorXd& v) {
  json j = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v[i]);
  return j;
}

// nlohmann writes doubles round-trip exact, so the CLI reads the very numbers the test uses.
json to_json(const Prob& p) {
  json j = {{"na", p.na()},   {"nc", p.nc()},   {"A", rows(p.A)},   {"B", rows(p.B)},    {"b", values(p.b)},
            {"C", rows(p.C)}, {"D", rows(p.D)}, {"g", values(p.g)}, {"mu", values(p.mu)}};
  const auto opt = [&](const char* key, const VectorXd& v) {
    if (v.size()) j[key] = values(v);
  };
  opt("lambda_a_min", p.lo);
  opt("lambda_a_max", p.hi);
  opt("Wa", p.Wa);
  opt("lambda_a_ref", p.ra);
  opt("Wc", p.Wc);
  opt("lambda_c_ref", p.rc);
  return j;
}

VectorXd or_zero(const VectorXd& v, Eigen::Index n) { return v.size() ? v : VectorXd::Zero(n); }

// The issue's objective, constants included, evaluated independently of the solver.
double objective(const Prob& p, const VectorXd& la, const VectorXd& lc) {
  const VectorXd wa = or_zero(p.Wa, p.na()), ra = or_zero(p.ra, p.na());
  const VectorXd wc = or_zero(p.Wc, 3 * p.nc()), rc = or_zero(p.rc, 3 * p.nc());
  return 0.5 * (p.A * la + p.B * lc + p.b).squaredNorm() +
         0.5 * (wa.array() * (la - ra).array().square()).sum() +
         0.5 * (wc.array() * (lc - rc).array().square()).sum();
}

VectorXd vec(const json& j) {
  VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) v[Eigen::Index(i)] = j[i].get<double>();
  return v;
}

struct Res {
  json j;
  VectorXd la, lc, sigma;
  std::vector<std::string> modes;
};

class CliSolve : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::path(testing::TempDir()) /
           ("ciid_solve_" + std::to_string(::getpid()) + "_" +
            testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) {
    const std::filesystem::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  std::string write_json(const std::string& name, const json& j) { return write(name, j.dump(1)); }

  CliRun run(const std::string& args) {
    const std::filesystem::path out = dir_ / "run.out", err = dir_ / "run.err";
    const std::string cmd =
        std::string(CIID_CLI_PATH) + " solve " + args + " >'" + out.string() + "' 2>'" + err.string() + "'";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }

  CliRun solve(const Prob& p, const std::string& extra = "") {
    return run("--json --problem '" + write_json("problem.json", to_json(p)) + "'" + extra);
  }

  // Parses the --json output and checks what must hold of every printed result, solved or not:
  // exactly the issue's keys, every number printed with 17 significant digits, the returned
  // impulses in the box and the cones, sigma and objective equal to their definitions evaluated
  // on the printed numbers.
  Res parse(const Prob& p, const CliRun& r) {
    Res res;
    res.j = json::parse(r.out);
    std::vector<std::string> keys;
    for (const auto& [k, v] : res.j.items()) keys.push_back(k);
    EXPECT_THAT(keys,
                testing::UnorderedElementsAre("status", "lambda_a", "lambda_c", "sigma", "modes", "objective",
                                              "primal_residual", "dual_residual", "complementarity",
                                              "iterations_inner", "iterations_outer", "solve_time_us"));
    // Every number in the text is what %.17g makes of the double it parses to: 17 significant
    // digits (shorter only when trailing digits are zero), so the round trip is exact.
    const std::regex number(R"([-+]?[0-9][0-9.eE+-]*)");
    int checked = 0;
    for (auto it = std::sregex_iterator(r.out.begin(), r.out.end(), number); it != std::sregex_iterator();
         ++it) {
      const std::string t = it->str();
      char buf[40];
      std::snprintf(buf, sizeof buf, "%.17g", std::strtod(t.c_str(), nullptr));
      EXPECT_EQ(t, buf);
      ++checked;
    }
    EXPECT_GE(checked, 5 + p.na() + 6 * p.nc());
    EXPECT_THAT(r.out, testing::ContainsRegex("[0-9]\\.[0-9]{16}"));  // some number needs all 17

    res.la = vec(res.j.at("lambda_a"));
    res.lc = vec(res.j.at("lambda_c"));
    res.sigma = vec(res.j.at("sigma"));
    res.modes = res.j.at("modes").get<std::vector<std::string>>();
    EXPECT_EQ(res.la.size(), p.na());
    EXPECT_EQ(res.lc.size(), 3 * p.nc());
    EXPECT_EQ(res.sigma.size(), 3 * p.nc());
    EXPECT_EQ(res.modes.size(), std::size_t(p.nc()));
    if (res.la.size() != p.na() || res.lc.size() != 3 * p.nc() || res.sigma.size() != 3 * p.nc()) return res;

    // Box and cones hold exactly (the projected copies are returned).
    for (Eigen::Index i = 0; i < p.na(); ++i) {
      if (p.lo.size() && p.lo[i] > -1e30) {
        EXPECT_GE(res.la[i], p.lo[i]) << i;
      }
      if (p.hi.size() && p.hi[i] < 1e30) {
        EXPECT_LE(res.la[i], p.hi[i]) << i;
      }
    }
    for (Eigen::Index c = 0; c < p.nc(); ++c) {
      const Vector3d l = res.lc.segment<3>(3 * c);
      EXPECT_LE(l.head<2>().norm(), p.mu[c] * l[2] * (1 + 1e-15)) << "contact " << c;
      EXPECT_GE(l[2], 0) << "contact " << c;
    }
    const VectorXd sigma = p.C * res.la + p.D * res.lc + p.g;
    const double scale =
        1 +
        (p.C.cwiseAbs() * res.la.cwiseAbs() + p.D.cwiseAbs() * res.lc.cwiseAbs() + p.g.cwiseAbs()).maxCoeff();
    EXPECT_LE((res.sigma - sigma).lpNorm<Eigen::Infinity>(), 1e-14 * scale) << res.sigma.transpose() << "\n"
                                                                            << sigma.transpose();
    const double f = objective(p, res.la, res.lc);
    EXPECT_NEAR(res.j.at("objective").get<double>(), f, 1e-12 * std::abs(f));
    return res;
  }

  std::filesystem::path dir_;
};

// One contact, one actuator, two task rows. C = 0 decouples λa from the contact and D = I makes the
// contact's NCP σ = λc + g have a single solution, so the optimum is known in closed form: λc from
// the NCP, then λa minimizes a 1-D convex quadratic (clamped to its box).
Prob single_contact(const Vector3d& g, double mu) {
  Prob p;
  p.A = (MatrixXd(2, 1) << 1, 0.5).finished();
  p.B = (MatrixXd(2, 3) << 0.5, 0, 0.2, 0, 0.3, 0.1).finished();
  p.b = (VectorXd(2) << -1, 0.4).finished();
  p.C = MatrixXd::Zero(3, 1);
  p.D = MatrixXd::Identity(3, 3);
  p.g = g;
  p.mu = VectorXd::Constant(1, mu);
  p.Wa = VectorXd::Constant(1, 0.1);
  p.ra = VectorXd::Constant(1, 0.5);
  p.Wc = VectorXd::Constant(3, 0.2);
  p.rc = Vector3d(0, 0, 0.5);
  return p;
}

double analytic_lambda_a(const Prob& p, const Vector3d& lc) {
  const VectorXd c = p.B * lc + p.b;
  const double wa = p.Wa.size() ? p.Wa[0] : 0, ra = p.ra.size() ? p.ra[0] : 0;
  const double x = (-p.A.col(0).dot(c) + wa * ra) / (p.A.col(0).squaredNorm() + wa);
  return p.lo.size() ? std::clamp(x, p.lo[0], p.hi[0]) : x;
}

// Tolerances tight enough that the iterate is accurate to well below the 1e-9 asserted.
const char* kTight = "eps_abs: 1e-12\neps_rel: 1e-12\n";

void expect_single_contact(const Res& r, const Prob& p, const Vector3d& lc, const Vector3d& sigma,
                           const std::string& mode) {
  EXPECT_EQ(r.j["status"], "solved");
  EXPECT_EQ(r.modes, std::vector<std::string>{mode});
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(r.lc[i], lc[i], 1e-9) << "lambda_c[" << i << "]";
    EXPECT_NEAR(r.sigma[i], sigma[i], 1e-9) << "sigma[" << i << "]";
  }
  EXPECT_NEAR(r.la[0], analytic_lambda_a(p, lc), 1e-9);
  EXPECT_NEAR(r.j["objective"].get<double>(),
              objective(p, VectorXd::Constant(1, analytic_lambda_a(p, lc)), lc), 1e-9);
}

TEST_F(CliSolve, BlockThatMustStick) {
  // Approaching (g_N < 0) with a tangential velocity the friction cone can absorb (‖g_T‖ = 0.36
  // < μ = 1): the impulse cancels the approach velocity, λc = −g, σ = 0. Sliding would need
  // ‖g_T‖ > μ, breaking σ_N ≥ 0. The actuator's unconstrained optimum (0.533) lies above its box,
  // whose lower side is unbounded by the 1e30 marker: λa = 0.25 exactly.
  Prob p = single_contact(Vector3d(0.3, -0.2, -1), 1.0);
  p.lo = VectorXd::Constant(1, -1e30);
  p.hi = VectorXd::Constant(1, 0.25);
  const CliRun r = solve(p, " --settings '" + write("tight.yaml", kTight) + "'");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  EXPECT_EQ(r.err, "");
  const Res res = parse(p, r);
  expect_single_contact(res, p, Vector3d(-0.3, 0.2, 1), Vector3d::Zero(), "stick");
  EXPECT_EQ(res.la[0], 0.25);
}

TEST_F(CliSolve, BlockThatMustSlide) {
  // ‖g_T‖ = 2 > μ = 0.5: sliding along d = g_T/‖g_T‖ = (0.6, −0.8) at speed ‖g_T‖ − μ λ_N = 1.5
  // with λ_N = −g_N = 1 and λ_T = −μ λ_N d.
  const Prob p = single_contact(Vector3d(1.2, -1.6, -1), 0.5);
  const CliRun r = solve(p, " --settings '" + write("tight.yaml", kTight) + "'");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const Res res = parse(p, r);
  expect_single_contact(res, p, Vector3d(-0.3, 0.4, 1), Vector3d(0.9, -1.2, 0), "slide");
}

TEST_F(CliSolve, BlockThatMustLiftOff) {
  // Separating (g_N > 0): λ = 0, σ = g. No optional keys: weights and references default to zero
  // and the actuator is unbounded.
  Prob p = single_contact(Vector3d(0.4, 0.1, 0.5), 0.7);
  p.Wa = p.ra = p.Wc = p.rc = VectorXd();
  const CliRun r = solve(p, " --settings '" + write("tight.yaml", kTight) + "'");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const Res res = parse(p, r);
  expect_single_contact(res, p, Vector3d::Zero(), Vector3d(0.4, 0.1, 0.5), "break");
  EXPECT_EQ(res.lc, Vector3d::Zero());  // the breaking copy is exactly zero
  EXPECT_NEAR(res.la[0], 0.64, 1e-9);   // −A·b / ‖A‖² = 0.8 / 1.25
}

// A generic problem: 3 actuators, 2 contacts, 4 task rows, C and D full (D = MMᵀ + 0.1 I), fixed
// pseudo-random numbers (mt19937's output is specified by the standard).
Prob generic() {
  std::mt19937 gen(7);
  const auto u = [&] { return 2.0 * (double(gen()) / 4294967296.0) - 1.0; };
  const auto fill = [&](Eigen::Index r, Eigen::Index c) {
    MatrixXd M(r, c);
    for (Eigen::Index i = 0; i < r; ++i)
      for (Eigen::Index k = 0; k < c; ++k) M(i, k) = u();
    return M;
  };
  Prob p;
  p.A = fill(4, 3);
  p.B = fill(4, 6);
  p.b = 2 * fill(4, 1);
  p.C = fill(6, 3);
  const MatrixXd M = fill(6, 6), D = M * M.transpose();
  p.D = 0.5 * (D + D.transpose()) + 0.1 * MatrixXd::Identity(6, 6);  // exactly symmetric
  p.g = fill(6, 1);
  p.g[2] = -1;  // both contacts approach
  p.g[5] = -0.5;
  p.mu = (VectorXd(2) << 0.6, 0.9).finished();
  p.Wa = VectorXd::Constant(3, 0.05);
  p.ra = fill(3, 1);
  p.Wc = VectorXd::Constant(6, 0.01);
  p.rc = VectorXd::Zero(6);
  return p;
}

TEST_F(CliSolve, GenericProblemIsConsistent) {
  const Prob p = generic();
  const CliRun r = solve(p);
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const Res res = parse(p, r);
  EXPECT_EQ(res.j["status"], "solved");
  EXPECT_LE(res.j["complementarity"].get<double>(), 1e-6);
  EXPECT_LE(res.j["primal_residual"].get<double>(), 1e-6);
  EXPECT_GE(res.j["iterations_inner"].get<int>(), 2);
  EXPECT_GE(res.j["iterations_outer"].get<int>(), 1);
  EXPECT_GT(res.j["solve_time_us"].get<double>(), 0);
  for (Eigen::Index c = 0; c < p.nc(); ++c) {
    const std::string& m = res.modes[std::size_t(c)];
    if (m == "break") {
      EXPECT_EQ(res.lc.segment<3>(3 * c), Vector3d::Zero());
    }
    if (m == "stick") {
      EXPECT_LE(res.sigma.segment<3>(3 * c).norm(), 1e-6);
    }
    if (m == "slide") {
      EXPECT_LE(std::abs(res.sigma[3 * c + 2]), 1e-6);
    }
  }
  // Without --json the same result is printed as "key: value" lines.
  const CliRun t = run("--problem '" + write_json("problem.json", to_json(p)) + "'");
  EXPECT_EQ(t.code, 0);
  EXPECT_THAT(t.out, testing::StartsWith("status: \"solved\"\nlambda_a: ["));
}

TEST_F(CliSolve, BoxIsHonouredAndHugeBoundsMeanUnbounded) {
  Prob p = generic();
  const Res free = parse(p, solve(p));
  ASSERT_EQ(free.j["status"], "solved");
  // ±1e30 is read as unbounded: bit-identical to leaving the keys out.
  p.lo = VectorXd::Constant(3, -1e30);
  p.hi = VectorXd::Constant(3, 1e30);
  const Res marked = parse(p, solve(p));
  EXPECT_EQ(marked.la, free.la);
  EXPECT_EQ(marked.lc, free.lc);
  EXPECT_EQ(marked.j["objective"], free.j["objective"]);
  // A box that cuts the free optimum of every actuator: the result lies in it, and the optimum
  // costs more than without it.
  for (Eigen::Index i = 0; i < 3; ++i) {
    const double half = 0.5 * std::abs(free.la[i]);
    ASSERT_GT(half, 1e-3) << "actuator " << i << " is not cut by the box";
    p.lo[i] = free.la[i] > 0 ? -1e30 : free.la[i] + half;
    p.hi[i] = free.la[i] > 0 ? free.la[i] - half : 1e30;
  }
  const CliRun r = solve(p);
  ASSERT_EQ(r.code, 0) << r.err;
  const Res boxed = parse(p, r);  // checks lo ≤ λa ≤ hi exactly
  EXPECT_EQ(boxed.j["status"], "solved");
  EXPECT_GT(boxed.j["objective"].get<double>(), free.j["objective"].get<double>());
}

TEST_F(CliSolve, SettingsFileIsHonoured) {
  const Prob p = generic();
  const CliRun r = solve(p, " --settings '" + write("s.yaml", "max_iter: 1\n") + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_EQ(r.err, "ciid solve: max_iterations\n");
  const Res res = parse(p, r);  // still a full, consistent result
  EXPECT_EQ(res.j["status"], "max_iterations");
  EXPECT_EQ(res.j["iterations_inner"], 1);

  // The tolerances are read: with the ALM alone (the polish would end both on the same piece) a
  // tight one costs more iterations than a loose one.
  const Res loose = parse(
      p, solve(p, " --settings '" + write("l.yaml", "polish: false\neps_abs: 1e-4\neps_rel: 1e-4\n") + "'"));
  const Res tight =
      parse(p, solve(p, " --settings '" + write("t.yaml", std::string("polish: false\n") + kTight) + "'"));
  EXPECT_EQ(loose.j["status"], "solved");
  EXPECT_EQ(tight.j["status"], "solved");
  EXPECT_LT(loose.j["iterations_inner"].get<int>(), tight.j["iterations_inner"].get<int>());
}

// Each malformed input: exit 2, nothing on stdout, and the stderr line names the file and the key.
struct Broken {
  std::string what;
  std::function<void(json&)> edit;
  std::string message;  // expected after "ciid: <file>: "
};

TEST_F(CliSolve, MalformedProblemFilesAreRejectedNamingTheKey) {
  const std::vector<Broken> cases = {
      {"missing key", [](json& j) { j.erase("D"); }, "D: missing"},
      {"missing size", [](json& j) { j.erase("nc"); }, "nc: missing"},
      {"size not an integer", [](json& j) { j["na"] = 1.5; }, "na: expected a non-negative integer"},
      {"negative size", [](json& j) { j["nc"] = -1; }, "nc: expected a non-negative integer"},
      {"wrong row count", [](json& j) { j["D"].erase(2); }, "D: expected 6 rows, got 5"},
      {"wrong column count", [](json& j) { j["B"][1].erase(0); }, "B[1]: expected 6 values, got 5"},
      {"A and B rows differ", [](json& j) { j["B"].erase(0); }, "B: expected 4 rows, got 3"},
      {"matrix not an array", [](json& j) { j["C"] = 3; }, "C: expected an array of rows"},
      {"vector wrong length", [](json& j) { j["mu"] = json::array({0.5}); }, "mu: expected 2 values, got 1"},
      {"non-numeric entry", [](json& j) { j["C"][0][2] = "x"; }, "C[0][2]: expected a number, got string"},
      {"null entry", [](json& j) { j["g"][4] = nullptr; }, "g[4]: expected a number, got null"},
      {"boolean entry", [](json& j) { j["b"][0] = true; }, "b[0]: expected a number, got boolean"},
      {"unknown key", [](json& j) { j["frction"] = 1; }, "frction: unknown key"},
      {"negative friction", [](json& j) { j["mu"][1] = -0.1; }, "mu[1]: friction must be >= 0"},
      {"D not symmetric", [](json& j) { j["D"][0][1] = j["D"][0][1].get<double>() + 0.1; },
       "D: must be symmetric"},
      {"empty box",
       [](json& j) {
         j["lambda_a_min"] = json::array({0, 1, 0});
         j["lambda_a_max"] = json::array({0, 0.5, 0});
       },
       "lambda_a_min[1]: greater than lambda_a_max"},
      {"negative weight", [](json& j) { j["Wc"][3] = -1; }, "Wc[3]: weights must be >= 0"},
      {"optional key wrong length",
       [](json& j) {
         j["lambda_a_ref"] = json::array({1, 2});
       },
       "lambda_a_ref: expected 3 values, got 2"},
  };
  for (const Broken& c : cases) {
    SCOPED_TRACE(c.what);
    json j = to_json(generic());
    c.edit(j);
    const std::string file = write_json("bad.json", j);
    const CliRun r = run("--json --problem '" + file + "'");
    EXPECT_EQ(r.code, 2);
    EXPECT_EQ(r.out, "");
    EXPECT_EQ(r.err, "ciid: " + file + ": " + c.message + "\n");
  }
}

TEST_F(CliSolve, NoActuatorsNoTaskRows) {
  // na = 0, m = 0: empty matrices are read; the NCP alone fixes λc = −g (stick), objective 0.
  const std::string file = write("p.json", std::string(R"({"na": 0, "nc": 1, "A": [], "B": [], "b": [],
      "C": [[], [], []], "D": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "g": [0.1, 0, -1], "mu": [0.5]})"));
  const CliRun r = run("--json --problem '" + file + "' --settings '" + write("t.yaml", kTight) + "'");
  ASSERT_EQ(r.code, 0) << r.out << r.err;
  const json j = json::parse(r.out);
  EXPECT_EQ(j["status"], "solved");
  EXPECT_EQ(j["lambda_a"], json::array());
  EXPECT_EQ(j["modes"], json::array({"stick"}));
  EXPECT_EQ(j["objective"], 0);
  const VectorXd lc = vec(j["lambda_c"]);
  ASSERT_EQ(lc.size(), 3);
  EXPECT_NEAR(lc[0], -0.1, 1e-9);
  EXPECT_NEAR(lc[1], 0, 1e-9);
  EXPECT_NEAR(lc[2], 1, 1e-9);
}

// A problem the daemon dumped (controller.dump_problems) carries a "meta" object: the text output
// adds what the daemon's solve did; --json keeps the result's keys only (parse() checks them).
TEST_F(CliSolve, ADumpedProblemPrintsWhatTheDaemonsSolveDid) {
  const std::string problem = R"({"na": 0, "nc": 1, "A": [], "B": [], "b": [],
      "C": [[], [], []], "D": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "g": [0.1, 0, -1], "mu": [0.5],
      "meta": {"tick": 4711, "time_ns": 4711000000, "status": "max_iterations", "iterations_inner": 2000,
               "primal_residual": 1e-3, "dual_residual": 2e-3, "complementarity": 1e-4,
               "solve_time_us": 5000, "warm_started": true}})";
  const std::string file = write("dump.json", problem);
  const CliRun text = run("--problem '" + file + "'");
  ASSERT_EQ(text.code, 0) << text.out << text.err;
  EXPECT_THAT(text.out, testing::HasSubstr("status: \"solved\""));
  EXPECT_THAT(text.out, testing::HasSubstr(
                            "recorded: tick 4711, status max_iterations, iterations_inner 2000, warm-started "
                            "(this replay is cold)"));
  const CliRun js = run("--json --problem '" + file + "'");
  ASSERT_EQ(js.code, 0) << js.err;
  const json j = json::parse(js.out);
  EXPECT_FALSE(j.contains("meta"));
  EXPECT_FALSE(j.contains("recorded"));
  // Without meta, no such line.
  const std::string plain = write("plain.json", problem.substr(0, problem.find(",\n      \"meta\"")) + "}");
  const CliRun bare = run("--problem '" + plain + "'");
  ASSERT_EQ(bare.code, 0) << bare.out << bare.err;
  EXPECT_THAT(bare.out, testing::Not(testing::HasSubstr("recorded:")));
}

TEST_F(CliSolve, NoContactsIsABoxedLeastSquares) {
  // nc = 0: min ½‖λa + b‖² with λa,1 ≤ 0.5, i.e. the clamp of −b = (2, 1) into the box, objective
  // ½ (2 − 0.5)² = 1.125; no contacts, so empty impulses, velocities and modes.
  const std::string file = write("n.json", std::string(R"({"na": 2, "nc": 0, "A": [[1, 0], [0, 1]],
      "B": [[], []], "b": [-2, -1], "C": [], "D": [], "g": [], "mu": [], "lambda_a_max": [0.5, 1e30]})"));
  for (const char* settings : {"", "polish: false\n"}) {
    SCOPED_TRACE(settings);
    const CliRun r = run("--json --problem '" + file + "' --settings '" +
                         write("n.yaml", std::string(kTight) + settings) + "'");
    ASSERT_EQ(r.code, 0) << r.out << r.err;
    const json j = json::parse(r.out);
    EXPECT_EQ(j["status"], "solved");
    EXPECT_EQ(j["lambda_a"][0], 0.5);
    EXPECT_NEAR(j["lambda_a"][1].get<double>(), 1.0, 1e-9);
    EXPECT_EQ(j["lambda_c"], json::array());
    EXPECT_EQ(j["sigma"], json::array());
    EXPECT_EQ(j["modes"], json::array());
    EXPECT_NEAR(j["objective"].get<double>(), 1.125, 1e-9);
    EXPECT_EQ(j["complementarity"], 0);
  }
}

TEST_F(CliSolve, DegenerateFilesAreRejectedNamingTheKey) {
  const auto check = [&](const std::string& text, const std::string& message) {
    SCOPED_TRACE(text);
    const std::string file = write("d.json", text);
    const CliRun r = run("--json --problem '" + file + "'");
    EXPECT_EQ(r.code, 2);
    EXPECT_EQ(r.out, "");
    EXPECT_THAT(r.err, testing::StartsWith("ciid: " + file + ": " + message));
  };
  // A number beyond double range: the JSON reader's own error, with the key it was reading.
  check(
      R"({"na": 0, "nc": 1, "A": [], "B": [], "b": [], "C": [[], [], []], "D": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
        "g": [0, 0, 1e400], "mu": [0.5]})",
      "not valid JSON (at or after key 'g')");
  // Sizes no file could need without holding the numbers (m = 0, nc = 0): refused, not bad_alloc.
  check(R"({"na": 100000000000, "nc": 0, "A": [], "B": [], "b": [], "C": [], "D": [], "g": [], "mu": []})",
        "na: too large (at most 1000)");
  // A directory is neither a problem nor a settings file (it used to give a stream error).
  const CliRun r = run("--problem '" + dir_.string() + "'");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err, "ciid: " + dir_.string() + ": is a directory, not a problem file\n");
  const CliRun s =
      run("--problem '" + write_json("p.json", to_json(generic())) + "' --settings '" + dir_.string() + "'");
  EXPECT_EQ(s.code, 2);
  EXPECT_EQ(s.out, "");
  EXPECT_EQ(s.err, "ciid: " + dir_.string() + ": is a directory, not a settings file\n");
}

TEST_F(CliSolve, UnreadableFilesAreRejectedNamingTheFile) {
  const std::string good = write_json("good.json", to_json(generic()));
  const std::string missing = (dir_ / "nope.json").string();
  const struct {
    std::string args, file, message;
  } cases[] = {
      {"--problem '" + missing + "'", missing, "cannot open file"},
      {"--problem '" + write("text.json", std::string("{\"na\": 1,")) + "'", (dir_ / "text.json").string(),
       "not valid JSON"},
      {"--problem '" + write("arr.json", std::string("[1, 2]")) + "'", (dir_ / "arr.json").string(),
       "expected a JSON object"},
      {"--problem '" + good + "' --settings '" + missing + "'", missing, "cannot open file"},
      {"--problem '" + good + "' --settings '" + write("u.yaml", std::string("max_iters: 3\n")) + "'",
       (dir_ / "u.yaml").string(), "max_iters: unknown setting"},
      {"--problem '" + good + "' --settings '" + write("n.yaml", std::string("eps_abs: tiny\n")) + "'",
       (dir_ / "n.yaml").string(), "eps_abs: expected a number"},
      {"--problem '" + good + "' --settings '" + write("z.yaml", std::string("max_iter: 0\n")) + "'",
       (dir_ / "z.yaml").string(), "max_iter: must be > 0"},
      {"--problem '" + good + "' --settings '" + write("y.yaml", std::string("max_iter: [1\n")) + "'",
       (dir_ / "y.yaml").string(), "line 2: YAML syntax error: end of sequence flow not found"},
      {"--problem '" + good + "' --settings '" +
           write("e.yaml", std::string("polish: false\nexplore_cold: true\n")) + "'",
       (dir_ / "e.yaml").string(), "explore_cold: the neighbourhood search needs polish: true"},
      {"--problem '" + good + "' --settings '" + write("p.yaml", std::string("polish: maybe\n")) + "'",
       (dir_ / "p.yaml").string(), "polish: expected true or false"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.args);
    const CliRun r = run("--json " + c.args);
    EXPECT_EQ(r.code, 2);
    EXPECT_EQ(r.out, "");
    EXPECT_THAT(r.err, testing::StartsWith("ciid: " + c.file + ": " + c.message));
  }
  const CliRun r = run("--json");  // no --problem at all
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(r.out, "");
  EXPECT_THAT(r.err, HasSubstr("--problem is required"));
}

}  // namespace
}  // namespace ciid::test
