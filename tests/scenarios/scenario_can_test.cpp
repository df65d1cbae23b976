// `ciid scenario NAME --can`: the paper's scenarios between the ciidd and ciid-sim processes with
// the motors on SocketCAN: ciidd (the scenario daemon config's vcan variant, io.mode can) drives
// the MIT drivers ciid-sim emulates on vcan0.., the base state and the simulator's contacts come
// over DDS (BaseStateStamped.measured_*), the script's targets as over DDS. Needs vcan: CTest runs
// this binary through scripts/run-can-tests.sh (the QEMU guest on this host).
//
// What runs (one guest boot per scenario: tests/scenarios/CMakeLists.txt, ciid_add_can_scenario):
// scenario_can_vm_go2_push, go2_standing_push, and scenario_can_vm_go2_jump(_7cm), the nominal and
// the 7 cm jump: every bounded metric within its bound and none unavailable, the simulator's
// contacts back through the base-state topic, the daemon's clean exit. The sanding is DISABLED_
// (reasons at the test; measured in docs/scenarios.md).
// On a failure the logs' tails are printed: the guest's /tmp is gone after the run.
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

// The Go2 holding its stance against two 40 N pushes with the motors on vcan: every bound met, the
// push visible in the trace, the simulator's contacts back through the base-state topic.
TEST(ScenarioCan, Go2PushOverVcanWithinBounds) {
  const nlohmann::json s = run_checked("go2_standing_push");
  ASSERT_FALSE(s.is_null());
  EXPECT_EQ(s["ticks"].get<int>(), 1997);  // 2 s: 2001 daemon ticks less tick 0 and the last two
  const auto& m = s["metrics"];
  EXPECT_GT(m["base_deviation_max"]["value"].get<double>(), 0.002);  // the push moved the base
  EXPECT_TRUE(m["feet_on_ground"]["ok"].get<bool>()) << m["feet_on_ground"].dump();
}

// The sanding over CAN (CTest scenario_can_vm_franka_sanding; a guest boot of its own: a second set
// of DDS processes in one boot once aborted on a Fast DDS SHM mutex timeout, docs/scenarios.md).
// 7.5 s: the rest phase's counted ticks are in. Session 11, with franka_sanding's controller.can_set
// (velocity estimate gain 0.3 on the one-tick-old reading) and the height hold at the table: every
// bound, 67 s in the guest with the host idle (force max 2.87 N, force RMS 0.12 N, prediction RMS
// 0.68 N, in contact 1.0, slide 1.0, stick 1.0, path max 3.2 mm, tilt 0.007 rad), the same figures
// to the digit in two runs. Sessions 8-10 missed here (force max 15 N, in contact 0.89, tilt 0.080
// rad, stick 0.0: the pad lost the table in the stop phase and rose). The guest's path is not the
// in-process link's (they part at tick 978 in the last bits; can_path_test), and on the link the
// quantized one-tick-old runs still miss in about half the --set variations (docs/scenarios.md):
// this run is one path, not a margin. One guest run with the host loaded (a build and other runs
// beside it; before the height hold) did not finish in 900 s; CTest runs this test RUN_SERIAL.
TEST(ScenarioCan, FrankaSandingOverVcanWithinBounds) {
  const nlohmann::json s = run_checked("franka_sanding", " --set duration=7.5");
  ASSERT_FALSE(s.is_null());
  // Over CAN the daemon runs the controller from tick 1 and the last two ticks have no simulator
  // step after them here.
  EXPECT_EQ(s["ticks"].get<int>(), 7497);
  ciid::test::expect_sanding_metrics(s["metrics"]);
}

void expect_jump(const nlohmann::json& s) {
  const auto& m = s["metrics"];
  EXPECT_GE(m["contacts_broken_by_controller"]["value"].get<double>(), 4);
  EXPECT_GE(m["contacts_remade"]["value"].get<double>(), 4);  // feet back on the ground (simulator)
  EXPECT_GT(m["flight_time"]["value"].get<double>(), 0.05);
}

// The 7 cm jump (the --set variation the in-process tests run) over CAN (CTest
// scenario_can_vm_go2_jump_7cm): every bound, 4 broken, 4 re-made, landing 0.058 rad (session 8;
// before the stance task 3 broken and 3 re-made). The host's CAN link gives the same figures.
TEST(ScenarioCan, Go2JumpOverVcanWithinBoundsAt7cm) {
  const nlohmann::json s = run_checked("go2_jumping", " --set jump_height=0.07");
  ASSERT_FALSE(s.is_null());
  EXPECT_EQ(s["ticks"].get<int>(), 1997);  // 2 s: 2001 daemon ticks less tick 0 and the last two
  expect_jump(s);
}

// The nominal jump (15 cm) over CAN (CTest scenario_can_vm_go2_jump): with the scenario's
// controller.can_set (the measured_state estimate) and its `stance` task (session 8: lifted feet
// brought down after touchdown) every bound, 4 contacts broken by the controller and 4 re-made.
// Before the stance task the guest run re-made 3 (the stance kept sliding after a wide landing and
// one foot rose in the last 0.2 s; docs/scenarios.md); readings as they are it landed on two feet.
// The in-process CAN link (can_path_test) gives the same figures on the host.
TEST(ScenarioCan, Go2JumpOverVcanWithinBounds) {
  const nlohmann::json s = run_checked("go2_jumping");
  ASSERT_FALSE(s.is_null());
  EXPECT_EQ(s["ticks"].get<int>(), 1997);  // 2 s: 2001 daemon ticks less tick 0 and the last two
  expect_jump(s);
}

}  // namespace
