// `ciid scenario go2_standing_push --processes`: ciid-sim, ciidd and ciid record as processes in
// lockstep over DDS (a domain of their own). The run is within its bounds (base back within 1 cm,
// upright, no controller failure), the metrics that need simulator forces are reported
// unavailable, and two runs give the same daemon trace except the wall-clock columns.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test_paths.hpp"

namespace {

namespace fs = std::filesystem;

int run(const fs::path& out) {
  const std::string cmd = std::string(CIID_CLI_PATH) + " scenario go2_standing_push --processes" +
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
    std::stringstream ss(line);
    for (std::string c; std::getline(ss, c, ',');) r.push_back(c);
    rows.push_back(r);
  }
  return rows;
}

TEST(ScenarioProcesses, Go2PushBetweenCiiddAndCiidSimWithinBoundsAndRepeatable) {
  const fs::path a = fs::temp_directory_path() / "ciid_scenario_proc_a";
  const fs::path b = fs::temp_directory_path() / "ciid_scenario_proc_b";
  fs::remove_all(a);
  fs::remove_all(b);
  ASSERT_EQ(run(a), 0) << "see " << a.string() << ".log and the logs in " << a;
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(a / "summary.json"));
  EXPECT_EQ(s["mode"], "process lockstep (ciidd + ciid-sim)");
  EXPECT_EQ(s["ticks"].get<int>(), 2000);
  EXPECT_TRUE(s["passed"].get<bool>());
  for (const char* m : {"base_deviation_max", "base_return", "orientation_max", "failures"})
    EXPECT_TRUE(s["metrics"][m]["ok"].get<bool>()) << m << ": " << s["metrics"][m].dump();
  EXPECT_GT(s["metrics"]["base_deviation_max"]["value"].get<double>(), 0.002);  // the push moved it
  EXPECT_TRUE(s["metrics"]["feet_on_ground"]["ok"].is_null());                  // needs simulator forces
  EXPECT_EQ(s["processes"]["ciidd_exit"].get<int>(), 0);

  ASSERT_EQ(run(b), 0);
  const auto ra = cells(a / "daemon_trace.csv"), rb = cells(b / "daemon_trace.csv");
  ASSERT_EQ(ra.size(), rb.size());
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
          n == "wakeup_latency_us")
        continue;
      ASSERT_EQ(ra[r][c], rb[r][c]) << n << " at row " << r;
    }
  }
  fs::remove_all(a);
  fs::remove_all(b);
}

}  // namespace
