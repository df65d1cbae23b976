// `ciid solve --problem FILE.json [--settings FILE.yaml] [--json]`: solves one QPCC problem file and
// prints the result. Malformed input: ConfigError naming the file and key (exit 2). A solve that
// does not reach Status::Solved still prints its result, then exits 1. The file's reader is
// qpcc::read_problem_json, which also reads the daemon's problem dumps (controller.dump_problems).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>

#include "ciid/qpcc/problem_json.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "ciid/qpcc/settings_yaml.hpp"
#include "command_registry.hpp"

namespace {

namespace qp = ciid::qpcc;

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
    std::optional<qp::ProblemMeta> meta;  // a dump's: checked, not used by the solve
    const qp::Problem p = qp::read_problem_json(*problem, &meta);
    const qp::Settings s = settings->empty() ? qp::Settings{} : qp::read_settings_yaml(*settings);
    qp::Workspace w;
    qp::Results r;
    qp::init(p, w, r);
    const qp::Status st = qp::solve(p, s, w, r);
    print(r, *as_json);
    // A dumped problem: what the daemon's own solve of it did, beside this cold replay's result
    // (text only: the --json keys are the documented result's).
    if (meta && !*as_json)
      std::cout << "recorded: tick " << meta->tick << ", status " << qp::to_string(meta->status)
                << ", iterations_inner " << meta->iterations_inner << ", "
                << (meta->warm_started ? "warm-started" : "cold") << " (this replay is cold)\n";
    if (st != qp::Status::Solved) {
      std::cerr << "ciid solve: " << qp::to_string(st) << "\n";
      throw ciid::cli::Exit{1};
    }
  });
}

const ciid::cli::Registrar registrar{"solve", &add_solve_command};

}  // namespace
