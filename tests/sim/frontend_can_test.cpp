// ciid-sim in real time with its motors on vcan: this test plays the daemon through hw's
// MotorSystem on configs/hw/panda_vcan_buses.yaml, ciid-sim's EmulatedRobot answers on the same
// buses. Needs vcan0..vcan3: run through scripts/run-can-tests.sh (CTest entry sim_can_vm_suite),
// which boots the vcan-vm guest when this host has no vcan.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <yaml-cpp/yaml.h>

#include "ciid/hw/config.hpp"
#include "ciid/hw/motor_system.hpp"
#include "realtime.hpp"
#include "test_paths.hpp"

namespace {

using namespace std::chrono_literals;
using ciid::hw::Clock;
using ciid::hw::ExchangeStatus;
using ciid::hw::JointCommand;

constexpr int kJoints = 7;
const double kQ0[kJoints] = {0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785};

std::filesystem::path write_scene() {
  const auto scenes = ciid::test::config_path("scenes");
  YAML::Node s = YAML::LoadFile((scenes / "panda_rest.yaml").string());
  s["robot"]["urdf"] = (scenes / s["robot"]["urdf"].as<std::string>()).lexically_normal().string();
  // Free flight, no table: the arm falls while the drivers are still disabled, and landing on the
  // table would wedge the pad (the sim has no joint end stops; tests/sim/physics_test.cpp).
  s.remove("environment_file");
  // Joint damping 5 N·m·s/rad (the scene has 0.5): while the drivers are disabled, or faulted on a
  // loaded machine, the arm sinks at a few rad/s instead of spinning its joints up to the encoding
  // range; the PD through the drivers is then well damped too.
  s["robot"]["joints"]["damping"] = 5.0;
  s["control"]["mode"] = "zero";
  s["interfaces"]["can"]["config"] = ciid::test::config_path("hw/panda_vcan_buses.yaml").string();
  s["interfaces"]["can"]["poll_us"] = 200;
  s["interfaces"]["dds"]["enabled"] = false;  // fixed base: nothing for DDS to carry
  const auto path =
      std::filesystem::temp_directory_path() / ("ciid_simio_can_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(path) << s;
  return path;
}

double max_deviation(ciid::hw::MotorSystem& sys) {
  double d = 0.0;
  for (std::size_t i = 0; i < sys.motor_count(); ++i) d = std::max(d, std::abs(sys.state(i).q - kQ0[i]));
  return d;
}

int g_reenables = 0;

// Commands every motor at ~1 kHz for `d`; returns the ticks whose replies were all fresh.
int run_for(ciid::hw::MotorSystem& sys, std::chrono::milliseconds d, double kp, double kd) {
  int fresh = 0;
  const auto end = Clock::now() + d;
  auto next = Clock::now();
  while (Clock::now() < end) {
    // The guest's stalls can cost a few replies in a row; hw then latches a motor fault (zero torque
    // to every motor) that only clear_faults() + enable() lift, as a daemon's reset would.
    if (sys.lifecycle() == ciid::hw::Lifecycle::fault) {
      sys.clear_faults();
      sys.enable(Clock::now() + 2ms);
      ++g_reenables;
    }
    for (std::size_t i = 0; i < sys.motor_count(); ++i)
      sys.set_command(i, JointCommand{kQ0[i], 0.0, kp, kd, 0.0});
    // Wide reply deadline (2 ms): the emulated drivers are polled every 100 us on a loaded machine.
    fresh += sys.exchange(Clock::now() + 2ms) == ExchangeStatus::all_fresh;
    next += 1ms;
    std::this_thread::sleep_until(next);
  }
  return fresh;
}

TEST(FrontendCan, DriversHoldWithPdAndTimeOutToZeroTorque) {
  const auto scene = write_scene();
  const ciid::hw::HwConfig cfg =
      ciid::hw::load_hw_config(ciid::test::config_path("hw/panda_vcan_buses.yaml"));
  auto sys = ciid::hw::make_motor_system(cfg);
  ASSERT_EQ(sys->motor_count(), static_cast<std::size_t>(kJoints));

  std::atomic<bool> stop{false};
  ciid::sim::RealtimeReport rep;
  ciid::sim::RealtimeOptions o;
  o.config = scene.string();
  std::thread sim([&] { rep = ciid::sim::run_realtime(o, stop); });
  // Until the scene is loaded and the drivers answer (they are disabled meanwhile: the arm falls).
  ExchangeStatus en = ExchangeStatus::some_missed;
  for (int i = 0; i < 40 && en != ExchangeStatus::all_fresh; ++i) {
    sys->clear_faults();
    en = sys->enable(Clock::now() + 250ms);
  }
  if (en != ExchangeStatus::all_fresh) {
    stop = true;
    sim.join();
    FAIL() << "the emulated drivers never answered enable";
  }
  // The drivers report the simulated joints; PD hold (kp 400, kd 5: within the MIT ranges) brings the arm
  // back from wherever its fall took it. The vcan-vm guest runs the physics well below real time
  // (about a third) and the arm may have fallen for seconds (wrist torques saturate at 12-18 N·m),
  // so the hold is given up to 15 s of wall clock to converge, checked every 0.5 s.
  // Settled: within 0.1 rad at two checks in a row, 0.5 s apart (the PD is underdamped).
  int fresh = 0, settled = 0;
  double held = 1e9;
  const auto hold_end = Clock::now() + 15s;
  while (Clock::now() < hold_end && settled < 2) {
    fresh += run_for(*sys, 500ms, 400.0, 5.0);
    held = max_deviation(*sys);
    settled = held < 0.1 ? settled + 1 : 0;
  }
  EXPECT_GT(fresh, 50) << "too few ticks with every reply fresh";
  std::printf("hold: %d ticks all fresh, %d re-enables after hw motor faults, deviation %.3f rad\n", fresh,
              g_reenables, held);
  EXPECT_EQ(settled, 2) << "the PD hold through the emulated drivers did not settle within 0.1 rad";
  // Go silent: the drivers' 0.1 s timeout drops the torque and the arm falls. (Zero gains giving
  // zero torque is hw's EmulatedMotor, tested there; the exact timeout after a SIGKILLed
  // commander is fault_can_test.cpp.)
  const double held2 = held;
  std::this_thread::sleep_for(2000ms);
  run_for(*sys, 5ms, 0.0, 0.0);  // one more exchange to read where the joints went
  EXPECT_GT(max_deviation(*sys), held2 + 0.1);

  stop = true;
  sim.join();
  // The physics ran throughout (the guest runs it at a third of real time or less: no rate bound).
  EXPECT_GT(rep.steps, 500u);
  EXPECT_EQ(rep.steps_failed, 0u);
  std::filesystem::remove(scene);
}

}  // namespace
