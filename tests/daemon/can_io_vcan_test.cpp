// io.mode can on vcan0 against ciid::hw's emulated MIT drivers (serviced by their own thread, as
// ciid-sim does): state flows while configured, activate enables the drivers and the joint_hold
// command reaches them, a silenced driver faults the daemon, the others get the fault command
// (zero feed-forward torque, joint damping only: tau = -damping_kd * v) and end disabled; a bus
// that goes bus-off latches only its own motors, the other bus's are damped, then disabled.
// Runs where vcan0 exists (the QEMU guest, through scripts/run-can-tests.sh).
#include <linux/can.h>
#include <linux/can/error.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "ciid/daemon/builtin.hpp"
#include "ciid/daemon/can_io.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/hw/emulated_motor.hpp"

using namespace ciid::daemon;
using namespace std::chrono_literals;

namespace {
const char* kConfig = R"(
io: {mode: can, reply_timeout_us: 600}
robot: {model: CMakeLists.txt}
motors:
  - {joint: j1, bus: vcan0, can_id: 1, gear_ratio: 2.0, limits: {q: [-2, 2]}, damping_kd: 3.0}
  - {joint: j2, bus: vcan0, can_id: 2, direction: -1, limits: {q: [-2, 2]}, damping_kd: 3.0}
  - {joint: j3, bus: vcan0, can_id: 3, limits: {q: [-2, 2]}, damping_kd: 3.0}
safety: {motor_silent_ticks: 8, damping_time_s: 0.05}
shutdown: {timeout_s: 1}
)";

// The emulated drivers, serviced by their own thread as ciid-sim does, until destroyed.
class DriverThread {
 public:
  explicit DriverThread(ciid::hw::EmulatedRobot& robot)
      : thread_([this, &robot] {
          while (run_) {
            robot.service(ciid::hw::monotonic_ns());
            std::this_thread::sleep_for(50us);
          }
        }) {}
  DriverThread(const DriverThread&) = delete;
  DriverThread& operator=(const DriverThread&) = delete;
  ~DriverThread() {
    run_ = false;
    thread_.join();
  }

 private:
  std::atomic<bool> run_{true};
  std::thread thread_;
};

// ciidd's core over CanIo with a joint_hold controller, one tick a millisecond.
struct HoldDaemon {
  explicit HoldDaemon(const DaemonConfig& cfg) : io(cfg), core(settings(cfg), io, ctrl) {}
  static CoreSettings settings(const DaemonConfig& cfg) {
    CoreSettings cs = make_core_settings(cfg);
    cs.thresholds.state_deadline_ns = 1'000'000'000;  // the guest's timing is loose
    return cs;
  }
  void tick() {
    core.step(monotonic_now_ns());
    std::this_thread::sleep_for(1ms);
  }
  CanIo io;
  JointHoldController ctrl{std::vector<double>(3, 20.0), std::vector<double>(3, 1.0)};
  DaemonCore core;
};
}  // namespace

TEST(CanIoVcan, DrivesEmulatedMitMotors) {
  YAML::Node root = YAML::Load(kConfig);
  root["robot"]["model"] = (std::filesystem::path(CIID_SOURCE_DIR) / "CMakeLists.txt").string();
  const DaemonConfig cfg = parse_config(root, "can_io_vcan_test.yaml");
  const ciid::hw::HwConfig hwc = hw_config(cfg);
  ciid::hw::EmulatedRobot robot(hwc);
  ASSERT_EQ(robot.motor_count(), 3u);
  // ciid::hw latches its own fault only after the daemon's whole motor_silent reaction.
  EXPECT_EQ(hwc.fault_after_misses, 2 * 8 + 50);
  // Each joint moving at a constant velocity (no physics here): the drivers' torque shows the
  // damping term of whatever command they hold.
  const double q0[3] = {0.3, -0.4, 0.5};
  const double v0[3] = {0.5, -0.8, 0.3};
  for (std::size_t i = 0; i < 3; ++i)
    robot.motor(robot.index_of(cfg.motors[i].joint)).set_joint_state(q0[i], v0[i]);
  const DriverThread drivers(robot);
  HoldDaemon daemon(cfg);
  CanIo& io = daemon.io;
  DaemonCore& core = daemon.core;
  auto tick = [&] { daemon.tick(); };
  for (int i = 0; i < 20; ++i) tick();
  ASSERT_TRUE(core.diagnostics().all_motors_valid);
  EXPECT_EQ(core.mode(), Mode::kConfigured);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(core.state().q[i], q0[i], 1e-3) << i;
    EXPECT_FALSE(robot.motor(i).enabled());
  }

  core.requests().post(Request::kActivate);
  for (int i = 0; i < 20; ++i) tick();
  ASSERT_EQ(core.mode(), Mode::kActive);
  for (std::size_t i = 0; i < 3; ++i) {
    const auto& m = robot.motor(robot.index_of(cfg.motors[i].joint));
    EXPECT_TRUE(m.enabled()) << i;
    // joint_hold: kp 20 N·m/rad at the joint; the motor sees kp / g² (g = 2 for j1).
    const double g = cfg.motors[i].gear_ratio;
    EXPECT_NEAR(m.last_command().kp, 20.0 / (g * g), 0.2) << i;
    // Holding the captured posture (the joint has not moved): only the damping term, kd = 1,
    // within the MIT encoding's quantization (positions, v_des = 0 and tau = 0 are not exact).
    EXPECT_NEAR(m.joint_torque(ciid::hw::monotonic_ns()), -1.0 * v0[i], 0.06) << i;
  }

  robot.motor(1).set_silenced(true);
  int ticks = 0;
  while (core.mode() == Mode::kActive && ticks < 100) {
    tick();
    ++ticks;
  }
  EXPECT_EQ(core.mode(), Mode::kFault);
  EXPECT_TRUE(core.diagnostics().cause.has(FaultKind::kMotorSilent));
  EXPECT_LE(ticks, 8 + 1);
  // Damping (50 ticks): the two motors that still answer stay enabled and get the fault command,
  // zero feed-forward and zero stiffness with joint damping: tau = -3 * v (joint side), within
  // quantization. (While ciid::hw latched its own fault at the daemon's threshold, they got zero
  // torque instead.)
  for (int i = 0; i < 10; ++i) tick();
  ASSERT_TRUE(core.diagnostics().motors_enabled) << "damping ended early";
  for (const std::size_t i : {std::size_t{0}, std::size_t{2}}) {
    const auto& m = robot.motor(robot.index_of(cfg.motors[i].joint));
    const double g = cfg.motors[i].gear_ratio;
    EXPECT_TRUE(m.enabled()) << i;
    EXPECT_EQ(m.last_command().kp, 0.0) << i;
    EXPECT_NEAR(m.last_command().kd, 3.0 / (g * g), 2e-3) << i;
    EXPECT_NEAR(m.last_command().t, 0.0, 0.01) << i;
    // Quantization: v_des = 0 encodes as ±0.016 rad/s (times kd up to 3), tau = 0 as ±0.0044.
    EXPECT_NEAR(m.joint_torque(ciid::hw::monotonic_ns()), -3.0 * v0[i], 0.08) << i;
  }
  EXPECT_EQ(io.motors().lifecycle(), ciid::hw::Lifecycle::active);
  for (int i = 0; i < 100; ++i) tick();
  EXPECT_FALSE(core.diagnostics().motors_enabled);
  EXPECT_FALSE(robot.motor(0).enabled());
  EXPECT_FALSE(robot.motor(2).enabled());
}

// CubeMars drivers answer with 8 bytes (temperature, error code): `motors.N.reply_bytes: 8` makes the
// daemon decode them; left at 6 it drops every such reply as malformed (counted) and has no state.
TEST(CanIoVcan, EightByteRepliesNeedReplyBytesEight) {
  for (const int daemon_bytes : {8, 6}) {
    SCOPED_TRACE(daemon_bytes);
    YAML::Node root = YAML::Load(kConfig);
    root["robot"]["model"] = (std::filesystem::path(CIID_SOURCE_DIR) / "CMakeLists.txt").string();
    for (std::size_t i = 0; i < 3; ++i) root["motors"][i]["reply_bytes"] = daemon_bytes;
    // Three 8-byte exchanges on one bus would be 81% of it at worst (over the 80% ceiling).
    root["motors"][2]["bus"] = "vcan1";
    const DaemonConfig cfg = parse_config(root, "can_io_vcan_test.yaml");
    EXPECT_EQ(cfg.motors[0].reply_bytes, daemon_bytes);
    ciid::hw::HwConfig drivers = hw_config(cfg);
    for (auto& b : drivers.buses)
      for (auto& m : b.motors) m.model.reply_bytes = 8;  // what the CubeMars firmware sends
    ciid::hw::EmulatedRobot robot(drivers);
    for (std::size_t i = 0; i < 3; ++i) {
      robot.motor(i).set_joint_state(0.25, 0.0);
      robot.motor(i).set_temperature(41.0);
      robot.motor(i).set_error_code(static_cast<std::uint8_t>(i));
    }
    CanIo io(cfg);
    RobotState s;
    s.resize(3);
    for (int k = 0; k < 5; ++k) {
      io.write(std::vector<JointCommand>(3), false, Mode::kConfigured);
      std::this_thread::sleep_for(1ms);
      robot.service(ciid::hw::monotonic_ns());
      io.read(monotonic_now_ns(), s);
    }
    std::uint64_t bad = 0;
    for (std::size_t b = 0; b < io.motors().bus_count(); ++b) bad += io.motors().bus_health(b).rx_bad_reply;
    for (std::size_t i = 0; i < 3; ++i) {
      const ciid::hw::JointState& js = io.motors().state(i);
      if (daemon_bytes == 8) {
        EXPECT_EQ(s.replied[i], 1) << i;
        EXPECT_NEAR(s.q[i], 0.25, 1e-3) << i;
        EXPECT_TRUE(js.has_status);
        EXPECT_EQ(js.temperature_c, 41.0);
        EXPECT_EQ(js.error_code, i);
      } else {
        EXPECT_EQ(s.replied[i], 0) << i;
      }
    }
    EXPECT_EQ(bad, daemon_bytes == 8 ? 0u : 15u) << "5 ticks x 3 motors";
  }
}

// One bus of two goes bus-off (or error-passive): the daemon faults (damps) on the tick that reads
// the controller's error frame; ciid::hw latches only that bus's motor (zero torque), the two motors
// on the healthy bus get the damping command from that same tick on (kp 0, τ_ff 0, kd =
// damping_kd / g²), for damping_time_s, then every motor is disabled.
class CanIoVcanBusFault : public ::testing::TestWithParam<bool> {};

TEST_P(CanIoVcanBusFault, OnlyTheFaultedBusIsLatchedTheOthersAreDampedThenDisabled) {
  const bool bus_off = GetParam();
  YAML::Node root = YAML::Load(kConfig);
  root["robot"]["model"] = (std::filesystem::path(CIID_SOURCE_DIR) / "CMakeLists.txt").string();
  root["motors"][2]["bus"] = "vcan1";
  const DaemonConfig cfg = parse_config(root, "can_io_vcan_test.yaml");
  const int damping_ticks = static_cast<int>(cfg.safety.state_machine.damping_ticks);
  ASSERT_EQ(damping_ticks, 50);
  ciid::hw::EmulatedRobot robot(hw_config(cfg));
  const double q0[3] = {0.3, -0.4, 0.5};
  const double v0[3] = {0.5, -0.8, 0.3};
  std::size_t drv[3];
  for (std::size_t i = 0; i < 3; ++i) {
    drv[i] = robot.index_of(cfg.motors[i].joint);
    robot.motor(drv[i]).set_joint_state(q0[i], v0[i]);
  }
  const DriverThread drivers(robot);
  HoldDaemon daemon(cfg);
  CanIo& io = daemon.io;
  DaemonCore& core = daemon.core;
  auto tick = [&] { daemon.tick(); };
  for (int i = 0; i < 20; ++i) tick();
  core.requests().post(Request::kActivate);
  for (int i = 0; i < 20; ++i) tick();
  ASSERT_EQ(core.mode(), Mode::kActive);

  // What a controller sends when it leaves error-active (vcan has none: injected).
  ciid::hw::CanBusOptions o;
  o.interface = "vcan1";
  o.receive_error_frames = false;
  ciid::hw::CanBus inject(o);
  ciid::hw::CanFrame e;
  e.len = 8;
  if (bus_off) {
    e.id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  } else {
    e.id = CAN_ERR_FLAG | CAN_ERR_CRTL;
    e.data[1] = CAN_ERR_CRTL_TX_PASSIVE;
  }
  ASSERT_EQ(inject.write(e), ciid::hw::WriteStatus::ok);
  int ticks = 0;
  while (core.mode() == Mode::kActive && ticks < 100) {
    tick();
    ++ticks;
  }
  EXPECT_EQ(ticks, 1) << "vcan delivers the error frame at once: the next tick reads it";
  EXPECT_EQ(core.mode(), bus_off ? Mode::kFault : Mode::kDamping);
  EXPECT_TRUE(core.diagnostics().cause.has(bus_off ? FaultKind::kBusOff : FaultKind::kBusErrorPassive));
  EXPECT_EQ(io.motors().bus_health(1).state,
            bus_off ? ciid::hw::BusErrorState::bus_off : ciid::hw::BusErrorState::error_passive);

  // The commands the drivers hold after the detecting tick (sent at its end; no tick runs while
  // the drivers' thread services them), and again a few ticks into the damping.
  std::this_thread::sleep_for(20ms);
  for (int round = 0; round < 2; ++round) {
    SCOPED_TRACE(round == 0 ? "the detecting tick" : "5 ticks later");
    ASSERT_TRUE(core.diagnostics().motors_enabled) << "damping ended early";
    for (std::size_t i = 0; i < 3; ++i) {
      const auto& m = robot.motor(drv[i]);
      const double g = cfg.motors[i].gear_ratio;
      const bool latched = bus_off && i == 2;  // on vcan1
      EXPECT_EQ(io.motors().health(i).faulted, latched) << i;
      EXPECT_TRUE(m.enabled()) << i;
      EXPECT_EQ(m.last_command().kp, 0.0) << i;
      EXPECT_NEAR(m.last_command().kd, latched ? 0.0 : 3.0 / (g * g), 2e-3) << i;
      EXPECT_NEAR(m.last_command().t, 0.0, 0.01) << i;
      // Quantization: v_des = 0 encodes as ±0.016 rad/s (times kd up to 3), tau = 0 as ±0.0044.
      EXPECT_NEAR(m.joint_torque(ciid::hw::monotonic_ns()), latched ? 0.0 : -3.0 * v0[i], 0.08) << i;
    }
    EXPECT_EQ(io.motors().lifecycle(), ciid::hw::Lifecycle::active) << "one bus must not zero the others";
    for (int i = 0; i < 5; ++i) tick();
  }

  // Damping for damping_time_s from the detecting tick (50 ticks: it and the next 49), then the
  // disable, to every motor, on the 50th tick after it. 10 of those ran above.
  int damped = 10;
  while (core.diagnostics().motors_enabled && damped < 200) {
    tick();
    ++damped;
  }
  EXPECT_EQ(damped, damping_ticks);
  tick();
  for (std::size_t i = 0; i < 3; ++i) EXPECT_FALSE(robot.motor(drv[i]).enabled()) << i;
}

INSTANTIATE_TEST_SUITE_P(BusOffAndErrorPassive, CanIoVcanBusFault, ::testing::Bool(),
                         [](const auto& p) { return p.param ? "BusOff" : "ErrorPassive"; });
