// MitCanSystem (the per-tick bus scheduler) over Unix datagram socketpairs instead of SocketCAN,
// so its fault latches run on any host: the Go2 layout (4 buses x 3 motors), hw's emulated MIT
// drivers answering on the far end of each pair, error frames injected as a controller would
// send them. The tick is run in one thread (send, the drivers answer, collect) so it is exact.
#include <linux/can.h>
#include <linux/can/error.h>
#include <sys/socket.h>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/hw/emulated_motor.hpp"
#include "ciid/hw/joint_map.hpp"
#include "ciid/hw/motor_system.hpp"
#include "test_paths.hpp"

namespace ciid::hw {
namespace {

using namespace std::chrono_literals;
constexpr std::size_t kBuses = 4;
constexpr std::size_t kPerBus = 3;
constexpr int kFaultAfter = 5;

class FakeBuses : public ::testing::Test {
 protected:
  void SetUp() override {
    cfg_ = load_hw_config(test::config_path("hw/go2_buses.yaml"));
    cfg_.fault_after_misses = kFaultAfter;
    ASSERT_EQ(cfg_.buses.size(), kBuses);
    std::vector<CanBus> host;
    for (std::size_t b = 0; b < kBuses; ++b) {
      int sv[2];
      ASSERT_EQ(::socketpair(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK, 0, sv), 0);
      host.push_back(CanBus::adopt_for_testing(sv[0], "host" + std::to_string(b)));
      device_.push_back(CanBus::adopt_for_testing(sv[1], "device" + std::to_string(b)));
      ASSERT_EQ(cfg_.buses[b].motors.size(), kPerBus);
      for (const MotorConfig& m : cfg_.buses[b].motors) drivers_.emplace_back(m, cfg_.buses[b].reply_can_id);
    }
    sys_ = make_motor_system_for_testing(cfg_, std::move(host));
    for (std::size_t g = 0; g < drivers_.size(); ++g)
      drivers_[g].set_joint_state(0.1 * static_cast<double>(g) - 0.5, velocity(g));
  }

  static double velocity(std::size_t g) { return 0.4 + 0.1 * static_cast<double>(g); }
  const JointMap& map(std::size_t g) const { return drivers_[g].config().map; }
  const mit::Ranges& ranges(std::size_t g) const { return drivers_[g].config().model.ranges; }

  // The drivers of every bus answer what has arrived (as firmware would, in order).
  void serve() {
    for (std::size_t b = 0; b < kBuses; ++b) {
      CanFrame in, out;
      std::int64_t t = 0;
      for (;;) {
        const ReadStatus s = device_[b].read(in, t);
        if (s == ReadStatus::empty || s == ReadStatus::error) break;
        if (s != ReadStatus::frame) continue;
        for (std::size_t k = 0; k < kPerBus; ++k) {
          EmulatedMotor& m = drivers_[b * kPerBus + k];
          if (m.config().can_id == in.id && m.handle_frame(in, monotonic_ns(), out)) device_[b].write(out);
        }
      }
    }
  }
  ExchangeStatus tick() {
    sys_->send_commands();
    serve();
    return sys_->collect_replies(Clock::now() + 20ms);
  }
  // enable()/disable() send and collect in one call: the drivers answer from a thread meanwhile.
  template <class F>
  ExchangeStatus with_drivers(F&& f) {
    std::atomic<bool> stop{false};
    std::thread t([&] {
      while (!stop) {
        serve();
        std::this_thread::sleep_for(100us);
      }
    });
    const ExchangeStatus s = f();
    stop = true;
    t.join();
    return s;
  }
  void inject_error(std::size_t b, std::uint32_t cls, std::uint8_t ctrl = 0) {
    CanFrame e;
    e.id = CAN_ERR_FLAG | cls;
    e.len = CAN_ERR_DLC;
    e.data[1] = ctrl;
    ASSERT_EQ(device_[b].write(e), WriteStatus::ok);
  }
  void command_all(const JointCommand& c) {
    for (std::size_t g = 0; g < sys_->motor_count(); ++g) ASSERT_TRUE(sys_->set_command(g, c));
  }
  // The driver holds the joint-side command c (within the MIT quantization).
  void expect_holds(std::size_t g, const JointCommand& c) {
    const mit::Command& got = drivers_[g].last_command();
    EXPECT_NEAR(got.kd, motor_gain(map(g), c.kd), mit::half_step(ranges(g).kd, mit::kGainBits)) << g;
    EXPECT_NEAR(got.kp, motor_gain(map(g), c.kp), mit::half_step(ranges(g).kp, mit::kGainBits)) << g;
    EXPECT_NEAR(got.t, motor_torque(map(g), c.tau_ff), mit::half_step(ranges(g).torque, mit::kTorqueBits))
        << g;
  }
  void enable() {
    ASSERT_EQ(with_drivers([&] { return sys_->enable(Clock::now() + 500ms); }), ExchangeStatus::all_fresh);
    ASSERT_EQ(sys_->lifecycle(), Lifecycle::active);
  }

  HwConfig cfg_;
  std::vector<CanBus> device_;
  std::vector<EmulatedMotor> drivers_;  // bus after bus, like the MotorSystem's motors
  std::unique_ptr<MotorSystem> sys_;
};

const JointCommand kTorque{0.0, 0.0, 0.0, 0.5, 2.0};  // kd 0.5, tau_ff 2 N·m (joint side)
const JointCommand kDamp{0.0, 0.0, 0.0, 3.0, 0.0};    // the daemon's fault command: kd only
const JointCommand kZero{};

TEST_F(FakeBuses, BusOffLatchesOnlyItsOwnMotorsTheOthersTakeDampingAndDisable) {
  enable();
  command_all(kTorque);
  ASSERT_EQ(tick(), ExchangeStatus::all_fresh);
  for (std::size_t g = 0; g < drivers_.size(); ++g) expect_holds(g, kTorque);

  // Bus 1 goes bus-off between two ticks. The error frame is read before this tick's commands are
  // packed, so its motors get zero torque in this very tick; the other nine keep theirs.
  inject_error(1, CAN_ERR_BUSOFF);
  {
    test::AllocationScope no_alloc;
    EXPECT_EQ(tick(), ExchangeStatus::fault);
    EXPECT_EQ(no_alloc.count(), 0u);
  }
  EXPECT_EQ(sys_->bus_health(1).state, BusErrorState::bus_off);
  EXPECT_EQ(sys_->lifecycle(), Lifecycle::active) << "one bus-off bus must not stop the others";
  for (std::size_t g = 0; g < drivers_.size(); ++g) {
    const bool on_bus1 = g / kPerBus == 1;
    EXPECT_EQ(sys_->health(g).faulted, on_bus1) << g;
    expect_holds(g, on_bus1 ? kZero : kTorque);
    EXPECT_TRUE(sys_->state(g).fresh) << g << ": the socketpair still carries the replies";
  }

  // The caller (the daemon's fault reaction) damps every motor: the healthy buses' motors take
  // zero feed-forward with joint damping, tau = -kd * v; bus 1's stay latched at zero torque.
  command_all(kDamp);
  for (int k = 0; k < 3; ++k) EXPECT_EQ(tick(), ExchangeStatus::fault);
  for (std::size_t g = 0; g < drivers_.size(); ++g) {
    const bool on_bus1 = g / kPerBus == 1;
    expect_holds(g, on_bus1 ? kZero : kDamp);
    EXPECT_TRUE(drivers_[g].enabled()) << g;
    // Quantization: v_des = 0 encodes as ±0.016 rad/s at the motor and the position error term is
    // zero (kp 0), so the joint torque is -kd·v within 0.1 N·m.
    const double want = on_bus1 ? 0.0 : -kDamp.kd * velocity(g);
    EXPECT_NEAR(drivers_[g].joint_torque(monotonic_ns()), want, 0.1) << g;
  }

  // Then the disable reaches every motor (exit motor mode also goes to the latched ones).
  with_drivers([&] { return sys_->disable(Clock::now() + 500ms); });
  for (std::size_t g = 0; g < drivers_.size(); ++g) EXPECT_FALSE(drivers_[g].enabled()) << g;
  EXPECT_EQ(sys_->lifecycle(), Lifecycle::inactive);

  // The latch holds until cleared, and a bus still off latches again at the next exchange.
  sys_->clear_faults();
  EXPECT_EQ(tick(), ExchangeStatus::fault);
  for (std::size_t g = 3; g < 6; ++g) EXPECT_TRUE(sys_->health(g).faulted) << g;
  // Restarted: still latched until cleared, then everything runs again.
  inject_error(1, CAN_ERR_RESTARTED);
  EXPECT_EQ(tick(), ExchangeStatus::fault);
  EXPECT_EQ(sys_->bus_health(1).state, BusErrorState::error_active);
  EXPECT_TRUE(sys_->health(4).faulted);
  sys_->clear_faults();
  EXPECT_EQ(tick(), ExchangeStatus::all_fresh);
  enable();
  command_all(kTorque);
  EXPECT_EQ(tick(), ExchangeStatus::all_fresh);
  for (std::size_t g = 0; g < drivers_.size(); ++g) expect_holds(g, kTorque);
}

TEST_F(FakeBuses, EnableIsRefusedWhileABusOffLatchHolds) {
  inject_error(2, CAN_ERR_BUSOFF);
  EXPECT_EQ(with_drivers([&] { return sys_->enable(Clock::now() + 500ms); }), ExchangeStatus::fault);
  EXPECT_EQ(sys_->lifecycle(), Lifecycle::inactive);
}

// A real bus-off bus carries no replies either: once its motors have missed fault_after_misses in
// a row, the system-wide latch (zero torque to every motor) follows, the backstop for a caller
// that kept commanding.
TEST_F(FakeBuses, SilentBusOffMotorsLatchEveryMotorAfterFaultAfterMisses) {
  enable();
  command_all(kTorque);
  ASSERT_EQ(tick(), ExchangeStatus::all_fresh);
  for (std::size_t g = 6; g < 9; ++g) drivers_[g].set_silenced(true);
  inject_error(2, CAN_ERR_BUSOFF);
  for (int k = 1; k < kFaultAfter; ++k) {
    EXPECT_EQ(tick(), ExchangeStatus::fault) << k;
    EXPECT_EQ(sys_->lifecycle(), Lifecycle::active) << k;
    expect_holds(0, kTorque);
    expect_holds(11, kTorque);
  }
  EXPECT_EQ(tick(), ExchangeStatus::fault);  // the fifth miss in a row
  EXPECT_EQ(sys_->lifecycle(), Lifecycle::fault);
  EXPECT_EQ(sys_->health(7).consecutive_misses, static_cast<std::uint32_t>(kFaultAfter));
  tick();
  for (std::size_t g : {0u, 3u, 11u}) expect_holds(g, kZero);
  EXPECT_FALSE(sys_->health(0).faulted) << "only the silent motors are marked";
}

TEST_F(FakeBuses, ErrorPassiveLatchesNothing) {
  enable();
  command_all(kTorque);
  inject_error(3, CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE);
  EXPECT_EQ(tick(), ExchangeStatus::all_fresh);
  EXPECT_EQ(sys_->bus_health(3).state, BusErrorState::error_passive);
  EXPECT_EQ(sys_->lifecycle(), Lifecycle::active);
  for (std::size_t g = 0; g < drivers_.size(); ++g) {
    EXPECT_FALSE(sys_->health(g).faulted) << g;
    expect_holds(g, kTorque);
  }
}

TEST_F(FakeBuses, WrongNumberOfBusesIsAConfigError) {
  std::vector<CanBus> one;
  int sv[2];
  ASSERT_EQ(::socketpair(AF_UNIX, SOCK_DGRAM | SOCK_NONBLOCK, 0, sv), 0);
  one.push_back(CanBus::adopt_for_testing(sv[0], "only"));
  CanBus peer = CanBus::adopt_for_testing(sv[1], "peer");
  EXPECT_THROW(make_motor_system_for_testing(cfg_, std::move(one)), ConfigError);
}

}  // namespace
}  // namespace ciid::hw
