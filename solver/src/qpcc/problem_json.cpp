#include "ciid/qpcc/problem_json.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <ostream>

#include "ciid/common/config_error.hpp"

namespace ciid::qpcc {

namespace {

using nlohmann::json;

constexpr double kUnbounded = 1e30;
constexpr long long kMaxSize = 1000;

struct Reader {
  std::string file;
  const json& root;

  const json& need(const std::string& key) const {
    if (!root.contains(key)) throw ConfigError(file, key, "missing");
    return root.at(key);
  }
  double number(const json& v, const std::string& key) const {
    if (!v.is_number()) throw ConfigError(file, key, "expected a number, got " + std::string(v.type_name()));
    const double x = v.get<double>();
    if (!std::isfinite(x)) throw ConfigError(file, key, "not a finite number");
    return x;
  }
  Eigen::Index size(const std::string& key) const {
    const json& v = need(key);
    if (!v.is_number_integer() || v.get<long long>() < 0)
      throw ConfigError(file, key, "expected a non-negative integer");
    // With no task rows and no contacts a file can declare any na without holding na numbers; the
    // workspace is (na + 3nc)² and would exhaust memory. Real robots are far below this cap.
    if (v.get<long long>() > kMaxSize)
      throw ConfigError(file, key, "too large (at most " + std::to_string(kMaxSize) + ")");
    return static_cast<Eigen::Index>(v.get<long long>());
  }
  Eigen::VectorXd vector(const std::string& key, Eigen::Index n) const {
    return vector_of(need(key), key, n);
  }
  Eigen::VectorXd vector_of(const json& v, const std::string& key, Eigen::Index n) const {
    if (!v.is_array()) throw ConfigError(file, key, "expected an array of " + std::to_string(n) + " numbers");
    if (static_cast<Eigen::Index>(v.size()) != n)
      throw ConfigError(file, key,
                        "expected " + std::to_string(n) + " values, got " + std::to_string(v.size()));
    Eigen::VectorXd out(n);
    for (Eigen::Index i = 0; i < n; ++i)
      out[i] = number(v[static_cast<std::size_t>(i)], key + "[" + std::to_string(i) + "]");
    return out;
  }
  // Matrix as an array of rows; rows < 0 means "any number of rows".
  Eigen::MatrixXd matrix(const std::string& key, Eigen::Index rows, Eigen::Index cols) const {
    const json& v = need(key);
    if (!v.is_array()) throw ConfigError(file, key, "expected an array of rows");
    if (rows >= 0 && static_cast<Eigen::Index>(v.size()) != rows)
      throw ConfigError(file, key,
                        "expected " + std::to_string(rows) + " rows, got " + std::to_string(v.size()));
    Eigen::MatrixXd out(static_cast<Eigen::Index>(v.size()), cols);
    for (Eigen::Index r = 0; r < out.rows(); ++r)
      out.row(r) =
          vector_of(v[static_cast<std::size_t>(r)], key + "[" + std::to_string(r) + "]", cols).transpose();
    return out;
  }
};

ProblemMeta read_meta(const json& m, const std::string& file) {
  if (!m.is_object()) throw ConfigError(file, "meta", "expected an object");
  ProblemMeta out;
  const auto integer = [&](const std::string& key, const json& v, bool non_negative) {
    // nlohmann reads a non-negative integer as unsigned, a negative one as signed.
    if (!v.is_number_integer() || (non_negative && !v.is_number_unsigned()))
      throw ConfigError(file, "meta." + key,
                        non_negative ? "expected a non-negative integer" : "expected an integer");
  };
  // null: the writer's number was not finite (e.g. the residuals of a numerical failure).
  const auto real = [&](const std::string& key, const json& v) {
    if (v.is_null()) return std::numeric_limits<double>::quiet_NaN();
    if (!v.is_number())
      throw ConfigError(file, "meta." + key, "expected a number or null, got " + std::string(v.type_name()));
    return v.get<double>();
  };
  for (const auto& [key, v] : m.items()) {
    if (key == "tick") {
      integer(key, v, true);
      out.tick = v.get<std::uint64_t>();
    } else if (key == "time_ns") {
      integer(key, v, false);
      if (v.is_number_unsigned() && v.get<std::uint64_t>() > std::numeric_limits<std::int64_t>::max())
        throw ConfigError(file, "meta.time_ns", "out of range");
      out.time_ns = v.get<std::int64_t>();
    } else if (key == "status") {
      bool found = false;
      std::string names;
      for (const Status s : {Status::NotRun, Status::Solved, Status::MaxIterations, Status::TimeLimit,
                             Status::NumericalFailure, Status::InvalidInput}) {
        names += std::string(names.empty() ? "" : ", ") + to_string(s);
        if (v.is_string() && v.get<std::string>() == to_string(s)) {
          out.status = s;
          found = true;
        }
      }
      if (!found) throw ConfigError(file, "meta.status", "expected one of " + names);
    } else if (key == "iterations_inner") {
      integer(key, v, true);
      if (v.get<std::uint64_t>() > static_cast<std::uint64_t>(std::numeric_limits<int>::max()))
        throw ConfigError(file, "meta.iterations_inner", "out of range");
      out.iterations_inner = v.get<int>();
    } else if (key == "primal_residual") {
      out.primal_residual = real(key, v);
    } else if (key == "dual_residual") {
      out.dual_residual = real(key, v);
    } else if (key == "complementarity") {
      out.complementarity = real(key, v);
    } else if (key == "solve_time_us") {
      out.solve_time_us = real(key, v);
    } else if (key == "warm_started") {
      if (!v.is_boolean()) throw ConfigError(file, "meta.warm_started", "expected true or false");
      out.warm_started = v.get<bool>();
    } else {
      throw ConfigError(file, "meta." + key,
                        "unknown key (allowed: tick, time_ns, status, iterations_inner, primal_residual, "
                        "dual_residual, complementarity, solve_time_us, warm_started)");
    }
  }
  return out;
}

// 17 significant digits: strtod gives back the same double. "-0" would read as the integer 0.
void put(std::ostream& out, double x) {
  if (!std::isfinite(x)) {
    out << "null";
    return;
  }
  if (x == 0.0 && std::signbit(x)) {
    out << "-0.0";
    return;
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  out << buf;
}

void put_bound(std::ostream& out, double x) {
  if (std::isinf(x))
    out << (x < 0 ? "-1e30" : "1e30");  // the reader's unbounded marker (JSON has no infinity)
  else
    put(out, x);
}

template <class Vec>
void put_vector(std::ostream& out, const Vec& v, bool bound = false) {
  out << "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (i) out << ",";
    bound ? put_bound(out, v[i]) : put(out, v[i]);
  }
  out << "]";
}

void put_matrix(std::ostream& out, const Eigen::MatrixXd& m) {
  out << "[";
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    out << (r ? ",\n  " : "\n  ");
    put_vector(out, m.row(r));
  }
  out << (m.rows() ? "\n]" : "]");
}

}  // namespace

Problem read_problem_json(const std::string& path, std::optional<ProblemMeta>* meta) {
  if (std::filesystem::is_directory(path)) throw ConfigError(path, "", "is a directory, not a problem file");
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "", "cannot open file");
  return read_problem_json(in, path, meta);
}

Problem read_problem_json(std::istream& in, const std::string& path, std::optional<ProblemMeta>* meta) {
  json root;
  // The parser knows no key when it fails; the last key it read points the user to the spot.
  std::string last_key;
  const json::parser_callback_t track = [&last_key](int depth, json::parse_event_t event, json& parsed) {
    if (depth == 1 && event == json::parse_event_t::key) last_key = parsed.get<std::string>();
    return true;
  };
  try {
    root = json::parse(in, track);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for e.g. 1e400
    throw ConfigError(path, "",
                      "not valid JSON" +
                          (last_key.empty() ? std::string() : " (at or after key '" + last_key + "')") +
                          ": " + e.what());
  }
  if (!root.is_object()) throw ConfigError(path, "", "expected a JSON object");
  const Reader rd{path, root};
  const Eigen::Index na = rd.size("na"), nc = rd.size("nc"), n3 = 3 * nc;
  const Eigen::MatrixXd A = rd.matrix("A", -1, na);
  const Eigen::Index m = A.rows();
  Problem p(Dims{na, nc, m});
  p.A = A;
  p.B = rd.matrix("B", m, n3);
  p.b = rd.vector("b", m);
  p.C = rd.matrix("C", n3, na);
  p.D = rd.matrix("D", n3, n3);
  p.g = rd.vector("g", n3);
  p.mu = rd.vector("mu", nc);
  for (Eigen::Index i = 0; i < nc; ++i)
    if (p.mu[i] < 0) throw ConfigError(path, "mu[" + std::to_string(i) + "]", "friction must be >= 0");
  if (n3 > 0 && (p.D - p.D.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1 + p.D.cwiseAbs().maxCoeff()))
    throw ConfigError(path, "D", "must be symmetric");
  const auto optional = [&](const char* key, Eigen::VectorXd& dst, Eigen::Index n) {
    if (root.contains(key)) dst = rd.vector(key, n);
  };
  optional("lambda_a_min", p.lambda_a_min, na);
  optional("lambda_a_max", p.lambda_a_max, na);
  for (Eigen::Index i = 0; i < na; ++i) {
    if (p.lambda_a_min[i] <= -kUnbounded) p.lambda_a_min[i] = -std::numeric_limits<double>::infinity();
    if (p.lambda_a_max[i] >= kUnbounded) p.lambda_a_max[i] = std::numeric_limits<double>::infinity();
    if (p.lambda_a_min[i] > p.lambda_a_max[i])
      throw ConfigError(path, "lambda_a_min[" + std::to_string(i) + "]", "greater than lambda_a_max");
  }
  optional("Wa", p.Wa, na);
  optional("lambda_a_ref", p.lambda_a_ref, na);
  optional("Wc", p.Wc, n3);
  optional("lambda_c_ref", p.lambda_c_ref, n3);
  for (Eigen::Index i = 0; i < na; ++i)
    if (p.Wa[i] < 0) throw ConfigError(path, "Wa[" + std::to_string(i) + "]", "weights must be >= 0");
  for (Eigen::Index i = 0; i < n3; ++i)
    if (p.Wc[i] < 0) throw ConfigError(path, "Wc[" + std::to_string(i) + "]", "weights must be >= 0");
  for (const auto& [key, value] : root.items()) {
    static const char* known[] = {"na",
                                  "nc",
                                  "A",
                                  "B",
                                  "b",
                                  "C",
                                  "D",
                                  "g",
                                  "mu",
                                  "lambda_a_min",
                                  "lambda_a_max",
                                  "Wa",
                                  "lambda_a_ref",
                                  "Wc",
                                  "lambda_c_ref",
                                  "meta"};
    bool ok = false;
    for (const char* k : known) ok |= key == k;
    if (!ok) throw ConfigError(path, key, "unknown key");
    (void)value;
  }
  // Checked even when the caller does not ask for it: a malformed meta is a malformed file.
  std::optional<ProblemMeta> mt;
  if (root.contains("meta")) mt = read_meta(root.at("meta"), path);
  if (meta != nullptr) *meta = mt;
  return p;
}

void write_problem_json(std::ostream& out, const Problem& p, const ProblemMeta* meta) {
  const Dims d = p.dims();
  out << "{\"na\": " << d.na << ", \"nc\": " << d.nc << ",\n";
  const auto mat = [&](const char* key, const Eigen::MatrixXd& m) {
    out << "\"" << key << "\": ";
    put_matrix(out, m);
    out << ",\n";
  };
  const auto vec = [&](const char* key, const Eigen::VectorXd& v, bool bound = false) {
    out << "\"" << key << "\": ";
    put_vector(out, v, bound);
  };
  mat("A", p.A);
  mat("B", p.B);
  vec("b", p.b);
  out << ",\n";
  mat("C", p.C);
  mat("D", p.D);
  vec("g", p.g);
  out << ",\n";
  vec("mu", p.mu);
  out << ",\n";
  vec("lambda_a_min", p.lambda_a_min, true);
  out << ",\n";
  vec("lambda_a_max", p.lambda_a_max, true);
  out << ",\n";
  vec("Wa", p.Wa);
  out << ",\n";
  vec("lambda_a_ref", p.lambda_a_ref);
  out << ",\n";
  vec("Wc", p.Wc);
  out << ",\n";
  vec("lambda_c_ref", p.lambda_c_ref);
  if (meta != nullptr) {
    const ProblemMeta& m = *meta;
    out << ",\n\"meta\": {\"tick\": " << m.tick << ", \"time_ns\": " << m.time_ns << ", \"status\": \""
        << to_string(m.status) << "\", \"iterations_inner\": " << m.iterations_inner
        << ",\n  \"primal_residual\": ";
    put(out, m.primal_residual);
    out << ", \"dual_residual\": ";
    put(out, m.dual_residual);
    out << ", \"complementarity\": ";
    put(out, m.complementarity);
    out << ", \"solve_time_us\": ";
    put(out, m.solve_time_us);
    out << ", \"warm_started\": " << (m.warm_started ? "true" : "false") << "}";
  }
  out << "\n}\n";
}

}  // namespace ciid::qpcc
