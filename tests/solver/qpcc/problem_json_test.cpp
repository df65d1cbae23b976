// qpcc::write_problem_json / read_problem_json: a written problem reads back bit for bit (random
// problems with infinite bounds, zero weights, no contacts, no task rows, awkward doubles), solves
// to the same result, and its "meta" comes back; malformed meta is rejected naming the key.
#include "ciid/qpcc/problem_json.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <sstream>
#include <string>

#include "ciid/common/config_error.hpp"
#include "qpcc_test_utils.hpp"

namespace {

using namespace ciid::qpcc;
using ciid::ConfigError;
using Eigen::Index;
using testing::HasSubstr;

constexpr double kInf = std::numeric_limits<double>::infinity();

// Bitwise equality, so -0.0 vs 0.0 and the last bit of every double count.
::testing::AssertionResult same_bits(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const char* what) {
  if (a.rows() != b.rows() || a.cols() != b.cols())
    return ::testing::AssertionFailure()
           << what << ": " << a.rows() << "x" << a.cols() << " vs " << b.rows() << "x" << b.cols();
  for (Index i = 0; i < a.size(); ++i)
    if (std::bit_cast<std::uint64_t>(a.data()[i]) != std::bit_cast<std::uint64_t>(b.data()[i]))
      return ::testing::AssertionFailure()
             << what << "[" << i << "]: " << a.data()[i] << " vs " << b.data()[i];
  return ::testing::AssertionSuccess();
}

void expect_same(const Problem& a, const Problem& b) {
  EXPECT_EQ(a.dims(), b.dims());
  EXPECT_TRUE(same_bits(a.A, b.A, "A"));
  EXPECT_TRUE(same_bits(a.B, b.B, "B"));
  EXPECT_TRUE(same_bits(a.b, b.b, "b"));
  EXPECT_TRUE(same_bits(a.C, b.C, "C"));
  EXPECT_TRUE(same_bits(a.D, b.D, "D"));
  EXPECT_TRUE(same_bits(a.g, b.g, "g"));
  EXPECT_TRUE(same_bits(a.mu, b.mu, "mu"));
  EXPECT_TRUE(same_bits(a.lambda_a_min, b.lambda_a_min, "lambda_a_min"));
  EXPECT_TRUE(same_bits(a.lambda_a_max, b.lambda_a_max, "lambda_a_max"));
  EXPECT_TRUE(same_bits(a.Wa, b.Wa, "Wa"));
  EXPECT_TRUE(same_bits(a.lambda_a_ref, b.lambda_a_ref, "lambda_a_ref"));
  EXPECT_TRUE(same_bits(a.Wc, b.Wc, "Wc"));
  EXPECT_TRUE(same_bits(a.lambda_c_ref, b.lambda_c_ref, "lambda_c_ref"));
}

Problem round_trip(const Problem& p, const ProblemMeta* meta = nullptr,
                   std::optional<ProblemMeta>* out = nullptr) {
  std::stringstream ss;
  write_problem_json(ss, p, meta);
  return read_problem_json(ss, "mem.json", out);
}

// A random problem whose numbers are hard to print: every magnitude from 1e-300 to 1e300, -0.0,
// subnormals, one ulp off round numbers; some bounds infinite, some weights zero.
Problem awkward_problem(std::mt19937& rng, Index na, Index nc, Index m) {
  Problem p = test::random_problem(rng, na, nc, m, true);
  std::uniform_int_distribution<int> pick(0, 9), expo(-300, 300);
  std::normal_distribution<double> N(0, 1);
  const auto odd = [&](double x) {
    switch (pick(rng)) {
      case 0:
        return -0.0;
      case 1:
        return 4.9406564584124654e-324 * (1 + pick(rng));  // subnormal
      case 2:
        return std::nextafter(1.0, 2.0);
      case 3:
        return N(rng) * std::pow(10.0, expo(rng));
      default:
        return x;
    }
  };
  for (Eigen::MatrixXd* M : {&p.A, &p.B, &p.C})
    for (Index i = 0; i < M->size(); ++i) M->data()[i] = odd(M->data()[i]);
  for (Eigen::VectorXd* v : {&p.b, &p.g, &p.lambda_a_ref, &p.lambda_c_ref})
    for (Index i = 0; i < v->size(); ++i) (*v)[i] = odd((*v)[i]);
  // D keeps exact symmetry (the reader checks it): mirror the upper triangle.
  for (Index i = 0; i < p.D.rows(); ++i)
    for (Index j = i + 1; j < p.D.cols(); ++j) p.D(j, i) = p.D(i, j);
  for (Index i = 0; i < na; ++i) {
    if (pick(rng) < 3) p.lambda_a_min[i] = -kInf;
    if (pick(rng) < 3) p.lambda_a_max[i] = kInf;
    if (pick(rng) < 3) p.Wa[i] = 0.0;
  }
  for (Index i = 0; i < 3 * nc; ++i)
    if (pick(rng) < 3) p.Wc[i] = 0.0;
  if (nc > 0) p.mu[0] = 0.0;
  return p;
}

TEST(QpccProblemJson, RandomProblemsRoundTripBitExact) {
  std::mt19937 rng(7);
  const Dims dims[] = {{4, 2, 6}, {12, 4, 30}, {3, 0, 5}, {5, 3, 0}, {0, 2, 3}, {2, 0, 0}, {0, 0, 0}};
  for (const Dims& d : dims)
    for (int rep = 0; rep < 20; ++rep) {
      SCOPED_TRACE(testing::Message() << "na " << d.na << " nc " << d.nc << " m " << d.m << " rep " << rep);
      const Problem p = awkward_problem(rng, d.na, d.nc, d.m);
      expect_same(round_trip(p), p);
    }
  // Every bound infinite: the file says ±1e30, the reader's unbounded marker.
  Problem p(Dims{3, 1, 2});
  std::stringstream ss;
  write_problem_json(ss, p);
  EXPECT_THAT(ss.str(), HasSubstr("\"lambda_a_min\": [-1e30,-1e30,-1e30]"));
  EXPECT_THAT(ss.str(), HasSubstr("\"lambda_a_max\": [1e30,1e30,1e30]"));
  expect_same(round_trip(p), p);
  EXPECT_EQ(round_trip(p).lambda_a_max[0], kInf);
}

TEST(QpccProblemJson, AWrittenProblemSolvesAsTheOriginal) {
  std::mt19937 rng(11);
  for (int rep = 0; rep < 10; ++rep) {
    SCOPED_TRACE(rep);
    Problem p = test::random_problem(rng, 6, 3, 9, rep % 2 == 0);
    if (rep % 3 == 0) p.lambda_a_max[1] = kInf;
    Solver a(p.dims()), b(p.dims());
    a.problem = p;
    b.problem = round_trip(p);
    const Status sa = a.solve(), sb = b.solve();
    EXPECT_EQ(sa, sb);
    EXPECT_EQ(a.results.status, b.results.status);
    // Bit for bit the same numbers, so the same (deterministic) solve.
    EXPECT_EQ(std::bit_cast<std::uint64_t>(a.results.objective),
              std::bit_cast<std::uint64_t>(b.results.objective));
    EXPECT_TRUE(same_bits(a.results.lambda_a, b.results.lambda_a, "lambda_a"));
    EXPECT_TRUE(same_bits(a.results.lambda_c, b.results.lambda_c, "lambda_c"));
  }
}

TEST(QpccProblemJson, MetaRoundTripsAndIsOptional) {
  std::mt19937 rng(3);
  const Problem p = test::random_problem(rng, 2, 1, 3, false);
  ProblemMeta m;
  m.tick = (std::uint64_t{1} << 63) + 5;
  m.time_ns = -123456789012345;
  m.status = Status::MaxIterations;
  m.iterations_inner = 3000;
  m.primal_residual = 1.0 / 3.0;
  m.dual_residual = std::numeric_limits<double>::quiet_NaN();  // written null
  m.complementarity = 0.0;
  m.solve_time_us = 5123.25;
  m.warm_started = true;
  std::optional<ProblemMeta> got;
  expect_same(round_trip(p, &m, &got), p);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->tick, m.tick);
  EXPECT_EQ(got->time_ns, m.time_ns);
  EXPECT_EQ(got->status, Status::MaxIterations);
  EXPECT_EQ(got->iterations_inner, 3000);
  EXPECT_EQ(got->primal_residual, m.primal_residual);
  EXPECT_TRUE(std::isnan(got->dual_residual));
  EXPECT_EQ(got->complementarity, 0.0);
  EXPECT_EQ(got->solve_time_us, m.solve_time_us);
  EXPECT_TRUE(got->warm_started);
  std::stringstream ss;
  write_problem_json(ss, p, &m);
  EXPECT_THAT(ss.str(), HasSubstr("\"status\": \"max_iterations\""));
  // Without meta: nullopt, even when the caller's optional held one.
  expect_same(round_trip(p, nullptr, &got), p);
  EXPECT_FALSE(got.has_value());
}

// A file with meta, with one of its entries replaced by `value` (JSON text).
std::string with_meta(const std::string& meta_json) {
  std::mt19937 rng(5);
  std::stringstream ss;
  write_problem_json(ss, test::random_problem(rng, 2, 1, 2, false));
  std::string s = ss.str();
  const auto end = s.rfind('}');
  return s.substr(0, end) + ",\"meta\": " + meta_json + "\n}\n";
}

TEST(QpccProblemJson, MalformedMetaIsRejectedNamingTheKey) {
  const std::pair<const char*, const char*> cases[] = {
      {"[1, 2]", "meta"},
      {"{\"status\": \"converged\"}", "meta.status"},
      {"{\"status\": 1}", "meta.status"},
      {"{\"tick\": -1}", "meta.tick"},
      {"{\"tick\": 1.5}", "meta.tick"},
      {"{\"time_ns\": \"now\"}", "meta.time_ns"},
      {"{\"iterations_inner\": -3}", "meta.iterations_inner"},
      {"{\"primal_residual\": \"small\"}", "meta.primal_residual"},
      {"{\"solve_time_us\": [1]}", "meta.solve_time_us"},
      {"{\"warm_started\": 1}", "meta.warm_started"},
      {"{\"warm_start\": true}", "meta.warm_start"},
  };
  for (const auto& [meta, key] : cases) {
    SCOPED_TRACE(meta);
    std::stringstream in(with_meta(meta));
    try {
      read_problem_json(in, "bad.json");  // checked even when nobody asks for the meta
      ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
      EXPECT_EQ(e.file(), "bad.json");
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_THAT(e.what(), HasSubstr(key));
    }
  }
  try {
    std::stringstream in(with_meta("{\"status\": \"converged\"}"));
    read_problem_json(in, "bad.json");
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("expected one of not_run, solved, max_iterations, time_limit"));
  }
  // A partial meta is fine: the rest keeps its defaults.
  std::stringstream ok(with_meta("{\"tick\": 42}"));
  std::optional<ProblemMeta> m;
  read_problem_json(ok, "ok.json", &m);
  ASSERT_TRUE(m.has_value());
  EXPECT_EQ(m->tick, 42u);
  EXPECT_EQ(m->status, Status::NotRun);
}

// A problem holding NaN is written (null, for a look at it) but does not replay: the reader names
// the entry.
TEST(QpccProblemJson, NonFiniteNumbersAreWrittenNullAndRejectedOnRead) {
  Problem p(Dims{2, 1, 2});
  p.A(1, 0) = std::numeric_limits<double>::quiet_NaN();
  std::stringstream ss;
  write_problem_json(ss, p);
  try {
    read_problem_json(ss, "nan.json");
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "A[1][0]");
    EXPECT_THAT(e.what(), HasSubstr("expected a number, got null"));
  }
}

// The controller's problems as the daemon writes them: the shipped data files read, and write back
// to the same numbers.
TEST(QpccProblemJson, TheGo2DataFilesReadAndWriteBack) {
  const std::string path = std::string(CIID_SOURCE_DIR) + "/tests/solver/qpcc/data/go2_pushed_t0373.json";
  const Problem p = read_problem_json(path);
  EXPECT_EQ(p.dims(), (Dims{12, 4, 30}));
  expect_same(round_trip(p), p);
}

}  // namespace
