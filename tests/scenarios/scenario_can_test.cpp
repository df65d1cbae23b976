// `ciid scenario NAME --can`: the paper's scenarios between the ciidd and ciid-sim processes with
// the motors on SocketCAN: ciidd (the scenario daemon config's vcan variant, io.mode can) drives
// the MIT drivers ciid-sim emulates on vcan0.., the base state and the simulator's contacts come
// over DDS (BaseStateStamped.measured_*), the script's targets as over DDS. Needs vcan: CTest runs
// this binary through scripts/run-can-tests.sh (the QEMU guest on this host).
//
// What it checks, per scenario (the jump at its full duration, the sanding shortened to 6.5 s): every bounded
// metric within its bound and none unavailable (the force-versus-prediction metric needs the simulator's
// contacts, which over CAN only the base state carries), the numbers that show the scenario happened (the pad
// pressed 20 N while sliding, the Go2 left the ground on the controller's own mode choice and landed), and
// the daemon's clean exit. On a failure the logs' tails are printed: the guest's /tmp is gone after the run.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "sanding_metrics.hpp"

namespace {

namespace fs = std::filesystem;

std::string tail(const fs::path& p, std::size_t lines) {
  std::ifstream in(p);
  std::vector<std::string> all;
  for (std::string l; std::getline(in, l);) all.push_back(l);
  std::string out;
  for (std::size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i) out += all[i] + "\n";
  return out;
}

void print_logs(const fs::path& out) {
  for (const fs::path& f :
       {fs::path(out.string() + ".log"), out / "ciidd.log", out / "ciid-sim.log", out / "record.log"})
    std::printf("---- %s (tail)\n%s", f.c_str(), tail(f, 40).c_str());
}

int run(const std::string& scenario, const fs::path& out, const std::string& extra) {
  const std::string cmd = std::string(CIID_CLI_PATH) + " scenario " + scenario +
                          " --can --no-plot --quiet --out " + out.string() + extra + " > " +
                          (out.string() + ".log") + " 2>&1";
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

// One run over CAN: exit 0, every bounded metric computed and within its bound.
nlohmann::json run_checked(const std::string& scenario, const std::string& extra = "") {
  const fs::path out = fs::temp_directory_path() / ("ciid_scenario_can_" + scenario);
  fs::remove_all(out);
  const int rc = run(scenario, out, extra);
  nlohmann::json s;
  if (fs::exists(out / "summary.json")) s = nlohmann::json::parse(std::ifstream(out / "summary.json"));
  EXPECT_EQ(rc, 0) << "see the logs below";
  EXPECT_FALSE(s.is_null()) << "no summary.json";
  if (!s.is_null()) {
    std::printf("%s over CAN: %zu ticks in %.1f s of wall time\n", scenario.c_str(),
                s["ticks"].get<std::size_t>(), s["wall_time_s"].get<double>());
    EXPECT_EQ(s["mode"], "process lockstep over CAN (ciidd + ciid-sim)");
    EXPECT_TRUE(s["passed"].get<bool>()) << s["metrics"].dump(1);
    for (const auto& [name, m] : s["metrics"].items()) {
      std::printf("  %-32s %s\n", name.c_str(), m["value"].dump().c_str());
      if (m.contains("min") || m.contains("max")) {
        EXPECT_TRUE(m["ok"].is_boolean() && m["ok"].get<bool>()) << name << ": " << m.dump();
      }
    }
    EXPECT_TRUE(!s.contains("unavailable_metrics") || s["unavailable_metrics"].empty())
        << s["unavailable_metrics"].dump();
    EXPECT_EQ(s["processes"]["ciidd_exit"].get<int>(), 0);
    EXPECT_EQ(s["processes"]["ciid_sim_exit"].get<int>(), 0);
    EXPECT_NE(s["processes"]["can_buses"].get<std::string>().find("vcan_buses.yaml"), std::string::npos);
  }
  if (::testing::Test::HasFailure())
    print_logs(out);
  else
    fs::remove_all(out);
  return s;
}

TEST(ScenarioCan, FrankaSandingOverVcanWithinBoundsAndTheSimulatorsForceInTheTrace) {
  // 6.5 s instead of 8 (CI time: a tick costs ~60 ms in the guest): the script's last phase, the
  // rest pressing, then lasts 0.55 s (from 5.95 s), 0.35 s of it in the stick metric (skip 0.2 s).
  const nlohmann::json s = run_checked("franka_sanding", " --set duration=6.5");
  ASSERT_FALSE(s.is_null());
  // Over CAN the daemon runs the controller from tick 1 and the last two ticks have no simulator
  // step after them here.
  EXPECT_EQ(s["ticks"].get<int>(), 6497);
  // The simulator's force came back over the base-state topic (CAN mode).
  ciid::test::expect_sanding_metrics(s["metrics"]);
}

TEST(ScenarioCan, Go2JumpOverVcanWithinBounds) {
  const nlohmann::json s = run_checked("go2_jumping");
  ASSERT_FALSE(s.is_null());
  const auto& m = s["metrics"];
  EXPECT_GE(m["contacts_broken_by_controller"]["value"].get<double>(), 4);
  EXPECT_GE(m["contacts_remade"]["value"].get<double>(), 4);  // feet back on the ground (simulator)
  EXPECT_GT(m["flight_time"]["value"].get<double>(), 0.1);
}

}  // namespace
