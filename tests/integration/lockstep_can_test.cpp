// The lockstep pair with the motors on SocketCAN: ciidd (io.mode can) drives ciid-sim's emulated
// MIT drivers on vcan0..vcan3, the base state and the tick marker go over DDS. Needs vcan: CTest
// runs it through scripts/run-can-tests.sh (the QEMU guest here).
//
// What it checks: the CAN lockstep plumbing. 200 ticks, twice in a row (the buses are shared):
// every tick on its own state (zero overruns, zero lockstep timeouts), no trace sample lost, the
// daemon active from tick 1 (tick 0 has no motor reply yet), and the two traces identical bit for
// bit except the wall-clock measurements. Measured in the guest (2026-12-13): zero overruns and
// zero timeouts hold, but the two traces differ from tick 26 on (solver outer iterations first),
// and the daemon's 5 s shutdown budget is too short for 0.5 s of damping at the guest's speed
// (damping is set to 0.05 s here now). It does not check standing either. Over CAN the QPCC
// controller saturates the hip and thigh torques from the first ticks and the Go2 sinks (measured
// in the guest: base 0.33 m -> 0.11 m in 0.3 s), unlike over DDS with the same scene. The joint
// state differs only by the MIT encoding (velocity steps of ~0.01 rad/s) and by being one tick
// older than the base state; which of the two drives the controller there is not established.
// A QPCC tick takes ~130 ms in the guest (TCG), so 10 s would take ~25 min per run.
#include "pair.hpp"

using namespace std::chrono_literals;
using namespace ciid::test::lockstep;

TEST(LockstepCan, TwoRunsOverVcanGiveTheSameTraceWithZeroOverruns) {
  const double z0 = standing_height();
  const int domain = 180 + static_cast<int>(getpid() % 20);
  const std::string scene = "tests/integration/go2_stand_vcan.yaml",
                    daemon = "configs/daemon/go2_qpcc_lockstep_vcan.yaml";
  Pair a = start_pair(domain, z0, scene, daemon, "0.2", "0.05");
  stop_pair(a);
  Pair b = start_pair(domain, z0, scene, daemon, "0.2", "0.05");
  stop_pair(b);
  const Csv ta = read_csv(a.csv), tb = read_csv(b.csv);
  for (const Pair* p : {&a, &b}) {
    const std::string dlog = ciid::test::read_file(p->dir + "/ciidd.log");
    const std::string rlog = ciid::test::read_file(p->dir + "/record.log");
    EXPECT_EQ(p->record.status, 0) << rlog;
    EXPECT_EQ(p->daemon.status, 0) << dlog;
    EXPECT_EQ(p->sim.status, 0) << ciid::test::read_file(p->dir + "/sim.log");
    EXPECT_NE(rlog.find("recorded 200 ticks"), std::string::npos) << rlog;
    EXPECT_NE(rlog.find("(0 lost in transport, 0 dropped by the recorder, 0 invalid"), std::string::npos)
        << rlog;
    EXPECT_NE(dlog.find("overruns 0 (0 slots)"), std::string::npos) << dlog;
    EXPECT_NE(dlog.find("lockstep, 0 timeouts"), std::string::npos) << dlog;
    EXPECT_NE(dlog.find("controller failures 0,"), std::string::npos) << dlog;
  }
  ASSERT_EQ(ta.rows.size(), 200u);
  const int mode = ta.col("mode");
  ASSERT_GE(mode, 0);
  for (std::size_t k = 1; k < ta.rows.size(); ++k)
    ASSERT_EQ(ta.rows[k][static_cast<std::size_t>(mode)], "1") << "not active at tick " << k;
  expect_same_trace(ta, tb);
  if (!::testing::Test::HasFailure()) {
    std::filesystem::remove_all(a.dir);
    std::filesystem::remove_all(b.dir);
  }
}
