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
//   process lockstep      (--processes) ciid-sim --lockstep, ciidd with the scenario's daemon
//                         config in lockstep, and `ciid record`, on a DDS domain of their own; the
//                         trace is the daemon's. Only for scenarios with constant targets (targets
//                         over DDS are not tied to a lockstep tick); metrics that need the
//                         simulator's contact forces are reported unavailable.
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/scenario/scenario.hpp"
#include "command_registry.hpp"
#include "scenario_paths.hpp"

namespace ciid::cli {
namespace {

struct Options {
  std::string name;
  bool lockstep = false, realtime = false, processes = false, no_plot = false, quiet = false;
  std::optional<double> duration;
  std::vector<std::string> sets;
  std::string out;
};

void print_summary(const nlohmann::json& s) {
  std::cout << "scenario " << s["scenario"].get<std::string>() << " (" << s["mode"].get<std::string>() << ", "
            << s["ticks"].get<std::size_t>() << " ticks)\n";
  for (const auto& [name, m] : s["metrics"].items()) {
    std::cout << "  "
              << (m["ok"].is_null()     ? "n/a "
                  : m["ok"].get<bool>() ? "ok  "
                                        : "MISS")
              << " " << std::left << std::setw(34) << name << std::right << std::setw(12);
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

// ---- process lockstep: ciid-sim --lockstep, ciidd (lockstep config), ciid record ----

namespace fs = std::filesystem;

fs::path sibling_exe(const std::string& build_rel, const std::string& name) {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  for (const fs::path& c : {exe.parent_path() / ".." / build_rel / name, exe.parent_path() / name})
    if (fs::exists(c)) return fs::weakly_canonical(c);
  throw ConfigError(
      name, "", "executable not found next to ciid (build it: cmake --build build --target " + name + ")");
}

pid_t spawn(const fs::path& exe, std::vector<std::string> args, const fs::path& log, int domain) {
  args.insert(args.begin(), exe.string());
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    setenv("CIID_DDS_DOMAIN", std::to_string(domain).c_str(), 1);
    std::FILE* f = std::fopen(log.c_str(), "w");
    if (f) {
      dup2(fileno(f), 1);
      dup2(fileno(f), 2);
    }
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

// Waits up to `timeout` for the child; returns its exit code, or -1 when it had to be killed.
int wait_child(pid_t pid, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    int st = 0;
    const pid_t r = waitpid(pid, &st, WNOHANG);
    if (r == pid) return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
    if (std::chrono::steady_clock::now() > end) {
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

std::map<std::string, std::vector<double>> read_record_csv(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw ConfigError(p.string(), "", "no trace was recorded (see the logs next to it)");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  std::stringstream hs(line);
  for (std::string n; std::getline(hs, n, ',');) names.push_back(n);
  std::map<std::string, std::vector<double>> cols;
  while (std::getline(in, line)) {
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string v; i < names.size(); ++i) {
      if (!std::getline(ls, v, ',')) v.clear();
      cols[names[i]].push_back(v.empty() ? NAN : std::stod(v));  // empty cell: NaN (not measured)
    }
  }
  return cols;
}

// The daemon's trace (ciid record columns) in the harness's column names, for the metrics. No
// simulator forces: those metrics come out "unavailable".
scenario::Trace convert(const std::map<std::string, std::vector<double>>& r, const control::Controller& c,
                        const std::vector<std::string>& motor_joints, const std::string& track_frame) {
  auto col = [&](const std::string& n) -> const std::vector<double>& {
    const auto it = r.find(n);
    if (it == r.end()) throw ConfigError("ciid record trace", n, "missing column");
    return it->second;
  };
  const std::size_t n = col("time").size();
  const double dt = c.settings().dt;
  scenario::Trace t;
  std::map<std::string, int> ix;
  auto add = [&](const std::string& name) { ix[name] = t.add_column(name); };
  for (const char* k :
       {"t", "phase", "ctrl_status", "solver_status", "iterations", "outer_iterations", "solves",
        "primal_residual", "dual_residual", "complementarity", "solve_us", "step_us", "ctrl_contacts",
        "n_stick", "n_slide", "n_break", "ctrl_fn", "ctrl_fz", "ctrl_ft"})
    add(k);
  int nc = 0;
  while (r.count("contact" + std::to_string(nc) + "_mode")) ++nc;
  for (int k = 0; k < nc; ++k) add("mode" + std::to_string(k));
  const auto& tasks = c.tasks();
  for (const auto& s : tasks) {
    if (s.type == control::TaskType::kBasePose || s.type == control::TaskType::kFramePose ||
        s.type == control::TaskType::kFramePosition || s.type == control::TaskType::kCom)
      for (const char* a : {"x", "y", "z"}) add("tgt_" + s.name + "_" + a);
    if (s.type == control::TaskType::kBasePose || s.type == control::TaskType::kFramePose)
      add("ori_err_" + s.name);
  }
  const bool base_frame = track_frame == "base" || track_frame == c.model().frames[0].name;
  if (base_frame)
    for (const char* a : {"frame_x", "frame_y", "frame_z"}) add(a);
  for (const char* a : {"base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw", "base_vz"})
    add(a);
  add("limit_violation");
  const dynamics::Model& m = c.model();
  const double t0 = col("time")[0];
  for (std::size_t k = 0; k < n; ++k) {
    t.set(ix["t"], col("time")[k] - t0);
    t.set(ix["phase"], 0);
    const auto ss = static_cast<qpcc::Status>(static_cast<int>(col("solver_status")[k]));
    const control::StepStatus st = ss == qpcc::Status::Solved ? control::StepStatus::kOk
                                   : ss == qpcc::Status::MaxIterations || ss == qpcc::Status::TimeLimit
                                       ? control::StepStatus::kNotConverged
                                   : ss == qpcc::Status::NumericalFailure
                                       ? control::StepStatus::kNumericalFailure
                                       : control::StepStatus::kInvalidInput;
    t.set(ix["ctrl_status"], static_cast<double>(st));
    t.set(ix["solver_status"], col("solver_status")[k]);
    t.set(ix["iterations"], col("inner_iterations")[k]);
    t.set(ix["outer_iterations"], col("outer_iterations")[k]);
    t.set(ix["solves"], 1);
    t.set(ix["primal_residual"], col("primal_residual")[k]);
    t.set(ix["dual_residual"], col("dual_residual")[k]);
    t.set(ix["complementarity"], col("complementarity")[k]);
    t.set(ix["solve_us"], col("solve_time_us")[k]);
    t.set(ix["step_us"], col("tick_duration_us")[k]);
    int used = 0, ns = 0, nsl = 0, nb = 0;
    Eigen::Vector3d f = Eigen::Vector3d::Zero();
    for (int c2 = 0; c2 < nc; ++c2) {
      const std::string p = "contact" + std::to_string(c2);
      const double mode = col(p + "_mode")[k];  // the IDL's CONTACT_* codes: the harness's codes
      t.set(ix["mode" + std::to_string(c2)], mode);
      used += mode != 0;
      ns += mode == 2;
      nsl += mode == 3;
      nb += mode == 1;
      if (mode != 0)
        f += Eigen::Vector3d(col(p + "_impulse_x")[k], col(p + "_impulse_y")[k], col(p + "_impulse_z")[k]) /
             dt;
    }
    t.set(ix["ctrl_contacts"], used);
    t.set(ix["n_stick"], ns);
    t.set(ix["n_slide"], nsl);
    t.set(ix["n_break"], nb);
    t.set(ix["ctrl_fn"], f.z());  // world z: the normal on flat ground
    t.set(ix["ctrl_fz"], f.z());
    t.set(ix["ctrl_ft"], f.head<2>().norm());
    for (std::size_t ti = 0; ti < tasks.size(); ++ti) {
      const auto& s = tasks[ti];
      const std::string p = "task" + std::to_string(ti);
      if (!r.count(p + "_target0")) continue;
      if (ix.count("tgt_" + s.name + "_x")) {
        t.set(ix["tgt_" + s.name + "_x"], col(p + "_target0")[k]);
        t.set(ix["tgt_" + s.name + "_y"], col(p + "_target1")[k]);
        t.set(ix["tgt_" + s.name + "_z"], col(p + "_target2")[k]);
      }
      if (ix.count("ori_err_" + s.name)) {
        const Eigen::Quaterniond qt(col(p + "_target6")[k], col(p + "_target3")[k], col(p + "_target4")[k],
                                    col(p + "_target5")[k]);
        const Eigen::Quaterniond qm(col(p + "_measured6")[k], col(p + "_measured3")[k],
                                    col(p + "_measured4")[k], col(p + "_measured5")[k]);
        t.set(ix["ori_err_" + s.name], qt.normalized().angularDistance(qm.normalized()));
      }
    }
    const Eigen::Quaterniond qb(col("base_qw")[k], col("base_qx")[k], col("base_qy")[k], col("base_qz")[k]);
    const Eigen::Vector3d vw =
        qb.normalized() * Eigen::Vector3d(col("base_vx")[k], col("base_vy")[k], col("base_vz")[k]);
    const char* bn[] = {"base_x", "base_y", "base_z"};
    const char* pn[] = {"base_px", "base_py", "base_pz"};
    for (int a = 0; a < 3; ++a) {
      t.set(ix[bn[a]], col(pn[a])[k]);
      if (base_frame) t.set(ix[std::string("frame_") + "xyz"[a]], col(pn[a])[k]);
    }
    t.set(ix["base_qx"], col("base_qx")[k]);
    t.set(ix["base_qy"], col("base_qy")[k]);
    t.set(ix["base_qz"], col("base_qz")[k]);
    t.set(ix["base_qw"], col("base_qw")[k]);
    t.set(ix["base_vz"], vw.z());
    double beyond = 0.0;
    for (std::size_t j = 0; j < motor_joints.size(); ++j) {
      const dynamics::BodyIndex b = dynamics::find_joint(m, motor_joints[j]);
      if (b < 0) continue;
      const int iq = m.bodies[static_cast<std::size_t>(b)].joint.idx_q;
      const double q = col("q" + std::to_string(j))[k];
      beyond = std::max({beyond, q - m.upper_position_limit[iq], m.lower_position_limit[iq] - q});
    }
    t.set(ix["limit_violation"], beyond);
    t.commit();
  }
  return t;
}

// Runs the scenario between the ciidd and ciid-sim processes (lockstep over DDS, a domain of their
// own) and records the daemon's trace with `ciid record`. Only for constant targets: targets sent
// over DDS would reach the lockstep daemon at wall-clock moments, not at a tick.
nlohmann::json run_processes(const scenario::Scenario& sc, const fs::path& out, bool quiet) {
  for (const scenario::Phase& p : sc.phases)
    if (!p.changes.empty())
      throw ConfigError(sc.file.string(), "script",
                        "the ciidd + ciid-sim lockstep needs constant targets (phase '" + p.name +
                            "' changes them); run without --processes");
  if (sc.daemon_template.empty())
    throw ConfigError(sc.file.string(), "daemon.file", "needed for --processes (a ciidd lockstep config)");
  YAML::Node d = YAML::LoadFile(sc.daemon_template.string());
  const fs::path base = sc.daemon_template.parent_path();
  auto absol = [&](const std::string& rel) {
    return fs::path(rel).is_absolute() ? rel : fs::weakly_canonical(base / rel).string();
  };
  d["robot"]["model"] = absol(d["robot"]["model"].as<std::string>());
  d["controller"]["file"] = fs::absolute(sc.controller_file).string();
  d["lockstep"]["enabled"] = true;
  d["lockstep"]["trace_readers"] = 1;
  d["lockstep"]["activate_at_tick"] = 0;
  // 220..231: clear of the integration tests' 100..219 (DDS domain ids end at 232).
  const int domain = 220 + static_cast<int>(getpid() % 12);
  d["dds"]["domain"] = domain;
  std::vector<std::string> joints;
  for (const auto& mo : d["motors"]) joints.push_back(mo["joint"].as<std::string>());
  const fs::path dfile = out / "daemon.yaml";
  {
    std::ofstream f(dfile);
    f << "# generated by ciid scenario from " << sc.daemon_template.string() << "\n" << YAML::Dump(d) << "\n";
  }
  const fs::path rec = out / "daemon_trace.csv";
  fs::remove(rec);
  std::ostringstream dur;
  dur << sc.duration;
  const pid_t sim =
      spawn(sibling_exe("sim", "ciid-sim"),
            {"--config", fs::absolute(sc.scene_file).string(), "--lockstep", "--lockstep-timeout", "120"},
            out / "ciid-sim.log", domain);
  const pid_t daemon =
      spawn(sibling_exe("daemon", "ciidd"),
            {"--config", fs::absolute(dfile).string(), "--set", "dds.domain=" + std::to_string(domain)},
            out / "ciidd.log", domain);
  std::error_code ec;
  const pid_t record =
      spawn(fs::read_symlink("/proc/self/exe", ec),
            {"record", "--duration", dur.str(), "--out", rec.string()}, out / "record.log", domain);
  if (!quiet)
    std::cerr << "ciid scenario: ciid-sim, ciidd and ciid record running on DDS domain " << domain << "\n";
  const auto t0 = std::chrono::steady_clock::now();
  const int rc_rec = wait_child(record, std::chrono::seconds(60 + static_cast<long>(sc.duration * 100)));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  kill(daemon, SIGTERM);
  const int rc_d = wait_child(daemon, std::chrono::seconds(60));
  kill(sim, SIGTERM);
  const int rc_s = wait_child(sim, std::chrono::seconds(30));
  if (rc_rec != 0)
    throw ConfigError(rec.string(), "",
                      "ciid record failed (exit " + std::to_string(rc_rec) + "), see record.log");
  const control::Controller c = control::Controller::from_yaml(sc.controller_file.string());
  const scenario::Trace tr = convert(read_record_csv(rec), c, joints, sc.track_frame);
  tr.write_csv(out / "trace.csv");
  nlohmann::json s = scenario::summarize(sc, tr, "process lockstep (ciidd + ciid-sim)", true);
  s["wall_time_s"] = wall;
  s["processes"] = {
      {"dds_domain", domain}, {"ciidd_exit", rc_d}, {"ciid_sim_exit", rc_s}, {"record_exit", rc_rec}};
  s["note"] =
      "ciidd and ciid-sim as processes in lockstep over DDS; the trace is the daemon's (ciid record): "
      "metrics that need the simulator's contact forces are unavailable";
  return s;
}

void run(const Options& o) {
  namespace fs = std::filesystem;
  const fs::path root = data_root();
  const fs::path file = scenario::find_scenario(o.name, root / "configs");
  const fs::path out = o.out.empty() ? fs::path("out") / "scenarios" / file.stem() : fs::path(o.out);
  std::vector<std::string> sets = o.sets;
  if (o.duration) sets.push_back("duration=" + std::to_string(*o.duration));
  const scenario::Scenario sc = scenario::load_scenario(file, sets, out);
  if (o.processes) {
    nlohmann::json summary = run_processes(sc, out, o.quiet);
    summary["outputs"] = {{"trace", (out / "trace.csv").string()},
                          {"daemon_trace", (out / "daemon_trace.csv").string()}};
    std::ofstream(out / "summary.json") << summary.dump(2) << "\n";
    if (!o.quiet) {
      print_summary(summary);
      std::cout << "outputs in " << out.string() << "\n";
    }
    if (!summary["passed"].get<bool>()) throw Exit{1};
    return;
  }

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
  const char* kNote =
      "in-process: the controller library (ciid::control) and the simulator library (ciid::sim) in one "
      "process, not the ciidd and ciid-sim processes (--processes runs those, for constant-target scenarios: "
      "task targets over DDS are not tied to a lockstep tick, and ciid-sim publishes no contact forces)";
  if (o.lockstep && !o.quiet) std::cerr << "ciid scenario: --lockstep ran " << kNote << "\n";
  h.trace().write_csv(out / "trace.csv");
  nlohmann::json summary = scenario::summarize(sc, h.trace(), mode);
  summary["wall_time_s"] = h.wall_time_s();
  summary["note"] = kNote;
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
  cmd->add_flag("--processes", o.processes,
                "run ciid-sim and ciidd as processes in lockstep (scenarios with constant targets and a "
                "daemon config)");
  cmd->add_flag("--no-plot", o.no_plot, "skip the PNG plots");
  cmd->add_flag("--quiet", o.quiet, "print nothing (the summary is in summary.json)");
  cmd->callback([] { run(o); });
}
const Registrar registrar{"scenario", &add_scenario_command};

}  // namespace
}  // namespace ciid::cli
