#pragma once
// ciidd + ciid-sim in real time (wall-clock paced, no lockstep) for the real-time test and the
// end-to-end benchmark (bench/e2e): the documented command lines, and the figures the daemon
// prints in its final status line (ticks, overruns, wake-up latency, tick duration, state age).
// Nothing here asserts (the benchmark uses it too); pair.hpp gives the standing height.
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include "pair.hpp"  // lockstep::standing_height
#include "process.hpp"

namespace ciid::test::realtime {

using namespace std::chrono_literals;

// The daemon's final status line ("...; ticks N, overruns O (S slots); wake p50/p99/max a/b/c us;
// tick p50/p99/max ...; state age p50/p99/max ..."), microseconds.
struct Figures {
  bool parsed = false;
  unsigned long long ticks = 0, overruns = 0, missed_slots = 0;
  long long wake[3]{}, tick[3]{}, age[3]{};
};

inline Figures parse_status(const std::string& log) {
  Figures f;
  const std::size_t at = log.rfind("; ticks ");
  if (at == std::string::npos) return f;
  const int n =
      std::sscanf(log.c_str() + at,
                  "; ticks %llu, overruns %llu (%llu slots); wake p50/p99/max %lld/%lld/%lld us; tick "
                  "p50/p99/max %lld/%lld/%lld us; state age p50/p99/max %lld/%lld/%lld us",
                  &f.ticks, &f.overruns, &f.missed_slots, &f.wake[0], &f.wake[1], &f.wake[2], &f.tick[0],
                  &f.tick[1], &f.tick[2], &f.age[0], &f.age[1], &f.age[2]);
  f.parsed = n == 12;
  return f;
}

struct Options {
  int domain = 60;
  double seconds = 30;
  bool can = false;  // motors on vcan0..3 (the QEMU guest), base state over DDS
  std::vector<std::string> daemon_sets;
  // ciid-sim under SCHED_FIFO at this priority (chrt, root only), below the daemon's 80: it
  // stands in for hardware, which does not stall when the machine is busy. 0: SCHED_OTHER.
  int sim_priority = 70;
  // CPU layout (taskset, -1: not pinned). others_cpu: every daemon thread but its loop (DDS,
  // publisher and supervisor threads start there; the loop then moves itself to loop.cpu, 1) and
  // the whole simulator, so the loop's core runs the loop alone.
  int others_cpu = -1;
};

struct Pair {
  std::string dir, csv;
  Process sim, daemon, record;
};

// Daemon first (activates on its first valid state), then the simulator holding the robot on its
// stand until the daemon drives it, then the recorder for `seconds` of wall time.
inline Pair start(const Options& o) {
  Pair p;
  char tmpl[] = "/tmp/ciid-realtime-XXXXXX";
  p.dir = mkdtemp(tmpl);
  p.csv = p.dir + "/trace.csv";
  const std::filesystem::path src = CIID_SOURCE_DIR;
  const std::filesystem::path daemon_config =
      src / (o.can ? "configs/daemon/go2_qpcc_lockstep_vcan.yaml" : "configs/daemon/go2_qpcc.yaml");
  const std::filesystem::path scene =
      src / (o.can ? "tests/integration/go2_stand_vcan.yaml" : "configs/scenes/go2_drop.yaml");
  const std::vector<std::pair<std::string, std::string>> env{{"CIID_DDS_DOMAIN", std::to_string(o.domain)}};
  std::vector<std::string> dargs{"--config", daemon_config.string()};
  // This machine is a shared VM: under load everything on it stalls now and then (10-100 ms
  // measured, the SCHED_FIFO loop included, the simulator too), which the 5 ms state deadline
  // rightly turns into damping. The figures, not that reaction, are what is measured here.
  for (const std::string& s :
       {"dds.domain=" + std::to_string(o.domain), std::string("lockstep.activate_at_tick=0"),
        std::string("systemd.notify=false"), std::string("safety.damping_time_s=0.5"),
        std::string("safety.state_deadline_ms=500"), std::string("safety.motor_silent_ticks=500")}) {
    dargs.push_back("--set");
    dargs.push_back(s);
  }
  if (o.can) {
    // The lockstep vcan config, in real time, with the real-time settings of go2_qpcc.yaml.
    for (const char* s : {"lockstep.enabled=false", "lockstep.trace_readers=0", "loop.priority=80",
                          "loop.cpu=1", "loop.lock_memory=true", "controller.solver.time_limit_us=500"}) {
      dargs.push_back("--set");
      dargs.push_back(s);
    }
  }
  for (const auto& s : o.daemon_sets) {
    dargs.push_back("--set");
    dargs.push_back(s);
  }
  const bool taskset = o.others_cpu >= 0 && std::filesystem::exists("/usr/bin/taskset");
  const std::string others = std::to_string(o.others_cpu);
  if (taskset) {
    dargs.insert(dargs.begin(), {"-c", others, CIIDD_PATH});
    p.daemon = spawn("/usr/bin/taskset", dargs, env, p.dir + "/ciidd.log");
  } else {
    p.daemon = spawn(CIIDD_PATH, dargs, env, p.dir + "/ciidd.log");
  }
  std::ostringstream z;
  z.precision(17);
  z << lockstep::standing_height(daemon_config);
  std::vector<std::string> sargs{
      "--config",           scene.string(), "--set",
      "control.mode=zero",  "--set",        "robot.initial.position=[0, 0, " + z.str() + "]",
      "--hold-until-active"};
  const bool chrt = o.sim_priority > 0 && geteuid() == 0 && std::filesystem::exists("/usr/bin/chrt");
  if (chrt) sargs.insert(sargs.begin(), {"-f", std::to_string(o.sim_priority), CIID_SIM_PATH});
  if (taskset) sargs.insert(sargs.begin(), {"-c", others, chrt ? "/usr/bin/chrt" : CIID_SIM_PATH});
  p.sim = spawn(taskset ? "/usr/bin/taskset"
                : chrt  ? "/usr/bin/chrt"
                        : CIID_SIM_PATH,
                sargs, env, p.dir + "/sim.log");
  std::ostringstream secs;
  secs << o.seconds;
  p.record =
      spawn(CIID_CLI_PATH, {"record", "--duration", secs.str(), "--out", p.csv}, env, p.dir + "/record.log");
  return p;
}

inline void stop(Pair& p, double seconds) {
  wait_exit(p.record, std::chrono::milliseconds(static_cast<long>(seconds * 1000)) + 60s);
  terminate(p.daemon);
  wait_exit(p.daemon, 30s);
  terminate(p.sim);
  wait_exit(p.sim, 30s);
}

}  // namespace ciid::test::realtime
