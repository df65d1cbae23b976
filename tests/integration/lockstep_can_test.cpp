// The lockstep pair with the motors on SocketCAN: ciidd (io.mode can) drives ciid-sim's emulated
// MIT drivers on vcan0..vcan3, the base state and the tick marker go over DDS. Needs vcan: CTest
// runs it through scripts/run-can-tests.sh (the QEMU guest here).
//
// What it checks: Go2 standing 10 s over CAN: the robot stands (pair.hpp check_run: height, tilt,
// solver status every tick), every tick on its own state (zero overruns, zero lockstep timeouts),
// no trace sample lost, the daemon active from tick 1 (tick 0 has no motor reply yet); then a
// second run (2 s, the buses are shared so one after the other) whose trace equals the first 2 s
// of the first bit for bit except the wall-clock measurements.
//
// History (docs/daemon.md, "Over CAN"): the Go2 used to sink (0.33 -> 0.11 m in 0.3 s) because
// its joint state (the replies to the previous tick's frames) was a tick older than its base state;
// CanDdsIo now pairs the replies with the base read when their frames went out
// (tests/integration/can_path_test.cpp shows both in-process). Two runs differed from tick 26 on;
// ciid-sim now steps only once every motor's frame of the tick has arrived, and the daemon waits
// long enough for the lockstep replies, so neither side depends on the kernel's delivery timing.
#include "pair.hpp"

using namespace std::chrono_literals;
using namespace ciid::test::lockstep;

namespace {
// The guest's /tmp is gone after the run: a failure prints what each process said last.
void print_log_tails(const Pair& p) {
  for (const char* name : {"ciidd.log", "sim.log", "record.log"}) {
    std::istringstream in(ciid::test::read_file(p.dir + "/" + name));
    std::vector<std::string> lines;
    for (std::string l; std::getline(in, l);) lines.push_back(l);
    std::printf("---- %s/%s (last 40 of %zu lines)\n", p.dir.c_str(), name, lines.size());
    for (std::size_t i = lines.size() > 40 ? lines.size() - 40 : 0; i < lines.size(); ++i)
      std::printf("%s\n", lines[i].c_str());
  }
}
}  // namespace

TEST(LockstepCan, Go2StandsTenSecondsOverVcanAndTwoRunsGiveTheSameTrace) {
  const double z0 = standing_height();
  const int domain = 180 + static_cast<int>(getpid() % 20);
  const std::string scene = "tests/integration/go2_stand_vcan.yaml",
                    daemon = "configs/daemon/go2_qpcc_lockstep_vcan.yaml";
  const auto t0 = std::chrono::steady_clock::now();
  Pair a = start_pair(domain, z0, scene, daemon, "10", "0.05");
  stop_pair(a);
  // The second run only as long as needed to compare (CI time: a tick costs ~30 ms in the guest).
  Pair b = start_pair(domain, z0, scene, daemon, "2", "0.05");
  stop_pair(b);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("lockstep over vcan: 10 s + 2 s runs in %.1f s of wall time\n", wall);
  const Csv ta = read_csv(a.csv), tb = read_csv(b.csv);
  check_run(a, ta, 1);
  EXPECT_EQ(tb.rows.size(), 2000u) << ciid::test::read_file(b.dir + "/record.log");
  if (tb.rows.size() == 2000u) {
    Csv prefix = ta;
    prefix.rows.resize(std::min(prefix.rows.size(), tb.rows.size()));
    expect_same_trace(prefix, tb);
  }
  if (::testing::Test::HasFailure()) {
    print_log_tails(a);
    print_log_tails(b);
  } else {
    std::filesystem::remove_all(a.dir);
    std::filesystem::remove_all(b.dir);
  }
}
