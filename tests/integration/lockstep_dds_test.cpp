// ciidd + ciid-sim as two processes in lockstep over DDS (shared memory / 127.0.0.1, a DDS domain
// of their own), Go2 standing on the QPCC controller for 10 s of simulated time, recorded with
// `ciid record`. Two pairs run at the same time on two domains: each must stand (base height
// bound, no fall, upright), count zero overruns and zero lockstep timeouts, lose no trace sample,
// and the two traces must be identical bit for bit except the three wall-clock measurements
// (solve time, tick duration, wake-up latency).
#include "pair.hpp"

using namespace std::chrono_literals;
using ciid::test::Process;
using namespace ciid::test::lockstep;

TEST(LockstepDds, Go2StandsTenSecondsAndTwoRunsGiveTheSameTrace) {
  const double z0 = standing_height();
  // Two pairs at once on two domains of their own (pid-based, so parallel test runs do not meet).
  const int base = 100 + static_cast<int>(getpid() % 60) * 2;
  const std::string scene = "configs/scenes/go2_drop.yaml", daemon = "configs/daemon/go2_qpcc_lockstep.yaml";
  Pair a = start_pair(base, z0, scene, daemon);
  Pair b = start_pair(base + 1, z0, scene, daemon);
  stop_pair(a);
  stop_pair(b);
  const Csv ta = read_csv(a.csv), tb = read_csv(b.csv);
  check_run(a, ta);
  check_run(b, tb);
  expect_same_trace(ta, tb);
  ::testing::Test::RecordProperty("start_height_m", std::to_string(z0));
  if (!::testing::Test::HasFailure()) {  // kept for a look otherwise
    std::filesystem::remove_all(a.dir);
    std::filesystem::remove_all(b.dir);
  }
}

TEST(LockstepDds, EachSideAloneGivesUpOrStopsCleanly) {
  const int domain = 221 + static_cast<int>(getpid() % 10);
  const std::vector<std::pair<std::string, std::string>> env{{"CIID_DDS_DOMAIN", std::to_string(domain)}};
  char tmpl[] = "/tmp/ciid-lockstep-alone-XXXXXX";
  const std::string dir = mkdtemp(tmpl);
  // A simulator whose daemon never comes: exits 1 after --lockstep-timeout.
  Process sim = ciid::test::spawn(CIID_SIM_PATH,
                                  {"--config", ciid::test::config_path("scenes/go2_drop.yaml").string(),
                                   "--set", "control.mode=zero", "--lockstep", "--lockstep-timeout", "1"},
                                  env, dir + "/sim.log");
  EXPECT_EQ(ciid::test::wait_exit(sim, 60s), 1);
  const std::string slog = ciid::test::read_file(dir + "/sim.log");
  EXPECT_NE(slog.find("lockstep: 0 ticks"), std::string::npos) << slog;
  EXPECT_NE(slog.find("gave up"), std::string::npos) << slog;
  // A daemon whose simulator never comes: exits 1 after lockstep.start_timeout_s, naming the key.
  const std::vector<std::string> daemon_args{
      "--config", ciid::test::config_path("daemon/go2_qpcc_lockstep.yaml").string(),
      "--set",    "dds.domain=" + std::to_string(domain),
      "--set",    "lockstep.start_timeout_s=1"};
  Process d = ciid::test::spawn(CIIDD_PATH, daemon_args, env, dir + "/ciidd.log");
  EXPECT_EQ(ciid::test::wait_exit(d, 60s), 1);
  const std::string dlog = ciid::test::read_file(dir + "/ciidd.log");
  EXPECT_NE(dlog.find("lockstep.start_timeout_s"), std::string::npos) << dlog;
  // SIGTERM while it waits for its simulator: exits 0 at once, without waiting out the timeout.
  std::vector<std::string> args = daemon_args;
  args.back() = "lockstep.start_timeout_s=60";
  d = ciid::test::spawn(CIIDD_PATH, args, env, dir + "/ciidd2.log");
  std::this_thread::sleep_for(1s);
  ciid::test::terminate(d);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ciid::test::wait_exit(d, 30s), 0) << ciid::test::read_file(dir + "/ciidd2.log");
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);
  if (!::testing::Test::HasFailure()) std::filesystem::remove_all(dir);
}
