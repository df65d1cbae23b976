// `ciid scenario NAME [--lockstep|--realtime] [--can | --in-process] [--duration S]
//  [--set key=value ...] [--out DIR]`: runs a scenario of configs/scenarios/ (or a scenario file) in
// closed loop, writes the trace (trace.csv), the summary of metrics against the scenario's bounds
// (summary.json) and the plots, and exits 1 when a metric misses its bound (2 for a configuration
// error).
//
// How the loop is closed is written in the summary's "mode":
//   process lockstep      (default; --processes says it explicitly) the product: ciid-sim
//                         --lockstep, ciidd with the scenario's daemon config in lockstep and
//                         `ciid record`, on a DDS domain of their own, with this command sending
//                         the script's targets, each stamped with its tick; the trace is the
//                         daemon's, the simulator's contact forces come back in it.
//   process lockstep over CAN  (--can) the same with ciidd's motors on SocketCAN (vcan0..):
//                         the daemon config's vcan variant (io.mode can, the motor map), ciid-sim
//                         emulating the motor drivers on the buses, the base state (with the
//                         simulator's contacts) over DDS. Needs vcan (scripts/run-can-tests.sh).
//   in-process lockstep   (--in-process) the controller library (ciid::control) and the simulator
//                         library (ciid::sim) in this process, one controller tick then one
//                         simulator step; deterministic, as fast as the solver allows.
//   in-process realtime   (--realtime) the same, paced at the controller's period on
//                         CLOCK_MONOTONIC deadlines; ticks that end after their deadline are
//                         counted (summary late_ticks). The processes run in lockstep only, so
//                         --realtime is in process.
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>
#include <tuple>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/scenario/scenario.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"
#include "command_registry.hpp"
#include "scenario_paths.hpp"

namespace ciid::cli {
namespace {

struct Options {
  std::string name;
  bool lockstep = false, realtime = false, processes = false, in_process = false, can = false,
       no_plot = false, quiet = false;
  std::string can_daemon, can_buses;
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

// ---- the script's targets over rt/ciid/target_schedule, one sample per tick ----

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;

std::uint32_t task_kind(control::TaskType t) {
  switch (t) {
    case control::TaskType::kFramePosition:
      return msg::TASK_FRAME_POSITION;
    case control::TaskType::kFrameOrientation:
      return msg::TASK_FRAME_ORIENTATION;
    case control::TaskType::kFramePose:
      return msg::TASK_FRAME_POSE;
    case control::TaskType::kBasePose:
      return msg::TASK_BASE_POSE;
    case control::TaskType::kCom:
      return msg::TASK_COM;
    case control::TaskType::kPosture:
      return msg::TASK_POSTURE;
    case control::TaskType::kContactForce:
      return msg::TASK_CONTACT_FORCE;
    case control::TaskType::kContactVelocity:
      return msg::TASK_CONTACT_VELOCITY;
    case control::TaskType::kAngularMomentum:
      return msg::TASK_ANGULAR_MOMENTUM;
  }
  return msg::TASK_NONE;
}

// Every task's whole target (the daemon then runs exactly the script's targets), for `tick`.
void fill_targets(const control::Controller& c, const control::Controller::Targets& x, std::uint64_t tick,
                  msg::TaskTargets& m) {
  m.apply_at_tick(tick);
  m.n(static_cast<std::uint32_t>(std::min<std::size_t>(x.size(), msg::MAX_TASKS)));
  for (std::size_t i = 0; i < m.n(); ++i) {
    const control::TaskSpec& s = c.tasks()[i];
    const control::TaskTarget& t = x[i];
    msg::TaskTarget& o = m.tasks()[i];
    o = msg::TaskTarget{};
    for (std::size_t k = 0; k < s.name.size() && k + 1 < msg::NAME_LEN; ++k)
      o.name()[k] = static_cast<std::uint8_t>(s.name[k]);
    o.kind(task_kind(s.type));
    o.active(t.weight_scale > 0.0 ? 1u : 0u);
    o.weight_scale(t.weight_scale > 0.0 ? t.weight_scale : 1.0);
    const Eigen::Quaterniond q(t.rotation);
    const double qv[4] = {q.x(), q.y(), q.z(), q.w()};
    for (std::size_t k = 0; k < 4; ++k) o.orientation()[k] = qv[k];
    for (std::size_t k = 0; k < 3; ++k) {
      const auto e = static_cast<Eigen::Index>(k);
      o.position()[k] = t.position[e];
      o.linear_velocity()[k] = t.velocity[e];
      o.angular_velocity()[k] = t.velocity[3 + e];
      o.linear_acceleration()[k] = t.acceleration[e];
      o.angular_acceleration()[k] = t.acceleration[3 + e];
      o.force()[k] = t.force[e];
    }
    for (Eigen::Index j = 0; j < t.joints_q.size() && j < static_cast<Eigen::Index>(msg::MAX_JOINTS); ++j)
      o.joint_positions()[static_cast<std::size_t>(j)] = t.joints_q[j];
  }
}

// One tick of the daemon's trace as this command keeps it: what the simulator measured
// (RobotState.measured_* as the daemon traced them) and the controller's contacts, every slot
// (ciid record writes only as many slots as the first tick had).
struct SimSample {
  int contacts = 0, loaded = 0, touching = 0;
  double fn = 0, fz = 0, ft = 0, penetration = 0;
  std::array<std::uint8_t, msg::MAX_CONTACTS> mode{};        // CONTACT_*
  std::array<Eigen::Vector3d, msg::MAX_CONTACTS> impulse{};  // world, N s
  // The tasks' target and measured values (Trace.task_*): ciid record writes them only when its
  // first tick had tasks, which over CAN it has not (tick 0 runs no controller).
  std::uint32_t n_tasks = 0;
  std::array<std::array<double, msg::TASK_VALUES>, msg::MAX_TASKS> task_target{}, task_measured{};
  // When this command received the tick's trace (steady clock, s): the wall time each phase cost.
  double arrival_s = 0.0;
};

// The daemon's trace as it arrives (listener thread): the script's feedback and the simulator's
// contacts, by tick.
struct TraceFeed {
  std::mutex m;
  std::condition_variable cv;
  std::deque<std::tuple<long, bool, double>> predicted;  // tick, controller ok, Σ normal force
  std::map<long, SimSample> sim;
  long last_tick = -1;
  double dt = 1e-3;

  void on_trace(const msg::Trace& t) {
    const auto ss = static_cast<qpcc::Status>(t.solver_status());
    const bool ok =
        t.mode() == msg::MODE_ACTIVATE &&
        (ss == qpcc::Status::Solved || ss == qpcc::Status::MaxIterations || ss == qpcc::Status::TimeLimit);
    double fn = 0.0;
    for (std::size_t c = 0; c < std::min<std::size_t>(t.n_contacts(), msg::MAX_CONTACTS); ++c)
      fn += t.contact_impulse()[c][2] / dt;  // world z: the normal on the flat ground / table
    SimSample s;
    for (std::size_t c = 0; c < std::min<std::size_t>(t.n_contacts(), msg::MAX_CONTACTS); ++c) {
      s.mode[c] = t.contact_mode()[c];
      s.impulse[c] =
          Eigen::Vector3d(t.contact_impulse()[c][0], t.contact_impulse()[c][1], t.contact_impulse()[c][2]);
    }
    Eigen::Vector3d f = Eigen::Vector3d::Zero();
    for (std::size_t c = 0; c < msg::MAX_CONTACTS; ++c) {
      if (!t.measured_force_valid()[c]) continue;
      const Eigen::Vector3d fc(t.measured_force()[c][0], t.measured_force()[c][1], t.measured_force()[c][2]);
      const double gap = t.measured_gap()[c];
      ++s.contacts;
      f += fc;
      s.loaded += fc.z() >= 1.0;  // N: carries load (as the harness counts)
      s.touching += gap <= 1e-3;  // m: resting on the surface
      s.penetration = std::max(s.penetration, -gap);
    }
    s.fn = s.fz = f.z();
    s.ft = f.head<2>().norm();
    s.arrival_s = std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    s.n_tasks = std::min<std::uint32_t>(t.n_tasks(), msg::MAX_TASKS);
    for (std::size_t k = 0; k < s.n_tasks; ++k)
      for (std::size_t v = 0; v < msg::TASK_VALUES; ++v) {
        s.task_target[k][v] = t.task_target()[k][v];
        s.task_measured[k][v] = t.task_measured()[k][v];
      }
    const std::lock_guard<std::mutex> l(m);
    const auto tick = static_cast<long>(t.tick());
    predicted.emplace_back(tick, ok, fn);
    sim[tick] = s;
    last_tick = std::max(last_tick, tick);
    cv.notify_all();
  }
};

// Sends the script's targets of ticks 0..steps-1, each stamped with its tick, at most `lead` ticks
// ahead of the daemon's trace; in an `until: contact` phase one tick at a time (its end depends on
// the previous tick's prediction). The daemon (lockstep.wait_for_targets) waits for them, so the
// run is the script's whatever the machine's speed. Returns the phase of each tick.
std::vector<int> stream_script(const scenario::Scenario& sc, control::Controller& c, tr::Participant& part,
                               TraceFeed& feed, long steps, const std::atomic<bool>& abort,
                               std::vector<std::vector<double>>& weights) {
  constexpr long kLead = 8;  // < KEEP_LAST 10 of the schedule topic: nothing is overwritten in flight
  tr::PublisherOptions po;
  po.topic = tr::kTargetScheduleTopic;
  // The initial state (the scene's), for the script's first hold; ready before the daemon's tick 0.
  const sim::Scene scene = sim::load_scene(sc.scene_file);
  const std::unique_ptr<sim::Simulator> sim0 = sim::make_simulator(scene);
  control::State state = c.make_state();
  state.q = sim0->q();
  state.v = sim0->v();
  scenario::TargetScript script(sc, c);
  tr::Publisher<msg::TaskTargets> pub(part, po);
  if (!pub.wait_for_matched(1, std::chrono::seconds(60)))
    throw ConfigError(sc.file.string(), "", "ciidd never subscribed to rt/ciid/target_schedule");
  const double dt = c.settings().dt;
  std::vector<int> phases;
  phases.reserve(static_cast<std::size_t>(steps));
  msg::TaskTargets m{};
  long observed = -1;  // ticks observed by the script
  // An `until:` phase can end at tick k only once its event streak (TargetScript::event_streak)
  // over ticks up to k - 1 reaches contact_ticks, so with the streak s known up to tick `observed`,
  // ticks up to observed + contact_ticks - s can be sent before their feedback arrived and the run
  // is the same as one tick at a time (in the QEMU guest a round trip per tick doubled the cost of
  // a tick).
  auto need_observed = [&](long k) {
    if (!script.needs_observations()) return k - kLead;
    const scenario::Phase& p = sc.phases[static_cast<std::size_t>(script.phase())];
    return std::max(k - kLead,
                    std::min(k - 1, k - static_cast<long>(p.contact_ticks) + script.event_streak()));
  };
  for (long k = 0; k < steps; ++k) {
    {
      std::unique_lock<std::mutex> l(feed.m);
      while (!abort.load() && (observed < need_observed(k) || !feed.predicted.empty())) {
        while (!feed.predicted.empty()) {
          const auto [tick, ok, fn] = feed.predicted.front();
          feed.predicted.pop_front();
          if (tick > observed) {
            script.observe(tick, ok, fn);
            observed = tick;
          }
        }
        if (observed < need_observed(k) && !feed.cv.wait_for(l, std::chrono::seconds(120), [&] {
              return !feed.predicted.empty() || abort.load();
            }))
          throw ConfigError(sc.file.string(), "", "the daemon's trace stopped (see ciidd.log)");
      }
    }
    if (abort.load()) break;
    script.update(k, static_cast<double>(k) * dt, state);
    phases.push_back(script.phase());
    std::vector<double> w;  // the weight scales the script gave this tick (for the trace)
    for (const control::TaskTarget& x : script.targets()) w.push_back(x.weight_scale);
    weights.push_back(std::move(w));
    fill_targets(c, script.targets(), static_cast<std::uint64_t>(k), m);
    m.header().seq(static_cast<std::uint64_t>(k + 1));
    m.header().stamp_ns(tr::monotonic_ns());
    if (!pub.write(m)) throw ConfigError(sc.file.string(), "", "DDS refused a target sample");
    if (k == 0) {
      // Samples written before the daemon's reader matched us are lost (volatile), and our side
      // cannot see its match: repeat tick 0's sample (the daemon drops the copies) until its
      // trace shows tick 0 ran; from then on the reliable stream delivers every sample in order.
      const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
      std::unique_lock<std::mutex> l(feed.m);
      while (feed.last_tick < 0 && !abort.load()) {
        if (std::chrono::steady_clock::now() > give_up)
          throw ConfigError(sc.file.string(), "", "ciidd never ran tick 0 (see ciidd.log)");
        if (feed.cv.wait_for(l, std::chrono::milliseconds(20), [&] { return feed.last_tick >= 0; })) break;
        l.unlock();
        pub.write(m);
        l.lock();
      }
    }
  }
  return phases;
}

// What the daemon's trace stream gave besides ciid record's file: the simulator's contacts by tick
// and the script's phase of each tick.
struct ProcessExtras {
  std::map<long, SimSample> sim;
  std::vector<std::vector<double>> weights;  // per tick, per task: the script's weight scales
  int contact_slots = 0;                     // the controller's contact capacity
  std::vector<int> phases;
  // Ticks from a command to the daemon trace that carries the contacts of the step it drove: 1
  // over DDS (the state of tick k + 1); 2 over CAN, where the tick runs on the state read at the
  // tick before (CanDdsIo), which it traces with that state's contacts.
  int sim_offset = 1;
};

// The daemon's trace (ciid record columns) in the harness's column names, for the metrics. The
// harness's row k holds the simulator step that followed tick k's command; the daemon traces a
// step's contacts with the state it led to (tick k + sim_offset), so row k takes them from there
// and the last sim_offset ticks (no step after them here) are left out, as are the ticks before
// the daemon first ran the controller (over CAN tick 0: no motor reply yet).
scenario::Trace convert(const std::map<std::string, std::vector<double>>& r, const control::Controller& c,
                        const std::vector<std::string>& motor_joints, const std::string& track_frame,
                        const ProcessExtras& extra) {
  auto col = [&](const std::string& n) -> const std::vector<double>& {
    const auto it = r.find(n);
    if (it == r.end()) throw ConfigError("ciid record trace", n, "missing column");
    return it->second;
  };
  const std::size_t rows = col("time").size();
  const auto off = static_cast<std::size_t>(std::max(1, extra.sim_offset));
  const std::size_t n = rows > off ? rows - off : 0;
  std::size_t first = 0;
  while (first < n && col("mode")[first] != static_cast<double>(msg::MODE_ACTIVATE)) ++first;
  if (first == n) first = 0;  // never active: convert everything (the metrics then show it)
  const double dt = c.settings().dt;
  scenario::Trace t;
  std::map<std::string, int> ix;
  auto add = [&](const std::string& name) { ix[name] = t.add_column(name); };
  for (const char* k :
       {"t", "phase", "ctrl_status", "solver_status", "iterations", "outer_iterations", "solves",
        "primal_residual", "dual_residual", "complementarity", "solve_us", "step_us", "ctrl_contacts",
        "n_stick", "n_slide", "n_break", "ctrl_fn", "ctrl_fz", "ctrl_ft"})
    add(k);
  const int nc = extra.contact_slots;
  for (int k = 0; k < nc; ++k) add("mode" + std::to_string(k));
  // The daemon's trace has no contact frame index: the slot stands for it (a legged robot's
  // candidates keep their slots while all are in contact, which is what the lift-off window sees).
  for (int k = 0; k < nc; ++k) add("cframe" + std::to_string(k));
  for (const char* k :
       {"sim_contacts", "sim_loaded", "sim_touching", "sim_fn", "sim_fz", "sim_ft", "sim_penetration"})
    add(k);
  const auto& tasks = c.tasks();
  auto rotational = [](control::TaskType ty) {
    return ty == control::TaskType::kBasePose || ty == control::TaskType::kFramePose ||
           ty == control::TaskType::kFrameOrientation;
  };
  for (const auto& s : tasks) {
    if (s.type == control::TaskType::kBasePose || s.type == control::TaskType::kFramePose ||
        s.type == control::TaskType::kFramePosition || s.type == control::TaskType::kCom)
      for (const char* a : {"x", "y", "z"}) add("tgt_" + s.name + "_" + a);
    if (rotational(s.type)) add("ori_err_" + s.name);
    if (s.type == control::TaskType::kContactForce) add("tgt_" + s.name + "_f");
    add("tgt_" + s.name + "_w");
  }
  const dynamics::Model& m = c.model();
  const bool base_frame = track_frame == "base" || track_frame == m.frames[0].name;
  // Another tracked frame: placed by forward kinematics at the traced joint positions.
  const int fk_frame = base_frame || track_frame.empty() ? -1 : dynamics::find_frame(m, track_frame);
  if (base_frame || fk_frame >= 0)
    for (const char* a : {"frame_x", "frame_y", "frame_z"}) add(a);
  dynamics::Data fk_data(m);
  Eigen::VectorXd fk_q = dynamics::neutral_configuration(m);
  for (const char* a : {"base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw", "base_vz"})
    add(a);
  add("limit_violation");
  const double t0 = rows > 0 ? col("time")[0] : 0.0;
  // Lockstep: the trace's time is tick x period, so it names the tick (ciid record has no tick column).
  std::vector<double> ticks(rows);
  for (std::size_t k = 0; k < rows; ++k) ticks[k] = std::round(col("time")[k] / dt);
  for (std::size_t k = first; k < n; ++k) {
    t.set(ix["t"], col("time")[k] - t0);
    const auto tick = static_cast<long>(ticks[k]);
    t.set(ix["phase"], tick >= 0 && static_cast<std::size_t>(tick) < extra.phases.size()
                           ? extra.phases[static_cast<std::size_t>(tick)]
                           : -1);
    const auto here = extra.sim.find(tick);
    const SimSample cs0 = here != extra.sim.end() ? here->second : SimSample{};
    const auto next = extra.sim.find(static_cast<long>(ticks[k + off]));
    const SimSample ss0 = next != extra.sim.end() ? next->second : SimSample{};
    const double nan = std::nan("");
    const bool have = next != extra.sim.end();
    t.set(ix["sim_contacts"], have ? ss0.contacts : nan);
    t.set(ix["sim_loaded"], have ? ss0.loaded : nan);
    t.set(ix["sim_touching"], have ? ss0.touching : nan);
    t.set(ix["sim_fn"], have ? ss0.fn : nan);
    t.set(ix["sim_fz"], have ? ss0.fz : nan);
    t.set(ix["sim_ft"], have ? ss0.ft : nan);
    t.set(ix["sim_penetration"], have ? std::max(0.0, ss0.penetration) : nan);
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
      const auto slot = static_cast<std::size_t>(c2);
      const int mode = cs0.mode[slot];  // the IDL's CONTACT_* codes: the harness's codes
      t.set(ix["mode" + std::to_string(c2)], mode);
      t.set(ix["cframe" + std::to_string(c2)], mode != 0 ? c2 : -1);
      used += mode != 0;
      ns += mode == 2;
      nsl += mode == 3;
      nb += mode == 1;
      if (mode != 0) f += cs0.impulse[slot] / dt;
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
      const auto tk = static_cast<std::size_t>(std::max(0L, tick));
      t.set(ix["tgt_" + s.name + "_w"], tk < extra.weights.size() && ti < extra.weights[tk].size()
                                            ? extra.weights[tk][ti]
                                            : std::nan(""));
      // From ciid record's columns, else from the trace samples this command received.
      const bool in_csv = r.count(p + "_target0") > 0;
      if (!in_csv && ti >= cs0.n_tasks) continue;
      auto task = [&](const std::string& w, int i) {
        if (in_csv) return col(p + w + std::to_string(i))[k];
        const auto& a = w == "_target" ? cs0.task_target : cs0.task_measured;
        return a[ti][static_cast<std::size_t>(i)];
      };
      if (ix.count("tgt_" + s.name + "_x")) {
        t.set(ix["tgt_" + s.name + "_x"], task("_target", 0));
        t.set(ix["tgt_" + s.name + "_y"], task("_target", 1));
        t.set(ix["tgt_" + s.name + "_z"], task("_target", 2));
      }
      if (ix.count("ori_err_" + s.name)) {
        // Quaternion x, y, z, w after the position for poses, first for an orientation task.
        const std::string o = s.type == control::TaskType::kFrameOrientation ? "0" : "3";
        const int b = s.type == control::TaskType::kFrameOrientation ? 0 : 3;
        auto v = [&](const std::string& w, int i) { return task(w, b + i); };
        const Eigen::Quaterniond qt(v("_target", 3), v("_target", 0), v("_target", 1), v("_target", 2));
        const Eigen::Quaterniond qm(v("_measured", 3), v("_measured", 0), v("_measured", 1),
                                    v("_measured", 2));
        t.set(ix["ori_err_" + s.name], qt.normalized().angularDistance(qm.normalized()));
      }
      if (ix.count("tgt_" + s.name + "_f")) t.set(ix["tgt_" + s.name + "_f"], task("_target", 2));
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
      fk_q[iq] = q;
      beyond = std::max({beyond, q - m.upper_position_limit[iq], m.lower_position_limit[iq] - q});
    }
    if (fk_frame >= 0) {
      if (m.floating_base) {
        const char* bq[] = {"base_px", "base_py", "base_pz", "base_qx", "base_qy", "base_qz", "base_qw"};
        for (int a = 0; a < 7; ++a) fk_q[a] = col(bq[a])[k];
      }
      dynamics::forward_kinematics(m, fk_data, fk_q);
      dynamics::update_frame_placements(m, fk_data);
      const Eigen::Vector3d& fp = fk_data.oMf[static_cast<std::size_t>(fk_frame)].p;
      t.set(ix["frame_x"], fp.x());
      t.set(ix["frame_y"], fp.y());
      t.set(ix["frame_z"], fp.z());
    }
    t.set(ix["limit_violation"], beyond);
    t.commit();
  }
  return t;
}

// The motors of a daemon config as (joint, bus, CAN id), sorted.
using MotorKeys = std::vector<std::tuple<std::string, std::string, unsigned>>;
MotorKeys daemon_motors(const YAML::Node& d) {
  MotorKeys k;
  for (const auto& m : d["motors"])
    k.emplace_back(m["joint"].as<std::string>(), m["bus"].as<std::string>(), m["can_id"].as<unsigned>());
  std::sort(k.begin(), k.end());
  return k;
}
MotorKeys bus_file_motors(const fs::path& f) {
  MotorKeys k;
  const YAML::Node root = ciid::detail::load_yaml_file(f.string());
  for (const auto& b : root["buses"])
    for (const auto& m : b["motors"])
      k.emplace_back(m["joint"].as<std::string>(), b["interface"].as<std::string>(), m["id"].as<unsigned>());
  std::sort(k.begin(), k.end());
  return k;
}

// The ciid-sim bus layout (configs/hw/*vcan*.yaml) whose motors are exactly the daemon's (joint,
// bus, CAN id): the drivers ciid-sim emulates are then the ones the daemon drives, each side from
// its own reviewed file (a range that differs between the two shows up as a wrong torque).
fs::path find_bus_layout(const YAML::Node& d, const fs::path& daemon_file) {
  const MotorKeys want = daemon_motors(d);
  const fs::path dir = data_root() / "configs" / "hw";
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".yaml" && e.path().filename().string().find("vcan") != std::string::npos)
      files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const fs::path& f : files) {
    try {
      if (bus_file_motors(f) == want) return f;
    } catch (const YAML::Exception&) {
      // not a bus layout
    }
  }
  throw ConfigError(
      daemon_file.string(), "motors",
      "no bus layout in " + dir.string() +
          " (*vcan*.yaml) has exactly these motors (joint, bus, can_id); pass --can-buses FILE");
}

// --can: the daemon config's CAN variant, next to the scenario's: NAME_vcan.yaml.
fs::path can_daemon_template(const scenario::Scenario& sc, const std::string& given) {
  if (!given.empty()) return fs::absolute(given);
  const fs::path t = sc.daemon_template;
  const fs::path v = t.parent_path() / (t.stem().string() + "_vcan.yaml");
  if (!fs::exists(v))
    throw ConfigError(
        sc.file.string(), "daemon.file",
        "--can needs the daemon config's CAN variant " + v.string() + " (or --can-daemon FILE)");
  return v;
}

// --can: the daemon config's `scenario_controller_set` (dotted keys of the controller config, as in a
// scenario's controller.set; list elements by name) changes the daemon's controller over CAN only,
// written as controller_can.yaml; the key is removed, ciidd never sees it. Every key must exist.
fs::path can_controller_file(YAML::Node& d, const fs::path& dtemplate, const fs::path& controller,
                             const fs::path& out) {
  const YAML::Node set = d["scenario_controller_set"];
  if (!set) return fs::absolute(controller);
  const std::string f = dtemplate.string();
  if (!set.IsMap())
    throw ConfigError(f, "scenario_controller_set", "expected a map of dotted keys to values");
  YAML::Node ctrl = ciid::detail::load_yaml_file(controller.string());
  for (const auto& kv : set) {
    const std::string key = kv.first.as<std::string>();
    const std::string where = "scenario_controller_set." + key;
    YAML::Node node = ctrl;
    std::stringstream ks(key);
    std::vector<std::string> parts;
    for (std::string part; std::getline(ks, part, '.');) parts.push_back(part);
    for (std::size_t i = 0; i < parts.size(); ++i) {
      YAML::Node next;
      if (node.IsSequence()) {
        for (std::size_t k = 0; k < node.size(); ++k)
          if (node[k].IsMap() && node[k]["name"] && node[k]["name"].as<std::string>() == parts[i])
            next = node[k];
      } else if (node.IsMap() && node[parts[i]]) {
        next = node[parts[i]];
      }
      if (!next.IsDefined() || next.IsNull())
        throw ConfigError(f, where, "no '" + parts[i] + "' in " + controller.string());
      if (i + 1 == parts.size()) {
        if (node.IsMap())
          node[parts[i]] = kv.second;
        else
          throw ConfigError(f, where, "a whole list element cannot be replaced");
      } else {
        node.reset(next);
      }
    }
  }
  d.remove("scenario_controller_set");
  const fs::path file = fs::absolute(out / "controller_can.yaml");
  std::ofstream(file) << "# generated by ciid scenario --can from " << controller.string() << " and " << f
                      << " (scenario_controller_set)\n"
                      << YAML::Dump(ctrl) << "\n";
  return file;
}

// Runs the scenario between the ciidd and ciid-sim processes (lockstep over DDS, a domain of their
// own; with `can` the motors on vcan), records the daemon's trace with `ciid record` and streams
// the script's targets, each stamped with its tick, to the daemon, which waits for them
// (lockstep.wait_for_targets).
nlohmann::json run_processes(const scenario::Scenario& sc, const fs::path& out, const Options& o) {
  const bool quiet = o.quiet, can = o.can;
  if (sc.daemon_template.empty())
    throw ConfigError(sc.file.string(), "daemon.file",
                      "needed to run the processes (a ciidd lockstep config)");
  const fs::path dtemplate = can ? can_daemon_template(sc, o.can_daemon) : sc.daemon_template;
  YAML::Node d = ciid::detail::load_yaml_file(dtemplate.string());
  if (can && (!d["io"] || !d["io"]["mode"] || d["io"]["mode"].as<std::string>() != "can"))
    throw ConfigError(dtemplate.string(), "io.mode", "--can needs a daemon config with io.mode can");
  const fs::path base = dtemplate.parent_path();
  auto absol = [&](const std::string& rel) {
    return fs::path(rel).is_absolute() ? rel : fs::weakly_canonical(base / rel).string();
  };
  d["robot"]["model"] = absol(d["robot"]["model"].as<std::string>());
  // Over CAN the scenario's controller.can_set applies (controller_can.yaml), then the daemon config's.
  d["controller"]["file"] =
      can_controller_file(d, dtemplate, can ? sc.controller_can_file : sc.controller_file, out).string();
  d["lockstep"]["enabled"] = true;
  d["lockstep"]["trace_readers"] = 2;  // ciid record and this command (the script's feedback)
  d["lockstep"]["wait_for_targets"] = true;
  d["targets"]["queue"] = 64;
  d["lockstep"]["activate_at_tick"] = 0;
  // After the recording the daemon is stopped (SIGTERM: damping, then motors off, in lockstep
  // with the simulator); 50 ms of damping is enough there and keeps the stop within
  // shutdown.timeout_s on a slow machine (the QEMU guest takes ~60 ms a tick).
  d["safety"]["damping_time_s"] = 0.05;
  // Those 50 ticks cost up to 5 s of wall time in the guest (a Go2 tick over CAN took 25-100 ms
  // there): a 5 s shutdown timeout then fired, and ciidd exited 1 with its motors on.
  d["shutdown"]["timeout_s"] = 60.0;
  // 220..231: clear of the integration tests' 100..219 (DDS domain ids end at 232).
  const int domain = 220 + static_cast<int>(getpid() % 12);
  d["dds"]["domain"] = domain;
  std::vector<std::string> joints;
  for (const auto& mo : d["motors"]) joints.push_back(mo["joint"].as<std::string>());
  const fs::path dfile = out / "daemon.yaml";
  {
    std::ofstream f(dfile);
    f << "# generated by ciid scenario from " << dtemplate.string() << "\n" << YAML::Dump(d) << "\n";
  }
  // The scene: over CAN ciid-sim emulates the daemon's motor drivers and sends the base state
  // (with its contacts) over DDS; the joints then do not go over DDS.
  fs::path scene_file = fs::absolute(sc.scene_file);
  fs::path buses;
  if (can) {
    buses = o.can_buses.empty() ? find_bus_layout(d, dtemplate) : fs::absolute(o.can_buses);
    YAML::Node scene = ciid::detail::load_yaml_file(scene_file.string());
    scene["interfaces"]["can"]["config"] = buses.string();
    scene["interfaces"]["can"]["poll_us"] = 100;
    scene["interfaces"]["dds"]["base_state"] = true;
    scene_file = fs::absolute(out / "scene_can.yaml");
    std::ofstream f(scene_file);
    f << "# generated by ciid scenario from " << sc.scene_file.string()
      << " (motors on CAN: " << buses.string() << ")\n"
      << YAML::Dump(scene) << "\n";
  }
  const fs::path rec = out / "daemon_trace.csv";
  fs::remove(rec);
  std::ostringstream dur;
  dur << sc.duration;
  const pid_t sim = spawn(sibling_exe("sim", "ciid-sim"),
                          {"--config", scene_file.string(), "--lockstep", "--lockstep-timeout", "120"},
                          out / "ciid-sim.log", domain);
  const pid_t daemon =
      spawn(sibling_exe("daemon", "ciidd"),
            {"--config", fs::absolute(dfile).string(), "--set", "dds.domain=" + std::to_string(domain)},
            out / "ciidd.log", domain);
  std::error_code ec;
  // --wait: ciidd publishes its trace only once configured, which takes seconds in the QEMU guest.
  const pid_t record = spawn(fs::read_symlink("/proc/self/exe", ec),
                             {"record", "--duration", dur.str(), "--out", rec.string(), "--wait", "120"},
                             out / "record.log", domain);
  if (!quiet)
    std::cerr << "ciid scenario: ciid-sim, ciidd and ciid record running on DDS domain " << domain
              << (can ? ", the motors on CAN (" + buses.string() + ")" : std::string()) << "\n";
  const auto t0 = std::chrono::steady_clock::now();
  control::Controller c = control::Controller::from_yaml(sc.controller_file.string());
  // The script: this process is a lockstep participant too (the daemon waits for its targets).
  TraceFeed feed;
  feed.dt = c.settings().dt;
  ProcessExtras extra;
  extra.sim_offset = can ? 2 : 1;
  extra.contact_slots =
      static_cast<int>(std::min<std::size_t>(c.make_command().modes.size(), msg::MAX_CONTACTS));
  std::string stream_error;
  std::atomic<bool> abort{false};
  tr::ParticipantOptions po;
  po.domain = static_cast<std::uint32_t>(domain);
  po.name = "ciid-scenario";
  auto part = std::make_unique<tr::Participant>(po);
  tr::SubscriberOptions<msg::Trace> so;
  so.limits.joints = static_cast<std::uint32_t>(joints.size());
  so.on_sample = [&feed](const msg::Trace& t) { feed.on_trace(t); };
  // Every tick, also under load: the daemon's lockstep trace is reliable, and a feed that falls
  // behind holds its writer back (the script observes every tick; a lost one changes the run).
  so.lossless = true;
  auto trace_sub = std::make_unique<tr::Subscriber<msg::Trace>>(*part, so);
  const long steps = std::lround(sc.duration / c.settings().dt) + 1;  // + 1: the step after the last row
  std::thread streamer([&] {
    try {
      extra.phases = stream_script(sc, c, *part, feed, steps, abort, extra.weights);
    } catch (const std::exception& e) {
      stream_error = e.what();
    }
  });
  // The recording ends the run; a daemon or simulator that exits first (a configuration it
  // refused, no SocketCAN) ends it at once, with its own last words rather than a recorder timeout.
  // The bound only keeps a stuck run from hanging: 0.1 s of wall time per tick (0.4 s over CAN:
  // the QEMU guest, ~60 ms a tick, slower when the host is busy).
  int rc_rec = -1, rc_d = -1, rc_s = -1;
  bool d_done = false, s_done = false;
  {
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::seconds(60 + static_cast<long>(sc.duration * (can ? 400 : 100)));
    auto reaped = [](pid_t pid, int& rc) {
      int st = 0;
      if (waitpid(pid, &st, WNOHANG) != pid) return false;
      rc = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0);
      return true;
    };
    for (;;) {
      if (reaped(record, rc_rec)) break;
      d_done = d_done || reaped(daemon, rc_d);
      s_done = s_done || reaped(sim, rc_s);
      if (d_done || s_done || std::chrono::steady_clock::now() > end) {
        kill(record, SIGTERM);
        rc_rec = wait_child(record, std::chrono::seconds(10));
        if (rc_rec == 0) rc_rec = -1;  // cut short: not a complete recording
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  const bool early_d = d_done, early_s = s_done;
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  abort.store(true);
  feed.cv.notify_all();
  streamer.join();
  trace_sub.reset();  // before the participant; no more samples into feed
  part.reset();
  if (!d_done) {
    kill(daemon, SIGTERM);
    rc_d = wait_child(daemon, std::chrono::seconds(90));  // > shutdown.timeout_s
  }
  if (!s_done) {
    kill(sim, SIGTERM);
    rc_s = wait_child(sim, std::chrono::seconds(30));
  }
  auto last_line = [](const fs::path& log) {
    std::ifstream in(log);
    std::string l, last;
    while (std::getline(in, l))
      if (!l.empty()) last = l;
    return last;
  };
  if (early_d)
    throw ConfigError((out / "ciidd.log").string(), "",
                      "ciidd exited (status " + std::to_string(rc_d) +
                          ") before the run ended: " + last_line(out / "ciidd.log"));
  if (early_s)
    throw ConfigError((out / "ciid-sim.log").string(), "",
                      "ciid-sim exited (status " + std::to_string(rc_s) +
                          ") before the run ended: " + last_line(out / "ciid-sim.log"));
  if (rc_rec != 0)
    throw ConfigError(rec.string(), "",
                      "ciid record failed (exit " + std::to_string(rc_rec) + "), see record.log");
  if (!stream_error.empty()) throw ConfigError(sc.file.string(), "script", "target stream: " + stream_error);
  {
    const std::lock_guard<std::mutex> l(feed.m);
    extra.sim = feed.sim;
  }
  const scenario::Trace tr = convert(read_record_csv(rec), c, joints, sc.track_frame, extra);
  // Wall time per phase (from the arrival of each tick's trace): where a slow run's time went.
  nlohmann::json phase_wall = nlohmann::json::object();
  {
    std::map<int, std::pair<double, long>> by_phase;  // phase → (seconds, ticks)
    double prev = -1.0;
    for (const auto& [tick, smp] : extra.sim) {
      const int ph = tick >= 0 && static_cast<std::size_t>(tick) < extra.phases.size()
                         ? extra.phases[static_cast<std::size_t>(tick)]
                         : -1;
      if (prev >= 0.0 && ph >= 0) {
        by_phase[ph].first += smp.arrival_s - prev;
        ++by_phase[ph].second;
      }
      prev = smp.arrival_s;
    }
    for (const auto& [ph, v] : by_phase) {
      const std::string name = static_cast<std::size_t>(ph) < sc.phases.size()
                                   ? sc.phases[static_cast<std::size_t>(ph)].name
                                   : "?";
      phase_wall[name] = {
          {"wall_s", v.first},
          {"ticks", v.second},
          {"ms_per_tick", v.second > 0 ? 1e3 * v.first / static_cast<double>(v.second) : 0.0}};
    }
  }
  std::ofstream(out / "wall_time_by_phase.json") << phase_wall.dump(2) << "\n";  // also when a bound throws
  tr.write_csv(out / "trace.csv");
  nlohmann::json s = scenario::summarize(
      sc, tr, can ? "process lockstep over CAN (ciidd + ciid-sim)" : "process lockstep (ciidd + ciid-sim)",
      true);
  s["wall_time_s"] = wall;
  s["wall_time_by_phase"] = phase_wall;
  s["processes"] = {{"dds_domain", domain},
                    {"ciidd_exit", rc_d},
                    {"ciid_sim_exit", rc_s},
                    {"record_exit", rc_rec},
                    {"daemon_config", dtemplate.string()}};
  if (can) s["processes"]["can_buses"] = buses.string();
  s["note"] =
      can ? "ciidd and ciid-sim as processes in lockstep, the motors on SocketCAN (ciid-sim emulating "
            "the MIT drivers), the base state over DDS; the script's targets sent on "
            "rt/ciid/target_schedule, each for its tick; the trace is the daemon's (ciid record), the "
            "simulator's contacts as ciid-sim sent them with the base state (BaseStateStamped.measured_*); "
            "the daemon runs each tick on the state of the tick before (CAN replies), from tick 1"
          : "ciidd and ciid-sim as processes in lockstep over DDS; the script's targets sent on "
            "rt/ciid/target_schedule, each for its tick; the trace is the daemon's (ciid record), the "
            "simulator's contacts as ciid-sim published them with its state (RobotState.measured_*)";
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
  // The product (ciidd + ciid-sim processes) unless asked for the in-process harness; they run in
  // lockstep only, so --realtime is the harness's.
  if (!o.in_process && !o.realtime) {
    nlohmann::json summary = run_processes(sc, out, o);
    summary["outputs"] = {{"trace", (out / "trace.csv").string()},
                          {"daemon_trace", (out / "daemon_trace.csv").string()}};
    if (!o.no_plot) {
      const int rc = run_plot_script(out / "trace.csv", out, sc.plot,
                                     sc.name + (o.can ? " (ciidd + ciid-sim, CAN)" : " (ciidd + ciid-sim)"));
      summary["outputs"]["plots"] = rc == 0 ? out.string() : "plot failed";
    }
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
  long late_ticks = 0;
  if (o.realtime) {
    mode = "in-process realtime";
    late_ticks = h.run_realtime();
  } else {
    h.run();
  }
  const char* kNote =
      "in-process: the controller library (ciid::control) and the simulator library (ciid::sim) in one "
      "process, not the ciidd and ciid-sim processes (run without --in-process/--realtime for those; they "
      "run in lockstep only)";
  if (o.realtime && !o.in_process && !o.quiet) std::cerr << "ciid scenario: --realtime ran " << kNote << "\n";
  h.trace().write_csv(out / "trace.csv");
  nlohmann::json summary = scenario::summarize(sc, h.trace(), mode);
  summary["wall_time_s"] = h.wall_time_s();
  if (o.realtime) summary["late_ticks"] = late_ticks;  // ticks that ended after their deadline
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
  auto* rt =
      cmd->add_flag("--realtime", o.realtime,
                    "in process, paced at the controller period (wall clock); the processes run in lockstep")
          ->excludes(ls);
  cmd->add_option("--duration", o.duration, "run length in seconds (default: the scenario's)");
  cmd->add_option("--set", o.sets, "key=value: a scenario parameter, or a dotted key of the scenario file")
      ->expected(1)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  cmd->add_option("--out", o.out, "output folder (default out/scenarios/NAME)");
  auto* pr = cmd->add_flag("--processes", o.processes,
                           "ciid-sim and ciidd as processes in lockstep over DDS (the default)");
  auto* ip = cmd->add_flag("--in-process", o.in_process,
                           "the controller and simulator libraries in this process instead of the processes")
                 ->excludes(pr);
  auto* cn =
      cmd->add_flag("--can", o.can,
                    "the processes with ciidd's motors on vcan0.. (ciid-sim emulating the drivers; needs "
                    "vcan: scripts/run-can-tests.sh)")
          ->excludes(ip);
  cmd->add_option(
         "--can-daemon", o.can_daemon,
         "with --can: the ciidd config (io.mode can; default the scenario's daemon config NAME_vcan.yaml)")
      ->needs(cn);
  cmd->add_option(
         "--can-buses", o.can_buses,
         "with --can: ciid-sim's bus layout (default the configs/hw/*vcan*.yaml with the daemon's motors)")
      ->needs(cn);
  pr->excludes(rt);
  cn->excludes(rt);
  cmd->add_flag("--no-plot", o.no_plot, "skip the PNG plots");
  cmd->add_flag("--quiet", o.quiet, "print nothing (the summary is in summary.json)");
  cmd->callback([] { run(o); });
}
const Registrar registrar{"scenario", &add_scenario_command};

}  // namespace
}  // namespace ciid::cli
