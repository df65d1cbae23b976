#pragma once
// One lockstep pair (ciid-sim + ciidd + `ciid record`) as three processes, and the checks every
// integration run makes: the robot stands, zero overruns and lockstep timeouts, no trace sample
// lost, and two runs equal bit for bit except the wall-clock measurements.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sstream>

#include "ciid/daemon/config.hpp"
#include "ciid/daemon/qpcc_controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "go2_standing.hpp"
#include "process.hpp"
#include "test_paths.hpp"
#include "trace_csv.hpp"

namespace ciid::test::lockstep {

using namespace std::chrono_literals;

constexpr int kTicks = 10'000;  // 10 s at 1 kHz

// Base height at which the Go2's feet (spheres r = 0.022 m) touch z = 0 in the posture target of
// the daemon config's QPCC controller, so the run starts standing (the daemon activates at once).
inline double standing_height(
    const std::filesystem::path& daemon_config = ciid::test::config_path("daemon/go2_qpcc.yaml")) {
  const auto cfg = ciid::daemon::load_config(daemon_config);
  const auto ctrl = ciid::daemon::QpccController::from_config(cfg);
  const ciid::control::Controller& c = ctrl->controller();
  const ciid::dynamics::Model& m = c.model();
  return go2_standing_height(m, ctrl->targets()[static_cast<std::size_t>(c.task_index("posture"))].joints_q);
}

struct Pair {
  std::string dir, csv;
  Process sim, daemon, record;
};

// The documented lockstep command lines (docs/daemon.md "Lockstep"): scene and daemon config
// relative to the source tree.
inline Pair start_pair(int domain, double z0, const std::string& scene, const std::string& daemon_config,
                       const std::string& record_seconds = "10", const std::string& damping_s = "0.5") {
  Pair p;
  char tmpl[] = "/tmp/ciid-lockstep-XXXXXX";
  p.dir = mkdtemp(tmpl);
  p.csv = p.dir + "/trace.csv";
  const std::vector<std::pair<std::string, std::string>> env{{"CIID_DDS_DOMAIN", std::to_string(domain)}};
  std::ostringstream z;
  z.precision(17);
  z << z0;
  p.sim = ciid::test::spawn(
      CIID_SIM_PATH,
      {"--config", (ciid::test::source_dir() / scene).string(), "--set", "control.mode=zero", "--set",
       "robot.initial.position=[0, 0, " + z.str() + "]", "--lockstep", "--lockstep-timeout", "120"},
      env, p.dir + "/sim.log");
  p.daemon = ciid::test::spawn(
      CIIDD_PATH,
      {"--config", (ciid::test::source_dir() / daemon_config).string(), "--set",
       "dds.domain=" + std::to_string(domain), "--set", "safety.damping_time_s=" + damping_s},
      env, p.dir + "/ciidd.log");
  p.record = ciid::test::spawn(CIID_CLI_PATH, {"record", "--duration", record_seconds, "--out", p.csv}, env,
                               p.dir + "/record.log");
  return p;
}

// Waits for the recording, then stops the daemon (SIGTERM: damping, exit 0) and the simulator.
inline void stop_pair(Pair& p) {
  ciid::test::wait_exit(p.record, 900s);
  ciid::test::terminate(p.daemon);
  ciid::test::wait_exit(p.daemon, 60s);
  ciid::test::terminate(p.sim);
  ciid::test::wait_exit(p.sim, 30s);
}

// The recorder's CSV (trace_csv.hpp), as these checks have always read it.
using ciid::test::Csv;
using ciid::test::read_csv;

// Everything one run must show on its own. Rows before `first_active` are only checked for
// completeness (over CAN tick 0 has no motor reply yet, so the daemon activates at tick 1).
inline void check_run(const Pair& p, const Csv& t, std::size_t first_active = 0) {
  SCOPED_TRACE(p.dir);
  const std::string dlog = ciid::test::read_file(p.dir + "/ciidd.log");
  const std::string slog = ciid::test::read_file(p.dir + "/sim.log");
  const std::string rlog = ciid::test::read_file(p.dir + "/record.log");
  EXPECT_EQ(p.record.status, 0) << rlog;
  EXPECT_EQ(p.daemon.status, 0) << dlog;
  EXPECT_EQ(p.sim.status, 0) << slog;
  EXPECT_NE(rlog.find("recorded 10000 ticks"), std::string::npos) << rlog;
  // Rows before the first active one carry other counts (no tasks, no contacts): the recorder
  // then adds how many rows differ from the first.
  EXPECT_NE(rlog.find(first_active == 0 ? "(0 lost in transport, 0 dropped by the recorder, 0 invalid)"
                                        : "(0 lost in transport, 0 dropped by the recorder, 0 invalid"),
            std::string::npos)
      << rlog;
  // Lockstep: the trace is reliable end to end (the daemon's writer, the recorder's reader), and
  // the daemon dropped none of it (no bounded wait for the recorder expired).
  EXPECT_NE(rlog.find("from a reliable (lockstep) trace"), std::string::npos) << rlog;
  EXPECT_NE(dlog.find("trace (reliable): "), std::string::npos) << dlog;
  EXPECT_NE(dlog.find(" published, 0 dropped"), std::string::npos) << dlog;
  EXPECT_NE(dlog.find("overruns 0 (0 slots)"), std::string::npos) << dlog;
  EXPECT_NE(dlog.find("lockstep, 0 timeouts"), std::string::npos) << dlog;
  EXPECT_NE(dlog.find("controller failures 0,"), std::string::npos) << dlog;

  ASSERT_EQ(t.rows.size(), static_cast<std::size_t>(kTicks));
  const int seq = t.col("seq"), mode = t.col("mode"), pz = t.col("base_pz"), qw = t.col("base_qw"),
            time = t.col("time"), status = t.col("solver_status");
  ASSERT_GE(seq, 0);
  ASSERT_GE(pz, 0);
  ASSERT_GE(status, 0);
  double min_z = 1e9, max_err = 0, min_qw = 1;
  for (std::size_t k = 0; k < t.rows.size(); ++k) {
    ASSERT_EQ(t.rows[k][static_cast<std::size_t>(seq)], std::to_string(k + 1)) << "a tick is missing";
    ASSERT_NEAR(t.num(k, time), static_cast<double>(k) * 1e-3, 1e-12) << "lockstep clock at row " << k;
    if (k < first_active) continue;
    ASSERT_EQ(t.rows[k][static_cast<std::size_t>(mode)], "1") << "not active at tick " << k;  // MODE_ACTIVATE
    // qpcc::Status: 1 Solved, 2 MaxIterations (both give usable torques); never a failure.
    const double st = t.num(k, status);
    ASSERT_TRUE(st == 1 || st == 2) << "solver status " << st << " at tick " << k;
    for (int j = 0; j < 12; ++j) ASSERT_TRUE(std::isfinite(t.num(k, t.col("tau" + std::to_string(j)))));
    const double z = t.num(k, pz);
    min_z = std::min(min_z, z);
    min_qw = std::min(min_qw, std::abs(t.num(k, qw)));
    if (k >= 1000) max_err = std::max(max_err, std::abs(z - 0.30));  // the base task's height
  }
  ::testing::Test::RecordProperty("min_base_height_m", std::to_string(min_z));
  ::testing::Test::RecordProperty("max_height_error_after_1s_m", std::to_string(max_err));
  EXPECT_GT(min_z, 0.25) << "the robot sagged or fell";
  EXPECT_LT(max_err, 5e-3);
  EXPECT_GT(min_qw, 0.995) << "the base tipped";
}

// Row by row, every column but the three the machine measures (solve time, tick duration,
// wake-up latency) must be the same string (full precision, %.17g): bit for bit.
inline void expect_same_trace(const Csv& ta, const Csv& tb) {
  ASSERT_EQ(ta.header, tb.header);
  ASSERT_EQ(ta.rows.size(), tb.rows.size());
  std::vector<bool> measured(ta.header.size(), false);
  for (const char* c : {"solve_time_us", "tick_duration_us", "wakeup_latency_us"}) {
    ASSERT_GE(ta.col(c), 0) << c;
    measured[static_cast<std::size_t>(ta.col(c))] = true;
  }
  std::size_t differing = 0;
  std::string first;
  for (std::size_t k = 0; k < ta.rows.size(); ++k)
    for (std::size_t c = 0; c < ta.header.size(); ++c)
      if (!measured[c] && ta.rows[k][c] != tb.rows[k][c]) {
        if (differing++ == 0)
          first = "tick " + std::to_string(k) + " " + ta.header[c] + ": " + ta.rows[k][c] + " vs " +
                  tb.rows[k][c];
      }
  EXPECT_EQ(differing, 0u) << "first difference: " << first;
}

}  // namespace ciid::test::lockstep
