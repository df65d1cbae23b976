// ciidd: the 1 kHz control daemon. `ciidd --config FILE.yaml [--set key=value ...] [--check]`.
// Exit codes: 0 clean (including a completed SIGTERM shutdown), 1 run-time failure, 2 bad
// configuration or arguments.
#include <execinfo.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <exception>
#include <functional>
#include <iostream>
#include <memory>
#include <sstream>
#include <thread>

#include "ciid/common/config_error.hpp"
#include "ciid/daemon/builtin.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/daemon/loop_runner.hpp"
#include "ciid/daemon/qpcc_controller.hpp"
#include "ciid/daemon/systemd_notify.hpp"
#include "ciid/qpcc/qpcc.hpp"
#if CIID_DAEMON_HAVE_DDS
#include "ciid/daemon/dds_io.hpp"
#endif
#if CIID_DAEMON_HAVE_CAN
#include "ciid/daemon/can_io.hpp"
#endif

using namespace ciid::daemon;

namespace {

// Lockstep start: how long the matched trace readers get to match the daemon's writer in turn.
constexpr std::chrono::milliseconds kTraceReaderSettle{1000};

// After the final status the motors are off and everything is reported; what is left is tearing
// down the DDS entities, where Fast DDS 2.9 has two known failures, both guarded here:
// - a reliable writer deleted with unacknowledged samples can hang for good (docs/daemon.md):
//   past kTeardownTimeout the process exits without finishing (with the exit code it had), rather
//   than wait for systemd's stop timeout (15 s) to kill it;
// - after a peer's SIGKILL, Fast DDS's data-sharing listener thread (DataSharingListener::run),
//   woken (most likely by the teardown stopping it), re-locks the shared notification mutex the
//   dead writer held: Fast DDS builds boost::interprocess with a 1 s lock timeout, the lock throws
//   "Interprocess mutex timeout ... owner died", nothing in that thread catches it, and
//   std::terminate aborts (rc 134). The handler prints the exception and a backtrace and exits
//   with the exit code.
// Either leaves Fast DDS's files in /dev/shm, which the next start recovers from.
constexpr std::chrono::seconds kTeardownTimeout{5};
int g_teardown_exit_code = 0;

void write_stderr(const char* s) noexcept {
  [[maybe_unused]] const auto n = ::write(STDERR_FILENO, s, std::strlen(s));
}

[[noreturn]] void teardown_terminate() noexcept {
  write_stderr("ciidd: Fast DDS failed during teardown (motors already off): ");
  try {
    if (const std::exception_ptr e = std::current_exception()) std::rethrow_exception(e);
    write_stderr("std::terminate without an exception");
  } catch (const std::exception& e) {
    write_stderr(e.what());
  } catch (...) {
    write_stderr("unknown exception");
  }
  write_stderr("\n");
  // Where it was thrown from (Fast DDS's exported symbols; no allocation).
  void* frames[48];
  ::backtrace_symbols_fd(frames, ::backtrace(frames, 48), STDERR_FILENO);
  ::_exit(g_teardown_exit_code);
}

void guard_teardown(int exit_code) {
  g_teardown_exit_code = exit_code;
  std::set_terminate(teardown_terminate);
  std::thread([exit_code] {
    std::this_thread::sleep_for(kTeardownTimeout);
    write_stderr("ciidd: DDS teardown did not finish within 5 s: exiting without it\n");
    ::_exit(exit_code);
  }).detach();
}

std::string status_line(const DaemonCore& core, const LoopRunner& loop) {
  const CoreDiagnostics d = core.diagnostics();
  const LoopStats s = loop.stats();
  std::ostringstream os;
  os << "mode " << to_string(d.mode) << (d.motors_enabled ? " (motors on)" : " (motors off)");
  if (d.faults.any()) {
    os << "; faults";
    for (std::size_t i = 0; i < kFaultKindCount; ++i)
      if (d.faults.has(static_cast<FaultKind>(i))) os << " " << to_string(static_cast<FaultKind>(i));
  }
  os << "; ticks " << s.ticks << ", overruns " << s.overruns << " (" << s.missed_slots << " slots)"
     << "; wake p50/p99/max " << s.wake_latency.p50_ns / 1000 << "/" << s.wake_latency.p99_ns / 1000 << "/"
     << s.wake_latency.max_ns / 1000 << " us; tick p50/p99/max " << s.tick_duration.p50_ns / 1000 << "/"
     << s.tick_duration.p99_ns / 1000 << "/" << s.tick_duration.max_ns / 1000 << " us";
  os << "; state age p50/p99/max " << d.state_age.p50_ns / 1000 << "/" << d.state_age.p99_ns / 1000 << "/"
     << d.state_age.max_ns / 1000 << " us";
  if (s.lockstep) os << "; lockstep, " << s.lockstep_timeouts << " timeouts";
  if (s.thread.minor_faults >= 0)
    os << "; loop thread: " << s.thread.minor_faults << " page faults (" << s.thread.major_faults
       << " major), " << s.thread.involuntary_switches << " involuntary switches";
  os << "; controller failures " << d.controller_failures << ", targets " << d.targets_accepted
     << " accepted " << d.targets_rejected << " rejected";
  // Solves by outcome (a QPCC controller's; nothing for one that does not solve) and the
  // controller step's time: a tick stopped at the solver's time limit is counted here.
  std::uint64_t solves = 0;
  for (const std::uint64_t c : d.solver_status_ticks) solves += c;
  if (solves > 0) {
    os << "; solves " << solves;
    for (std::size_t i = 0; i < d.solver_status_ticks.size(); ++i)
      if (d.solver_status_ticks[i] > 0 && i != static_cast<std::size_t>(ciid::qpcc::Status::Solved))
        os << ", " << ciid::qpcc::to_string(static_cast<ciid::qpcc::Status>(i)) << " "
           << d.solver_status_ticks[i];
    os << "; step p50/p99/max " << d.solve_time.p50_ns / 1000 << "/" << d.solve_time.p99_ns / 1000 << "/"
       << d.solve_time.max_ns / 1000 << " us";
  }
  return os.str();
}

int run(const DaemonConfig& cfg) {
  // Before any thread exists, so every thread inherits the blocked mask and only wait() sees them.
  const ShutdownSignals signals;
  const std::size_t n = cfg.motors.size();
  const double period_s = static_cast<double>(cfg.loop.period_ns) * 1e-9;

  auto controller = make_controller(cfg);

  std::unique_ptr<RobotIo> io;
  LockstepSync* sync = nullptr;
  std::function<void(const DaemonCore&, const LoopRunner&, double)> publish_diagnostics;
#if CIID_DAEMON_HAVE_DDS
  DdsIo* dds_raw = nullptr;
  auto make_dds = [&] {
    auto dds = std::make_unique<DdsIo>(dds_io_options(cfg));
    dds_raw = dds.get();
    publish_diagnostics = [raw = dds_raw](const DaemonCore& core, const LoopRunner& loop, double rate) {
      const LoopStats s = loop.stats();
      DiagnosticsInput in;
      in.ticks = s.ticks;
      in.overruns = s.overruns;
      in.lockstep_timeouts = s.lockstep_timeouts;
      in.lockstep = s.lockstep;
      in.rate_hz = rate;
      in.wake = s.wake_latency;
      in.tick = s.tick_duration;
      in.core = core.diagnostics();
      in.mode = in.core.mode;
      raw->publish_diagnostics(in);
    };
    if (cfg.lockstep.enabled) sync = dds_raw;
    return dds;
  };
#endif
  switch (cfg.io) {
    case IoMode::kLoopback:
      io = std::make_unique<LoopbackIo>(n, 0.02, period_s);
      break;
    case IoMode::kDds: {
#if CIID_DAEMON_HAVE_DDS
      io = make_dds();
      break;
#else
      throw ciid::ConfigError(cfg.file.string(), "io.mode", "dds: this build has no DDS transport");
#endif
    }
    case IoMode::kCan:
#if CIID_DAEMON_HAVE_CAN && CIID_DAEMON_HAVE_DDS
    {
      // Motors on CAN; base state, targets, mode requests, trace and diagnostics over DDS.
      auto can = std::make_unique<CanIo>(cfg);
      if (cfg.lockstep.enabled) can->set_lockstep(100'000'000);
      io = std::make_unique<CanDdsIo>(std::move(can), make_dds());
    } break;
#else
      throw ciid::ConfigError(cfg.file.string(), "io.mode", "can: this build has no CAN drivers or no DDS");
#endif
  }
  DaemonCore core(make_core_settings(cfg), *io, *controller);
  LoopSettings ls = cfg.loop;
  ls.lockstep_timeout_ns = cfg.lockstep.timeout_ns;
#if CIID_DAEMON_HAVE_DDS
  if (sync != nullptr) {
    // Tick 0 waits for the simulator; with trace_readers, also for the recorders, so a recording
    // starts at tick 0 and two runs can be compared row by row.
    std::cerr << "ciidd: lockstep: waiting for the simulator"
              << (cfg.lockstep.trace_readers
                      ? " and " + std::to_string(cfg.lockstep.trace_readers) + " trace reader(s)"
                      : "")
              << "\n";
    // In slices, so a signal meanwhile stops the daemon at once (nothing to damp yet).
    const auto give_up = std::chrono::steady_clock::now() +
                         std::chrono::milliseconds(static_cast<long>(cfg.lockstep.start_timeout_s * 1000));
    while (!dds_raw->wait_for_peers(cfg.lockstep.trace_readers, std::chrono::milliseconds(100))) {
      if (const int sig = signals.wait(std::chrono::milliseconds(1)); sig != 0) {
        std::cerr << "ciidd: signal " << sig << " before the first tick: exiting\n";
        return 0;
      }
      if (std::chrono::steady_clock::now() > give_up) {
        std::cerr << "ciidd: lockstep: no simulator (or trace reader) matched within "
                  << cfg.lockstep.start_timeout_s << " s (lockstep.start_timeout_s)\n";
        return 1;
      }
    }
    // The writer sees a reader match before that reader has matched the writer (the two sides
    // discover each other separately); traces sent in between are dropped by the reader, which
    // cost a loaded CI run its first 4 ticks. Give the readers' side time to match too.
    if (cfg.lockstep.trace_readers > 0 && signals.wait(kTraceReaderSettle) != 0) return 0;
  }
#endif
  LoopRunner loop(ls, core, sync);
  const RtSetupReport rt = loop.start();
  for (const auto& w : rt.warnings) std::cerr << "ciidd: warning: " << w << "\n";
  std::cerr << "ciidd: loop running at " << cfg.rate_hz << " Hz" << (sync ? " (lockstep)" : "")
            << (rt.scheduler_applied ? ", SCHED_FIFO " + std::to_string(cfg.loop.priority) : ", SCHED_OTHER")
            << (rt.affinity_applied ? ", cpu " + std::to_string(cfg.loop.cpu) : "")
            << (rt.memory_locked ? ", memory locked" : "") << "\n";

  const Notifier notifier(cfg.systemd.notify);
  Supervisor supervisor(
      notifier,
      {notifier.watchdog_interval(),
       std::chrono::milliseconds(static_cast<long>(cfg.systemd.status_period_s * 1000))},
      [&loop] { return loop.heartbeat(); }, [&] { return status_line(core, loop); });
  supervisor.start();
  notifier.ready(status_line(core, loop));

  int exit_code = 0;
  // This thread publishes diagnostics at 10 Hz between signal checks (the only writer of that topic).
  auto last = std::chrono::steady_clock::now();
  std::uint64_t last_ticks = 0;
  for (;;) {
    const int sig = signals.wait(std::chrono::milliseconds(100));
    if (publish_diagnostics) {
      const auto now = std::chrono::steady_clock::now();
      const std::uint64_t ticks = loop.stats().ticks;
      const double dt = std::chrono::duration<double>(now - last).count();
      publish_diagnostics(core, loop, dt > 0 ? static_cast<double>(ticks - last_ticks) / dt : 0.0);
      last = now;
      last_ticks = ticks;
    }
    if (sig != 0) {
      std::cerr << "ciidd: signal " << sig << ": damping, then disabling motors\n";
      notifier.stopping("stopping: damping then disabling motors");
      core.requests().post(Request::kShutdown);
      break;
    }
    if (!loop.running()) {
      std::cerr << "ciidd: the loop ended unexpectedly\n";
      exit_code = 1;
      break;
    }
  }
  // Wait for damping to run its course; a second signal turns the stop into an e-stop.
  const auto deadline = std::chrono::steady_clock::now() +
                        std::chrono::milliseconds(static_cast<long>(cfg.shutdown_timeout_s * 1000));
  while (loop.running() && std::chrono::steady_clock::now() < deadline) {
    if (signals.wait(std::chrono::milliseconds(20)) != 0) core.requests().post(Request::kEStop);
  }
  const bool completed = core.diagnostics().shutdown_complete;
  loop.request_stop();
  loop.join();
  supervisor.stop();
  // The loop is stopped: this thread now owns the I/O. Whatever happened, leave the motors off.
  std::vector<JointCommand> zero(n);
  io->write(zero, false, core.mode());
  if (!completed) {
    std::cerr << "ciidd: shutdown timed out after " << cfg.shutdown_timeout_s << " s; motors disabled\n";
    exit_code = 1;
  }
  std::cerr << "ciidd: " << status_line(core, loop) << "\n";
#if CIID_DAEMON_HAVE_DDS
  if (dds_raw != nullptr) {
    // Lockstep: the last ticks reach the recorders before the writer goes (bounded).
    const bool flushed = dds_raw->flush_trace(std::chrono::milliseconds(1000));
    const TraceCounters t = dds_raw->trace_counters();
    std::cerr << "ciidd: trace (" << (t.reliable ? "reliable" : "best effort") << "): " << t.published
              << " published, " << t.dropped << " dropped";
    if (t.reliable) std::cerr << ", " << t.loop_waits << " ticks waited for a slow reader";
    // A reliable reader still behind at exit is what makes the writer's teardown risky (Fast DDS
    // 2.9, docs/daemon.md "Teardown"): say so, then the writer waits up to 2 s more.
    if (t.reliable && !flushed) std::cerr << "; not yet acknowledged by every reader";
    std::cerr << "\n";
    guard_teardown(exit_code);
  }
#endif
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ciidd: the ciid 1 kHz control daemon"};
  std::string config;
  std::vector<std::string> sets;
  bool check = false;
  app.add_option("--config,-c", config, "daemon configuration (YAML)")->required();
  app.add_option("--set", sets, "override a key: --set loop.priority=80 (repeatable)");
  app.add_flag("--check", check, "validate the configuration and exit");
  app.set_version_flag("--version", std::string("ciidd ") + CIID_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  try {
    const DaemonConfig cfg = load_config(config, sets);
    if (check) {
#if CIID_DAEMON_HAVE_CAN
      if (cfg.io == IoMode::kCan) hw_config(cfg);  // ids, ranges and bus load, without opening buses
#endif
      (void)make_controller(cfg);  // the controller file, its model and the joint map
      std::cout << summarize(cfg) << "configuration OK\n";
      return 0;
    }
    return run(cfg);
  } catch (const ciid::ConfigError& e) {
    std::cerr << "ciidd: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "ciidd: error: " << e.what() << "\n";
    return 1;
  }
}
