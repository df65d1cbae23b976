#include "realtime.hpp"

#include <time.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <memory>

#include "can_frontend.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/sim/scene.hpp"
#include "ciid/transport/participant.hpp"
#include "dds_frontend.hpp"

namespace ciid::sim {

namespace {

std::int64_t now_ns() noexcept {
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::int64_t>(t.tv_sec) * 1'000'000'000 + t.tv_nsec;
}

timespec to_timespec(std::int64_t ns) noexcept {
  timespec t{};
  t.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
  t.tv_nsec = static_cast<long>(ns % 1'000'000'000);
  return t;
}

template <class T>
T get(const YAML::Node& n, const char* key, T fallback, const std::string& file, const std::string& path) {
  if (!n.IsDefined() || !n.IsMap() || !n[key].IsDefined()) return fallback;
  try {
    return n[key].as<T>();
  } catch (const YAML::Exception& e) {
    throw ConfigError(file, path + "." + key, std::string("bad value: ") + e.what());
  }
}

// n[key] when n is a map holding key, else an undefined node (never a node created on access).
YAML::Node child(const YAML::Node& n, const char* key) {
  if (n.IsDefined() && n.IsMap() && n[key].IsDefined()) return n[key];
  return YAML::Node(YAML::NodeType::Undefined);
}

struct Interfaces {
  bool dds = true;
  DdsFrontendOptions dds_options;
  std::filesystem::path can_config;  // empty: no CAN
  std::int64_t can_poll_ns = 100'000;
};

// `interfaces:` of the scene (docs/scenes.md). Absent: DDS for everything, default domain.
Interfaces parse_interfaces(const Scene& scene) {
  const std::string f = scene.file.string();
  Interfaces in;
  in.dds_options.domain = transport::default_domain();
  const YAML::Node root = child(scene.root, "interfaces");
  if (root.IsDefined() && !root.IsMap()) throw ConfigError(f, "interfaces", "must be a map");
  if (root.IsDefined())
    for (const auto& kv : root) {
      const auto k = kv.first.as<std::string>();
      if (k != "dds" && k != "can") throw ConfigError(f, "interfaces." + k, "unknown interface (dds, can)");
    }
  if (const YAML::Node c = child(root, "can"); c.IsDefined()) {
    const auto cfg = get<std::string>(c, "config", "", f, "interfaces.can");
    if (cfg.empty()) throw ConfigError(f, "interfaces.can.config", "required: the hw bus layout file");
    for (const auto& kv : c) {
      const auto k = kv.first.as<std::string>();
      if (k != "config" && k != "poll_us") throw ConfigError(f, "interfaces.can." + k, "unknown key");
    }
    const double poll_us = get<double>(c, "poll_us", 100.0, f, "interfaces.can");
    if (!(poll_us >= 10.0 && poll_us <= 1000.0))
      throw ConfigError(f, "interfaces.can.poll_us", "must be in [10, 1000] us");
    in.can_poll_ns = static_cast<std::int64_t>(poll_us * 1e3);
    in.can_config = std::filesystem::path(cfg).is_absolute() ? std::filesystem::path(cfg)
                                                             : scene.file.parent_path() / cfg;
  }
  const YAML::Node d = child(root, "dds");
  if (d.IsDefined() && d.IsMap()) {
    for (const auto& kv : d) {
      const auto k = kv.first.as<std::string>();
      if (k != "enabled" && k != "domain" && k != "namespace" && k != "profile" && k != "joints" &&
          k != "base_state" && k != "command_timeout")
        throw ConfigError(f, "interfaces.dds." + k, "unknown key");
    }
  }
  DdsFrontendOptions& o = in.dds_options;
  in.dds = get<bool>(d, "enabled", true, f, "interfaces.dds");
  const int domain = get<int>(d, "domain", static_cast<int>(o.domain), f, "interfaces.dds");
  if (domain < 0 || domain > 232) throw ConfigError(f, "interfaces.dds.domain", "must be in 0..232");
  o.domain = static_cast<std::uint32_t>(domain);
  o.ns = get<std::string>(d, "namespace", "", f, "interfaces.dds");
  o.profile_file = get<std::string>(d, "profile", "", f, "interfaces.dds");
  // With CAN the joints go over the buses; DDS then carries the base state only.
  o.joints = get<bool>(d, "joints", in.can_config.empty(), f, "interfaces.dds");
  o.base_state = get<bool>(d, "base_state", true, f, "interfaces.dds");
  o.command_timeout = get<double>(d, "command_timeout", 0.1, f, "interfaces.dds");
  if (!(o.command_timeout > 0.0) || !std::isfinite(o.command_timeout))
    throw ConfigError(f, "interfaces.dds.command_timeout", "must be > 0 s");
  if (!in.can_config.empty() && in.dds && o.joints)
    throw ConfigError(f, "interfaces.dds.joints", "joints cannot be driven over both CAN and DDS");
  return in;
}

}  // namespace

namespace {
// While waiting for a command the state of the current tick is sent again this often: a sample
// written before the daemon's reader matched is gone (volatile), and the daemon skips repeats.
constexpr std::int64_t kResendNs = 100'000'000;
// Lockstep over CAN: the longest wait, after the tick marker, for a tick's command frames.
constexpr std::int64_t kCanFramesWaitNs = 20'000'000;

// can: the motors on CAN. The DDS command is then only the daemon's tick marker: the drivers
// answer the frames while the simulator waits for it and hold the torque it steps with, and the
// replies carry the state of the tick the command was computed on (as a real driver's reply).
RealtimeReport run_lockstep(const RealtimeOptions& opt, const Scene& scene, Simulator& sim, DdsFrontend& dds,
                            CanFrontend* can, std::int64_t can_poll_ns, const std::atomic<bool>& stop) {
  const dynamics::Model& model = *scene.model;
  const int nj = model.nv - model.joint_v_offset();
  Eigen::VectorXd tau = Eigen::VectorXd::Zero(nj);
  // One daemon tick is 1 ms of physics: round(1 ms / Δt) steps under the same command.
  const std::int64_t steps_per_tick = std::max<std::int64_t>(1, std::llround(1e-3 / scene.settings.dt));
  const double tick_s = static_cast<double>(steps_per_tick) * scene.settings.dt;
  const std::uint64_t max_ticks =
      opt.duration ? static_cast<std::uint64_t>(std::llround(*opt.duration / tick_s)) : UINT64_MAX;
  const auto give_up_ns = static_cast<std::int64_t>(opt.lockstep_timeout * 1e9);
  RealtimeReport r;
  const std::int64_t t0 = now_ns();
  if (opt.on_loop_enter) opt.on_loop_enter();
  std::uint64_t tick = 0;
  dds.publish(sim.q(), sim.v(), sim.applied_torque(), t0, tick);
  std::int64_t waiting_since = now_ns();
  std::int64_t next_resend = waiting_since + kResendNs;
  // The emulated drivers run on the lockstep clock (1 s + tick x 1 ms, the daemon's): their CAN
  // timeout counts simulated time, so a slow tick (a loaded machine, the QEMU guest) is not a
  // lost command, and what they do is the same every run.
  auto driver_clock = [&tick] { return 1'000'000'000 + static_cast<std::int64_t>(tick) * 1'000'000; };
  while (!stop.load(std::memory_order_relaxed) && tick < max_ticks) {
    // With CAN the wait is cut into poll intervals, the drivers answering in between.
    std::int64_t now = now_ns();
    if (can) can->service(driver_clock());
    const std::int64_t wait_until = can ? std::min(next_resend, now + can_poll_ns) : next_resend;
    if (!dds.wait_command(tick, wait_until, stop)) {
      if (stop.load(std::memory_order_relaxed)) break;
      now = now_ns();
      if (now < next_resend) continue;
      if (give_up_ns > 0 && now - waiting_since > give_up_ns) {
        r.lockstep_gave_up = true;
        break;
      }
      dds.publish(sim.q(), sim.v(), sim.applied_torque(), now, tick);
      ++r.state_resends;
      next_resend = now + kResendNs;
      continue;
    }
    if (can) {
      // The frames of this tick went out before the marker, but the marker can still overtake
      // them (vcan hands the delivery to the receive softirq, which a loaded kernel defers to
      // ksoftirqd). Stepping before they arrived would apply the previous tick's torque and answer
      // them a tick late: wait for every motor's command, bounded on the wall clock.
      can->service(driver_clock());
      const std::int64_t give_up = now_ns() + kCanFramesWaitNs;
      while (!can->every_motor_commanded() && now_ns() < give_up) {
        const timespec ts{0, 20'000};
        nanosleep(&ts, nullptr);
        can->service(driver_clock());
      }
      if (!can->every_motor_commanded()) ++r.can_commands_missing;
      can->mark_commands();
    }
    for (std::int64_t s = 0; s < steps_per_tick; ++s) {
      if (can)
        can->torque(driver_clock(), tau);
      else
        dds.lockstep_torque(sim.q(), sim.v(), tau);
      sim.set_torque(tau);
      if (sim.step() == StepStatus::kFailed) ++r.steps_failed;
      ++r.steps;
    }
    ++r.commands_applied;
    // The scene's fault schedule on sim time, as in real time (a frozen state stream makes the
    // daemon's bounded wait expire: each such tick costs lockstep.timeout_ms of wall time).
    dds.set_stream_faults(stream_faults(scene.faults, sim.time()));
    if (can) {
      can->set_state(sim.q(), sim.v());
      can->update_faults(sim.time());
    }
    ++tick;
    waiting_since = now_ns();
    next_resend = waiting_since + kResendNs;
    dds.publish(sim.q(), sim.v(), sim.applied_torque(), waiting_since, tick);
  }
  if (opt.on_loop_exit) opt.on_loop_exit();
  r.ticks = tick;
  r.wall_time_s = static_cast<double>(now_ns() - t0) * 1e-9;
  r.states_published = dds.states_published();
  return r;
}
}  // namespace

RealtimeReport run_realtime(const RealtimeOptions& opt, const std::atomic<bool>& stop) {
  // ---- configure time ----
  const Scene scene = load_scene(opt.config, opt.overrides);
  std::unique_ptr<Simulator> sim = make_simulator(scene);
  Interfaces in = parse_interfaces(scene);
  if (opt.lockstep) {
    // The tick marker (MotorCommand.tick) and the state or base state always go over DDS.
    if (!in.dds) throw ConfigError(opt.config, "interfaces.dds.enabled", "lockstep needs the DDS interface");
    in.dds_options.lockstep = true;
  }
  const dynamics::Model& model = *scene.model;
  std::unique_ptr<DdsFrontend> dds;
  if (in.dds) {
    try {
      dds = std::make_unique<DdsFrontend>(model, in.dds_options);
    } catch (const ConfigError& e) {
      throw ConfigError(opt.config, "interfaces.dds", e.what());
    }
  }
  std::unique_ptr<CanFrontend> can;
  if (!in.can_config.empty()) {
    can = std::make_unique<CanFrontend>(model, in.can_config, scene.faults, opt.config);
    can->set_state(sim->q(), sim->v());
    can->update_faults(sim->time());
  }
  check_fault_interfaces(scene.faults, can != nullptr, dds && dds->joints(),
                         dds && model.floating_base && in.dds_options.base_state, opt.config);
  if (opt.duration && (!(*opt.duration >= 0.0) || !std::isfinite(*opt.duration)))
    throw ConfigError(opt.config, "duration", "must be >= 0");
  if (opt.lockstep) return run_lockstep(opt, scene, *sim, *dds, can.get(), in.can_poll_ns, stop);

  const int nj = model.nv - model.joint_v_offset();
  Eigen::VectorXd tau = Eigen::VectorXd::Zero(nj);
  const auto period_ns = static_cast<std::int64_t>(std::llround(scene.settings.dt * 1e9));
  // The state stream runs at 1 kHz whatever Δt is (the daemon's rate).
  const std::int64_t publish_every = std::max<std::int64_t>(1, std::llround(1e-3 / scene.settings.dt));
  const std::int64_t t0 = now_ns();
  const std::int64_t end_ns =
      opt.duration ? t0 + static_cast<std::int64_t>(std::llround(*opt.duration * 1e9)) : INT64_MAX;

  // ---- real time: no allocation, no lock, no log ----
  RealtimeReport r;
  std::int64_t deadline = t0;
  std::int64_t slot = 0;
  if (opt.on_loop_enter) opt.on_loop_enter();
  // Publish the initial state first so a daemon can start from it.
  if (dds) dds->publish(sim->q(), sim->v(), sim->applied_torque(), t0);
  while (!stop.load(std::memory_order_relaxed)) {
    deadline += period_ns;
    ++slot;
    if (can) {
      // The drivers answer between steps too: poll the buses every poll_ns until the deadline.
      for (std::int64_t t = now_ns(); t < deadline && !stop.load(std::memory_order_relaxed); t = now_ns()) {
        can->service(t);
        const timespec ts = to_timespec(std::min(deadline, t + in.can_poll_ns));
        clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr);
      }
    } else {
      const timespec ts = to_timespec(deadline);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
        if (stop.load(std::memory_order_relaxed)) break;
      }
    }
    if (stop.load(std::memory_order_relaxed)) break;
    const std::int64_t now = now_ns();
    if (now >= end_ns) break;

    if (can) {
      can->service(now);
      can->torque(now, tau);
    } else if (dds && dds->joints()) {
      if (dds->command_torque(sim->q(), sim->v(), now, tau))
        ++r.commands_applied;
      else
        ++r.command_timeouts;
    } else {
      tau.setZero();
    }
    sim->set_torque(tau);
    if (sim->step() == StepStatus::kFailed) ++r.steps_failed;
    ++r.steps;
    if (can) can->set_state(sim->q(), sim->v());
    if (can) can->update_faults(sim->time());  // the scene's fault schedule, on sim time
    if (dds) dds->set_stream_faults(stream_faults(scene.faults, sim->time()));
    const std::int64_t after = now_ns();
    if (dds && slot % publish_every == 0) dds->publish(sim->q(), sim->v(), sim->applied_torque(), after);
    // Late: skip the missed slots (the physics then runs slower than the wall clock, as a
    // loaded machine would make it) rather than burst steps to catch up.
    if (after > deadline + period_ns) {
      const std::int64_t missed = (after - deadline) / period_ns;
      r.overruns += static_cast<std::uint64_t>(missed);
      deadline += missed * period_ns;
      slot += missed;
    }
  }
  if (opt.on_loop_exit) opt.on_loop_exit();
  r.wall_time_s = static_cast<double>(now_ns() - t0) * 1e-9;
  if (dds) r.states_published = dds->states_published();
  return r;
}

}  // namespace ciid::sim
