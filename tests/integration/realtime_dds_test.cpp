// ciidd + ciid-sim in real time over DDS on this machine (SCHED_FIFO when allowed), the Go2 standing
// on the QPCC controller for 30 s. What it asserts: the loop holds 1 kHz on average (trace rows per
// second of their own timestamps, and ticks per slot), at most 1% of the trace lost (best effort;
// none dropped by the recorder), the controller never failed and the robot stood. What it only reports
// (RecordProperty and stdout; the issue asks for no pass/fail on them, the machine is shared): overruns,
// wake-up latency, tick duration and the age of the state each tick used. bench/e2e measures the same figures
// as a benchmark.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "pair.hpp"  // Csv
#include "realtime_pair.hpp"

using namespace ciid::test;

TEST(RealtimeDds, Go2StandsThirtySecondsAndTheLoopHoldsOneKilohertzOnAverage) {
  realtime::Options o;
  o.domain = 200 + static_cast<int>(getpid() % 20);
  o.seconds = 30;
  // By hand only (CIID_REALTIME_SECONDS, CIID_REALTIME_SET=key=value): shorter runs, other settings.
  if (const char* e = std::getenv("CIID_REALTIME_SECONDS")) o.seconds = std::atof(e);
  if (const char* e = std::getenv("CIID_REALTIME_SET")) o.daemon_sets.push_back(e);
  realtime::Pair p = realtime::start(o);
  realtime::stop(p, o.seconds);
  const std::string dlog = read_file(p.dir + "/ciidd.log"), slog = read_file(p.dir + "/sim.log"),
                    rlog = read_file(p.dir + "/record.log");
  SCOPED_TRACE(p.dir);
  ASSERT_EQ(p.record.status, 0) << rlog;
  EXPECT_EQ(p.daemon.status, 0) << dlog;
  EXPECT_EQ(p.sim.status, 0) << slog;
  // Best effort: a loaded machine loses some trace samples on the way (81 and 158 of 30,000 at load
  // ~6-7 on 2 cores; none at ~4.5), counted by the recorder from the sequence gaps. None may be
  // dropped by the recorder itself or invalid.
  unsigned long long rows = 0, lost = 0, dropped = 0, invalid = 0;
  ASSERT_EQ(std::sscanf(rlog.c_str(),
                        "recorded %llu ticks to %*s (%llu lost in transport, %llu dropped by the "
                        "recorder, %llu invalid",
                        &rows, &lost, &dropped, &invalid),
            4)
      << rlog;
  EXPECT_EQ(dropped, 0u) << rlog;
  EXPECT_EQ(invalid, 0u) << rlog;
  EXPECT_LE(lost, rows / 100) << rlog;
  RecordProperty("trace_lost", std::to_string(lost));
  // Real time: the trace is a best-effort stream (a slow reader must never hold the loop), and
  // the recorder found so (its reliable reader was refused as incompatible).
  EXPECT_NE(rlog.find("from a best-effort (real-time) trace"), std::string::npos) << rlog;
  EXPECT_NE(dlog.find("trace (best effort): "), std::string::npos) << dlog;
  EXPECT_NE(dlog.find("controller failures 0,"), std::string::npos) << dlog;
  // The solves by outcome: the shipped config's 500 µs time limit stops a solve now and then on a
  // loaded machine (its tick then sends the iterate); counted, not bounded here.
  const std::size_t solves_at = dlog.rfind("; solves ");
  ASSERT_NE(solves_at, std::string::npos) << dlog;
  const std::size_t limited_at = dlog.find("time_limit ", solves_at);
  const std::size_t line_end = dlog.find('\n', solves_at);
  const std::string limited =
      limited_at < line_end
          ? dlog.substr(limited_at + 11, dlog.find_first_of(",;\n", limited_at) - limited_at - 11)
          : "0";
  RecordProperty("solves_at_time_limit", limited);
  std::printf("solves stopped at the time limit: %s\n", limited.c_str());
  const realtime::Figures f = realtime::parse_status(dlog);
  ASSERT_TRUE(f.parsed) << dlog;

  // Rate over the recorded trace: rows per second of the daemon's own tick stamps.
  const lockstep::Csv t = lockstep::read_csv(p.csv);
  const int time = t.col("time"), mode = t.col("mode"), pz = t.col("base_pz"), qw = t.col("base_qw");
  ASSERT_GE(time, 0);
  ASSERT_GT(static_cast<double>(t.rows.size()), 0.9e3 * o.seconds);
  const double span = t.num(t.rows.size() - 1, time) - t.num(0, time);
  const double rate = static_cast<double>(t.rows.size() - 1) / span;
  // Every slot the loop skipped after an overrun is a tick that did not happen: the share of slots
  // that ran is the average rate relative to 1 kHz.
  const double slot_share = static_cast<double>(f.ticks) / static_cast<double>(f.ticks + f.missed_slots);
  std::size_t first_active = t.rows.size();
  for (std::size_t k = 0; k < t.rows.size() && first_active == t.rows.size(); ++k)
    if (t.rows[k][static_cast<std::size_t>(mode)] == "1") first_active = k;
  ASSERT_LT(first_active, 2'000u) << "the daemon did not take over the robot";
  double min_z = 1e9, min_qw = 1, max_err = 0;
  std::size_t not_active = 0;
  for (std::size_t k = first_active; k < t.rows.size(); ++k) {
    not_active += t.rows[k][static_cast<std::size_t>(mode)] != "1";
    const double z = t.num(k, pz);
    min_z = std::min(min_z, z);
    min_qw = std::min(min_qw, std::abs(t.num(k, qw)));
    if (k >= first_active + 2'000) max_err = std::max(max_err, std::abs(z - 0.30));
  }
  const double minutes = static_cast<double>(f.ticks + f.missed_slots) / 60'000.0;
  std::printf(
      "real time over DDS, %.1f s: %.2f Hz (trace), %.4f of the slots ran; overruns %llu (%.1f per minute, "
      "%llu "
      "slots); wake-up p50/p99/max %lld/%lld/%lld us; tick %lld/%lld/%lld us; state age %lld/%lld/%lld us; "
      "base z min %.4f, |z - 0.30| max after 2 s %.4f\n",
      span, rate, slot_share, f.overruns, static_cast<double>(f.overruns) / minutes, f.missed_slots,
      f.wake[0], f.wake[1], f.wake[2], f.tick[0], f.tick[1], f.tick[2], f.age[0], f.age[1], f.age[2], min_z,
      max_err);
  RecordProperty("rate_hz", std::to_string(rate));
  RecordProperty("overruns", std::to_string(f.overruns));
  RecordProperty("wake_us_p50_p99_max", std::to_string(f.wake[0]) + "/" + std::to_string(f.wake[1]) + "/" +
                                            std::to_string(f.wake[2]));
  RecordProperty("tick_us_p50_p99_max", std::to_string(f.tick[0]) + "/" + std::to_string(f.tick[1]) + "/" +
                                            std::to_string(f.tick[2]));
  RecordProperty("state_age_us_p50_p99_max",
                 std::to_string(f.age[0]) + "/" + std::to_string(f.age[1]) + "/" + std::to_string(f.age[2]));
  // The bound is this VM's floor, not a latency claim: on 2026-12-14, idle, a bare SCHED_FIFO
  // clock_nanosleep loop (bench_wakeup) lost 1.0% of its slots (618 a minute, 364 overruns) and the
  // daemon 1.2% (988.5 Hz), which failed the earlier ±10 Hz. 2.5% still fails a loop that cannot
  // keep its period (a tick of 1.1 ms skips every other slot: 500 Hz) or one that bursts past it.
  EXPECT_NEAR(rate, 1000.0, 25.0) << "the loop does not hold 1 kHz on average";
  EXPECT_GT(slot_share, 0.975);
  EXPECT_EQ(not_active, 0u) << "left active mode (a fault)";
  EXPECT_GT(min_z, 0.25) << "the robot sagged or fell";
  EXPECT_GT(min_qw, 0.99) << "the base tipped";
  EXPECT_LT(max_err, 0.01);
  if (!::testing::Test::HasFailure()) std::filesystem::remove_all(p.dir);
}
