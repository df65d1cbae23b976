// `ciid scenario NAME [--lockstep|--realtime] [--duration S] [--set key=value ...] [--out DIR]`:
// runs a scenario of configs/scenarios/ (or a scenario file) in closed loop, writes the trace
// (trace.csv), the summary of metrics against the scenario's bounds (summary.json) and the plots,
// and exits 1 when a metric misses its bound (2 for a configuration error).
//
// How the loop is closed is written in the summary's "mode":
//   in-process lockstep   the controller library (ciid::control) and the simulator library
//                         (ciid::sim) in this process, one controller tick then one simulator step;
//                         deterministic, as fast as the solver allows.
//   in-process realtime   the same, paced at the controller's period on CLOCK_MONOTONIC deadlines;
//                         ticks that finish late are counted as overruns.
// The lockstep between the ciidd and ciid-sim processes is not available yet: --lockstep runs the
// in-process harness and says so.
#include <time.h>

#include <cstdio>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <optional>

#include "ciid/common/config_error.hpp"
#include "ciid/scenario/scenario.hpp"
#include "command_registry.hpp"
#include "scenario_paths.hpp"

namespace ciid::cli {
namespace {

struct Options {
  std::string name;
  bool lockstep = false, realtime = false, no_plot = false, quiet = false;
  std::optional<double> duration;
  std::vector<std::string> sets;
  std::string out;
};

void print_summary(const nlohmann::json& s) {
  std::cout << "scenario " << s["scenario"].get<std::string>() << " (" << s["mode"].get<std::string>() << ", "
            << s["ticks"].get<std::size_t>() << " ticks)\n";
  for (const auto& [name, m] : s["metrics"].items()) {
    std::cout << "  " << (m["ok"].get<bool>() ? "ok  " : "MISS") << " " << std::left << std::setw(34) << name
              << std::right << std::setw(12);
    if (m["value"].is_number())
      std::cout << m["value"].get<double>();
    else
      std::cout << m["value"].get<std::string>();
    if (m.contains("min")) std::cout << "  min " << m["min"].get<double>();
    if (m.contains("max")) std::cout << "  max " << m["max"].get<double>();
    if (m.contains("unit")) std::cout << " " << m["unit"].get<std::string>();
    std::cout << "\n";
  }
  const auto& st = s["solver"]["step_time_us"];
  std::cout << "  controller step " << st["p50"].get<double>() << " / " << st["p99"].get<double>() << " / "
            << st["max"].get<double>() << " us (p50/p99/max), overruns " << s["solver"]["overruns"].get<int>()
            << "\n";
  std::cout << (s["passed"].get<bool>() ? "PASSED" : "FAILED") << "\n";
}

void run(const Options& o) {
  namespace fs = std::filesystem;
  const fs::path root = data_root();
  const fs::path file = scenario::find_scenario(o.name, root / "configs");
  const fs::path out = o.out.empty() ? fs::path("out") / "scenarios" / file.stem() : fs::path(o.out);
  std::vector<std::string> sets = o.sets;
  if (o.duration) sets.push_back("duration=" + std::to_string(*o.duration));
  const scenario::Scenario sc = scenario::load_scenario(file, sets, out);

  scenario::Harness h(sc);
  std::string mode = "in-process lockstep";
  if (o.realtime) {
    mode = "in-process realtime";
    const long steps = std::lround(sc.duration / h.controller().settings().dt);
    const long period_ns = std::lround(h.controller().settings().dt * 1e9);
    timespec next{};
    clock_gettime(CLOCK_MONOTONIC, &next);
    for (long k = 0; k < steps; ++k) {
      h.tick();
      next.tv_nsec += period_ns;
      while (next.tv_nsec >= 1'000'000'000L) {
        next.tv_nsec -= 1'000'000'000L;
        ++next.tv_sec;
      }
      clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
    }
  } else {
    h.run();
  }
  if (o.lockstep && !o.quiet)
    std::cerr << "ciid scenario: the ciidd/ciid-sim process lockstep is not available in this build; ran the "
                 "in-process harness (controller and simulator libraries, same lockstep semantics)\n";
  h.trace().write_csv(out / "trace.csv");
  nlohmann::json summary = scenario::summarize(sc, h.trace(), mode);
  summary["wall_time_s"] = h.wall_time_s();
  summary["outputs"] = {{"trace", (out / "trace.csv").string()},
                        {"controller_config", sc.controller_file.string()},
                        {"scene", sc.scene_file.string()}};
  if (!o.no_plot) {
    const int rc = run_plot_script(out / "trace.csv", out, sc.plot, sc.name + " (" + mode + ")");
    summary["outputs"]["plots"] = rc == 0 ? out.string() : "plot failed";
  }
  std::ofstream(out / "summary.json") << summary.dump(2) << "\n";
  if (!o.quiet) {
    print_summary(summary);
    std::cout << "outputs in " << out.string() << "\n";
  }
  if (!summary["passed"].get<bool>()) throw Exit{1};
}

void add_scenario_command(CLI::App& app) {
  static Options o;
  auto* cmd = app.add_subcommand("scenario", "Run a closed-loop scenario (controller + simulator + targets)");
  cmd->add_option("name", o.name, "scenario name in configs/scenarios (or a scenario YAML file)")->required();
  auto* ls = cmd->add_flag("--lockstep", o.lockstep, "one simulator step per controller tick (default)");
  cmd->add_flag("--realtime", o.realtime, "pace the ticks at the controller period (wall clock)")
      ->excludes(ls);
  cmd->add_option("--duration", o.duration, "run length in seconds (default: the scenario's)");
  cmd->add_option("--set", o.sets, "key=value: a scenario parameter, or a dotted key of the scenario file")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--out", o.out, "output folder (default out/scenarios/NAME)");
  cmd->add_flag("--no-plot", o.no_plot, "skip the PNG plots");
  cmd->add_flag("--quiet", o.quiet, "print nothing (the summary is in summary.json)");
  cmd->callback([] { run(o); });
}
const Registrar registrar{"scenario", &add_scenario_command};

}  // namespace
}  // namespace ciid::cli
