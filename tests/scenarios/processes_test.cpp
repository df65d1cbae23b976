// `ciid scenario NAME --processes`: ciid-sim, ciidd and ciid record as processes in lockstep over
// DDS (a domain of their own), the script's targets sent ahead on rt/ciid/target_schedule, each
// for its tick, and the simulator's contact forces coming back through the daemon's trace. Each
// run is within its bounds, every metric is computed (none "unavailable"), and two runs give the
// same daemon trace and the same converted trace except the wall-clock columns. Full durations:
// sanding 8 s (about 13 s of wall time here), the jump 2 s (about 20 s), the push 2 s.
// Also `--realtime` (in process, paced at the controller period): the lockstep run tick for tick.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "sanding_metrics.hpp"
#include "test_paths.hpp"

namespace {

namespace fs = std::filesystem;

int run(const std::string& scenario, const fs::path& out, const std::string& mode = "--processes") {
  const std::string cmd = std::string(CIID_CLI_PATH) + " scenario " + scenario + " " + mode +
                          " --no-plot --quiet --out " + out.string() + " > " + (out.string() + ".log") +
                          " 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

std::vector<std::vector<std::string>> cells(const fs::path& csv) {
  std::ifstream in(csv);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> r;
    // Every cell, the empty ones too (NaN is written as nothing, also in the last column).
    std::size_t from = 0;
    for (std::size_t comma; (comma = line.find(',', from)) != std::string::npos; from = comma + 1)
      r.push_back(line.substr(from, comma - from));
    r.push_back(line.substr(from));
    rows.push_back(r);
  }
  return rows;
}

// Every column of two CSV files equal, except the wall-clock ones.
void expect_same_except_wall_clock(const fs::path& fa, const fs::path& fb) {
  const auto ra = cells(fa), rb = cells(fb);
  ASSERT_EQ(ra.size(), rb.size()) << fa << " vs " << fb;
  ASSERT_GT(ra.size(), 1u);
  const std::vector<std::string>& head = ra[0];
  for (std::size_t r = 1; r < ra.size(); ++r) {
    ASSERT_EQ(ra[r].size(), head.size());
    for (std::size_t c = 0; c < head.size(); ++c) {
      const std::string& n = head[c];
      // Wall-clock measurements and publication stamps differ between runs; nothing else may.
      // seq counts every trace the daemon published, including those sent while it waited for the
      // simulator before the first lockstep tick (a wall-clock amount); the tick column aligns rows.
      if (n == "seq" || n == "stamp_ns" || n == "solve_time_us" || n == "tick_duration_us" ||
          n == "wakeup_latency_us" || n == "solve_us" || n == "step_us")
        continue;
      ASSERT_EQ(ra[r][c], rb[r][c]) << n << " at row " << r << " of " << fa;
    }
  }
}

// Runs the scenario twice: the first must pass with every metric computed, the second must give
// the same traces. Returns the first run's summary.
nlohmann::json run_twice(const std::string& scenario) {
  const fs::path a = fs::temp_directory_path() / ("ciid_scenario_proc_" + scenario + "_a");
  const fs::path b = fs::temp_directory_path() / ("ciid_scenario_proc_" + scenario + "_b");
  fs::remove_all(a);
  fs::remove_all(b);
  EXPECT_EQ(run(scenario, a), 0) << "see " << a.string() << ".log and the logs in " << a;
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(a / "summary.json"));
  EXPECT_EQ(s["mode"], "process lockstep (ciidd + ciid-sim)");
  EXPECT_TRUE(s["passed"].get<bool>()) << s["metrics"].dump(1);
  for (const auto& [name, m] : s["metrics"].items()) {
    if (m.contains("min") || m.contains("max")) {
      EXPECT_TRUE(m["ok"].is_boolean() && m["ok"].get<bool>()) << name << ": " << m.dump();
    }
  }
  EXPECT_TRUE(!s.contains("unavailable_metrics") || s["unavailable_metrics"].empty())
      << s["unavailable_metrics"].dump();
  EXPECT_EQ(s["processes"]["ciidd_exit"].get<int>(), 0);
  EXPECT_EQ(run(scenario, b), 0);
  expect_same_except_wall_clock(a / "daemon_trace.csv", b / "daemon_trace.csv");
  expect_same_except_wall_clock(a / "trace.csv", b / "trace.csv");
  if (!::testing::Test::HasFailure()) {
    fs::remove_all(a);
    fs::remove_all(b);
  }
  return s;
}

TEST(ScenarioProcesses, FrankaSandingBetweenCiiddAndCiidSimWithinBoundsAndRepeatable) {
  const nlohmann::json s = run_twice("franka_sanding");
  EXPECT_EQ(s["ticks"].get<int>(), 7999);  // 8 s; the last tick has no simulator step after it here
  ciid::test::expect_sanding_metrics(s["metrics"]);
}

TEST(ScenarioProcesses, Go2JumpBetweenCiiddAndCiidSimWithinBoundsAndRepeatable) {
  const nlohmann::json s = run_twice("go2_jumping");
  const auto& m = s["metrics"];
  EXPECT_GE(m["contacts_broken_by_controller"]["value"].get<double>(), 4);
  EXPECT_GE(m["contacts_remade"]["value"].get<double>(), 4);  // feet back on the ground (simulator)
  EXPECT_GT(m["flight_time"]["value"].get<double>(), 0.1);
}

TEST(ScenarioProcesses, Go2PushBetweenCiiddAndCiidSimWithinBoundsAndRepeatable) {
  const fs::path a = fs::temp_directory_path() / "ciid_scenario_proc_a";
  const fs::path b = fs::temp_directory_path() / "ciid_scenario_proc_b";
  fs::remove_all(a);
  fs::remove_all(b);
  ASSERT_EQ(run("go2_standing_push", a), 0) << "see " << a.string() << ".log and the logs in " << a;
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(a / "summary.json"));
  EXPECT_EQ(s["mode"], "process lockstep (ciidd + ciid-sim)");
  EXPECT_EQ(s["ticks"].get<int>(), 1999);  // the last tick has no simulator step after it here
  EXPECT_TRUE(s["passed"].get<bool>());
  for (const char* m : {"base_deviation_max", "base_return", "orientation_max", "failures"})
    EXPECT_TRUE(s["metrics"][m]["ok"].get<bool>()) << m << ": " << s["metrics"][m].dump();
  EXPECT_GT(s["metrics"]["base_deviation_max"]["value"].get<double>(), 0.002);  // the push moved it
  // The simulator's contact forces reach the daemon's trace: the feet stayed loaded.
  EXPECT_TRUE(s["metrics"]["feet_on_ground"]["ok"].get<bool>()) << s["metrics"]["feet_on_ground"].dump();
  EXPECT_EQ(s["processes"]["ciidd_exit"].get<int>(), 0);

  ASSERT_EQ(run("go2_standing_push", b), 0);
  expect_same_except_wall_clock(a / "daemon_trace.csv", b / "daemon_trace.csv");
  fs::remove_all(a);
  fs::remove_all(b);
}

// `ciid scenario go2_jumping --realtime`: the same ticks as `--in-process` (lockstep), each
// started on its 1 ms deadline, so the run takes at least its 2 s and its trace is the lockstep
// one except the wall-clock columns; the summary counts the ticks that ended late.
TEST(ScenarioRealtime, PacedJumpIsTheLockstepJumpTickForTick) {
  const fs::path rt = fs::temp_directory_path() / "ciid_scenario_realtime_jump";
  const fs::path ls = fs::temp_directory_path() / "ciid_scenario_lockstep_jump";
  fs::remove_all(rt);
  fs::remove_all(ls);
  ASSERT_EQ(run("go2_jumping", rt, "--realtime"), 0) << "see " << rt.string() << ".log";
  ASSERT_EQ(run("go2_jumping", ls, "--in-process"), 0) << "see " << ls.string() << ".log";
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(rt / "summary.json"));
  EXPECT_EQ(s["mode"], "in-process realtime");
  EXPECT_TRUE(s["passed"].get<bool>()) << s["metrics"].dump(1);
  EXPECT_GE(s["wall_time_s"].get<double>(), 2.0) << "paced: not faster than the 2 s it simulates";
  ASSERT_TRUE(s.contains("late_ticks"));
  EXPECT_GE(s["late_ticks"].get<long>(), 0);
  EXPECT_LE(s["late_ticks"].get<long>(), 2000);
  std::printf("realtime jump: wall %.3f s, %ld of 2000 ticks late\n", s["wall_time_s"].get<double>(),
              s["late_ticks"].get<long>());
  const nlohmann::json l = nlohmann::json::parse(std::ifstream(ls / "summary.json"));
  EXPECT_EQ(l["mode"], "in-process lockstep");
  EXPECT_FALSE(l.contains("late_ticks"));
  expect_same_except_wall_clock(rt / "trace.csv", ls / "trace.csv");
}

}  // namespace
