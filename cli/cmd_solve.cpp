// `ciid solve --problem FILE.json [--settings FILE.yaml] [--json]`: solves one QPCC problem file and
// prints the result. Malformed input: ConfigError naming the file and key (exit 2). A solve that
// does not reach Status::Solved still prints its result, then exits 1.
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>

#include "ciid/common/config_error.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "ciid/qpcc/settings_yaml.hpp"
#include "command_registry.hpp"

namespace {

using ciid::ConfigError;
using nlohmann::json;
namespace qp = ciid::qpcc;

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

qp::Problem read_problem(const std::string& path) {
  if (std::filesystem::is_directory(path)) throw ConfigError(path, "", "is a directory, not a problem file");
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "", "cannot open file");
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
  qp::Problem p(qp::Dims{na, nc, m});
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
    static const char* known[] = {
        "na", "nc",           "A",  "B",           "b", "C", "D", "g", "mu", "lambda_a_min", "lambda_a_max",
        "Wa", "lambda_a_ref", "Wc", "lambda_c_ref"};
    bool ok = false;
    for (const char* k : known) ok |= key == k;
    if (!ok) throw ConfigError(path, key, "unknown key");
    (void)value;
  }
  return p;
}

qp::Settings read_settings(const std::string& path) {
  qp::Settings s;
  if (std::filesystem::is_directory(path)) throw ConfigError(path, "", "is a directory, not a settings file");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path, "", "cannot open file");
  } catch (const YAML::Exception& e) {
    throw ConfigError(path, "", std::string("not valid YAML: ") + e.what());
  }
  if (root.IsNull()) return s;
  qp::apply_settings_yaml(root, s, path, "");
  return s;
}

std::string num(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

std::string array(const Eigen::VectorXd& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v[i]);
  return s + "]";
}

void print(const qp::Results& r, bool as_json) {
  std::string modes = "[";
  for (std::size_t i = 0; i < r.modes.size(); ++i)
    modes += std::string(i ? ", " : "") + "\"" + qp::to_string(r.modes[i]) + "\"";
  modes += "]";
  const std::pair<const char*, std::string> fields[] = {
      {"status", std::string("\"") + qp::to_string(r.status) + "\""},
      {"lambda_a", array(r.lambda_a)},
      {"lambda_c", array(r.lambda_c)},
      {"sigma", array(r.sigma)},
      {"modes", modes},
      {"objective", num(r.objective)},
      {"primal_residual", num(r.primal_residual)},
      {"dual_residual", num(r.dual_residual)},
      {"complementarity", num(r.complementarity)},
      {"iterations_inner", std::to_string(r.iterations_inner)},
      {"iterations_outer", std::to_string(r.iterations_outer)},
      {"solve_time_us", num(r.solve_time_us)},
  };
  if (as_json) {
    std::cout << "{\n";
    for (std::size_t i = 0; i < std::size(fields); ++i)
      std::cout << "  \"" << fields[i].first << "\": " << fields[i].second
                << (i + 1 < std::size(fields) ? "," : "") << "\n";
    std::cout << "}\n";
  } else {
    for (const auto& [k, v] : fields) std::cout << k << ": " << v << "\n";
  }
}

void add_solve_command(CLI::App& app) {
  auto* cmd = app.add_subcommand("solve", "Solve a QPCC problem file (JSON) and print the result");
  auto problem = std::make_shared<std::string>();
  auto settings = std::make_shared<std::string>();
  auto as_json = std::make_shared<bool>(false);
  cmd->add_option("--problem", *problem, "Problem file (JSON: na, nc, A, B, b, C, D, g, mu, ...)")
      ->required();
  cmd->add_option("--settings", *settings, "Solver settings (YAML, keys of ciid::qpcc::Settings)");
  cmd->add_flag("--json", *as_json, "Print the result as JSON");
  cmd->callback([problem, settings, as_json] {
    const qp::Problem p = read_problem(*problem);
    const qp::Settings s = settings->empty() ? qp::Settings{} : read_settings(*settings);
    qp::Workspace w;
    qp::Results r;
    qp::init(p, w, r);
    const qp::Status st = qp::solve(p, s, w, r);
    print(r, *as_json);
    if (st != qp::Status::Solved) {
      std::cerr << "ciid solve: " << qp::to_string(st) << "\n";
      throw ciid::cli::Exit{1};
    }
  });
}

const ciid::cli::Registrar registrar{"solve", &add_solve_command};

}  // namespace
