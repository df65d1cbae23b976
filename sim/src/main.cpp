// ciid-sim: the robot emulator. --offline runs a scene with no daemon attached and reports;
// without it the scene runs facing a daemon (realtime.hpp): in real time, or with --lockstep one
// 1 ms tick per daemon tick (deterministic).
#include <signal.h>
#include <CLI/CLI.hpp>

#include <atomic>
#include <iostream>

#include "ciid/common/config_error.hpp"
#include "ciid/sim/offline.hpp"
#include "realtime.hpp"

namespace {
std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

int run_realtime_mode(const ciid::sim::OfflineOptions& o, double duration, bool lockstep,
                      double lockstep_timeout) {
  struct sigaction sa {};
  sa.sa_handler = on_signal;  // no SA_RESTART: clock_nanosleep returns EINTR and the loop sees the flag
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  ciid::sim::RealtimeOptions r;
  r.config = o.config;
  r.overrides = o.overrides;
  if (duration >= 0.0) r.duration = duration;
  r.lockstep = lockstep;
  r.lockstep_timeout = lockstep_timeout;
  try {
    const ciid::sim::RealtimeReport rep = ciid::sim::run_realtime(r, g_stop);
    if (lockstep) {
      std::cerr << "ciid-sim: lockstep: " << rep.ticks << " ticks (" << rep.steps << " steps) in "
                << rep.wall_time_s << " s, " << rep.state_resends << " states sent again while waiting, "
                << rep.can_commands_missing << " ticks without every CAN command"
                << (rep.lockstep_gave_up ? ", gave up: no command within --lockstep-timeout" : "") << "\n";
      return rep.steps_failed > 0 || rep.lockstep_gave_up ? 1 : 0;
    }
    std::cerr << "ciid-sim: " << rep.steps << " steps in " << rep.wall_time_s << " s, " << rep.overruns
              << " overruns, " << rep.states_published << " states published, " << rep.commands_applied
              << " steps commanded, " << rep.command_timeouts << " at zero torque (no fresh command)\n";
    return rep.steps_failed > 0 ? 1 : 0;
  } catch (const ciid::ConfigError& e) {
    std::cerr << "ciid-sim: " << e.what() << '\n';
    return 2;
  }
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ciid-sim: rigid-body simulator with frictional contact, emulating ciid's robots"};
  bool offline = false, json = false;
  ciid::sim::OfflineOptions o;
  double duration = -1.0, lockstep_timeout = 0.0;
  bool lockstep = false;
  app.add_flag("--offline", offline, "run the scene with no daemon attached, as fast as possible");
  app.add_option("--config", o.config, "scene YAML (see docs/scenes.md)")
      ->required()
      ->check(CLI::ExistingFile);
  app.add_option("--set", o.overrides, "override a scene value: key=value (repeatable)");
  app.add_option("--duration", duration,
                 "offline: simulated time in seconds (default: the scene's); real time: wall-clock seconds "
                 "(default: until SIGINT/SIGTERM)");
  app.add_flag("--lockstep", lockstep,
               "advance one 1 ms tick per daemon command (MotorCommand.tick) instead of the wall clock; "
               "deterministic. --duration is then simulated time");
  app.add_option(
         "--lockstep-timeout", lockstep_timeout,
         "lockstep: exit 1 after this many seconds without the next command (default 0: wait until a signal)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--out", o.out_csv, "write the trajectory (t, q, v, contact impulses) to this CSV");
  app.add_flag("--json", json, "print the summary as JSON");
  CLI11_PARSE(app, argc, argv);
  if (!offline) return run_realtime_mode(o, duration, lockstep, lockstep_timeout);
  if (duration >= 0.0) o.duration = duration;
  try {
    const nlohmann::json s = ciid::sim::run_offline(o);
    if (json) {
      std::cout << s.dump(2) << '\n';
    } else {
      std::cout << "scene " << s["scene"].get<std::string>() << " (" << s["robot"].get<std::string>() << "), "
                << s["steps"] << " steps of " << s["dt"] << " s with " << s["solver"].get<std::string>()
                << "\n"
                << "  energy " << s["energy_start"] << " -> " << s["energy_end"] << " J, max penetration "
                << s["max_penetration"] << " m, contacts per step " << s["contacts_per_step"]["min"] << ".."
                << s["contacts_per_step"]["max"] << "\n"
                << "  wall time " << s["wall_time_s"] << " s (" << s["real_time_factor"] << "x real time)\n";
    }
    return s["solver_stats"]["steps_failed"].get<long>() > 0 ? 1 : 0;
  } catch (const ciid::ConfigError& e) {
    std::cerr << "ciid-sim: " << e.what() << '\n';
    return 2;
  }
}
