// ciid-sim's CAN fault injection on vcan (needs vcan0..vcan3: run through scripts/run-can-tests.sh,
// CTest entry sim_can_vm_suite, which boots the vcan-vm guest when this host has no vcan).
//   1. Sim level, both ends in one thread so every count is exact whatever the guest's timing:
//      ciid-sim's CanFrontend (the emulated drivers + the scene's fault schedule, sim time driven
//      by the test) against hw's MotorSystem (the daemon's driver layer) on the Panda layout.
//   2. End to end: ciid-sim's real-time loop (run_realtime, the schedule from the scene) in a
//      thread, ciidd's DaemonCore + CanIo ticking in this one: the daemon reaches the documented
//      state within the documented ticks (docs/daemon.md, Faults).
//   3. SIGKILL of a process commanding the emulated drivers: their torque goes to zero within the
//      motor model's timeout.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "alloc_counter.hpp"
#include "can_frontend.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/daemon/builtin.hpp"
#include "ciid/daemon/can_io.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/hw/config.hpp"
#include "ciid/hw/emulated_motor.hpp"
#include "ciid/hw/motor_system.hpp"
#include "ciid/sim/scene.hpp"
#include "realtime.hpp"
#include "test_paths.hpp"

namespace {

using namespace std::chrono_literals;
using ciid::hw::BusErrorState;
using ciid::hw::Clock;
using ciid::hw::JointCommand;
using ciid::sim::CanFrontend;

constexpr std::size_t kMotors = 7;  // Panda layout: vcan0 {j1, j2}, vcan1 {j3, j4}, vcan2 {j5, j6, j7}

std::filesystem::path layout() { return ciid::test::config_path("hw/panda_vcan_buses.yaml"); }

// ---------- 1. sim level, one thread ----------

// CanFrontend with the fault schedule `faults` (YAML list), and hw's MotorSystem as the host.
class Rig {
 public:
  explicit Rig(const std::string& faults)
      : scene_(
            ciid::sim::load_scene(ciid::test::config_path("scenes/panda_rest.yaml"), {"faults=" + faults})),
        can_(*scene_.model, layout(), scene_.faults, "panda_rest.yaml"),
        sys_(ciid::hw::make_motor_system(ciid::hw::load_hw_config(layout()))) {
    can_.update_faults(-1.0);  // nothing active yet: enable first
    // Enable with the drivers serviced from a helper thread (enable() waits for the replies).
    std::atomic<bool> run{true};
    std::thread drivers([&] {
      while (run) {
        can_.service(ciid::hw::monotonic_ns());
        std::this_thread::sleep_for(50us);
      }
    });
    ciid::hw::ExchangeStatus st = ciid::hw::ExchangeStatus::some_missed;
    for (int i = 0; i < 20 && st != ciid::hw::ExchangeStatus::all_fresh; ++i)
      st = sys_->enable(Clock::now() + 50ms);
    run = false;
    drivers.join();
    enabled_ = st == ciid::hw::ExchangeStatus::all_fresh;
  }

  // One tick at sim time k ms: faults, commands (tau_ff 1 N·m, no gains), the drivers answer every
  // frame (waiting until all have been read off the sockets), the host collects.
  void tick() {
    can_.update_faults(static_cast<double>(k_) * 1e-3);
    for (std::size_t i = 0; i < kMotors; ++i) sys_->set_command(i, JointCommand{0.0, 0.0, 0.0, 0.0, 1.0});
    const std::uint64_t before = frames_read();
    sys_->send_commands();
    const auto give_up = Clock::now() + 20ms;
    while (frames_read() < before + kMotors && Clock::now() < give_up) can_.service(ciid::hw::monotonic_ns());
    sys_->collect_replies(Clock::now() + 5ms);
    for (std::size_t i = 0; i < kMotors; ++i) missed_[i] += sys_->state(i).fresh ? 0 : 1;
    ++k_;
  }
  // Every frame the sim took off a socket, whatever became of it.
  std::uint64_t frames_read() const {
    const auto& c = can_.fault_counters();
    return can_.frames_handled() + c.commands_dropped + c.frames_silenced + c.frames_bus_off;
  }

  bool enabled() const { return enabled_; }
  CanFrontend& can() { return can_; }
  ciid::hw::MotorSystem& sys() { return *sys_; }
  ciid::hw::EmulatedMotor& driver(std::size_t i) { return can_.robot().motor(i); }
  // Ticks without a fresh reply, less the replies that came after their tick's deadline (a guest
  // stall between the driver's write and the host's read): what the faults alone account for.
  std::uint64_t missed(std::size_t i) const { return missed_[i] - sys_->health(i).late_replies; }

 private:
  ciid::sim::Scene scene_;
  CanFrontend can_;
  std::unique_ptr<ciid::hw::MotorSystem> sys_;
  bool enabled_ = false;
  long k_ = 0;
  std::uint64_t missed_[kMotors] = {};
};

TEST(SimFaultCan, SilencedMotorMissesExactlyItsWindowAndTheOthersNothing) {
  // Ticks k = 101..150 (sim time 0.101..0.150 s) are in [0.1005, 0.1505): exactly 50.
  Rig rig("[{type: motor_silent, target: panda_joint4, at: 0.1005, duration: 0.05}]");
  ASSERT_TRUE(rig.enabled());
  for (int k = 0; k < 200; ++k) rig.tick();
  EXPECT_EQ(rig.missed(3), 50u);
  for (std::size_t i : {0u, 1u, 2u, 4u, 5u, 6u}) EXPECT_EQ(rig.missed(i), 0u) << i;
  EXPECT_EQ(rig.can().fault_counters().frames_silenced, 50u);
  EXPECT_EQ(rig.driver(3).commands_received(), 150u) << "a silenced driver takes no command";
  EXPECT_EQ(rig.driver(2).commands_received(), 200u);
  // hw latched the motor fault on its 5th miss; the motor answers again after the window.
  EXPECT_TRUE(rig.sys().health(3).faulted);
  EXPECT_TRUE(rig.sys().state(3).fresh);
}

TEST(SimFaultCan, DroppedFramesAreLostAtTheirRateAndCountedExactly) {
  Rig rig(
      "[{type: drop_frames, target: vcan0, frames: commands, rate: 0.3},"
      " {type: drop_frames, target: vcan2, frames: replies, rate: 0.2}]");
  ASSERT_TRUE(rig.enabled());
  const int n = 1500;
  std::size_t allocs = 0;
  {
    // Both ends are real-time code: the sim's fault handling and servicing, hw's exchange.
    ciid::test::AllocationScope scope;
    for (int k = 0; k < n; ++k) rig.tick();
    allocs = scope.count();
  }
  EXPECT_EQ(allocs, 0u) << "fault injection or servicing allocated";
  const auto& c = rig.can().fault_counters();
  // Every lost frame is one missed reply on the host, and nothing else is missed.
  EXPECT_EQ(rig.missed(0) + rig.missed(1), c.commands_dropped);
  EXPECT_EQ(rig.missed(4) + rig.missed(5) + rig.missed(6), c.replies_dropped);
  EXPECT_EQ(rig.missed(2) + rig.missed(3), 0u);
  // A dropped command never reached its driver; a dropped reply's command did.
  EXPECT_EQ(rig.driver(0).commands_received() + rig.driver(1).commands_received() + c.commands_dropped,
            2u * n);
  for (std::size_t i : {4u, 5u, 6u})
    EXPECT_EQ(rig.driver(i).commands_received(), static_cast<std::uint64_t>(n));
  // The rates, within 5 standard deviations.
  auto near_rate = [](double hits, double trials, double p) {
    EXPECT_NEAR(hits, trials * p, 5.0 * std::sqrt(trials * p * (1 - p))) << hits << " of " << trials;
  };
  near_rate(static_cast<double>(c.commands_dropped), 2.0 * n, 0.3);
  near_rate(static_cast<double>(c.replies_dropped), 3.0 * n, 0.2);
}

TEST(SimFaultCan, CorruptedRepliesAreDroppedAndCountedByTheHostDecoder) {
  // bad_length on joint 1 for ticks 1..100; bad_data (a motor id not on the bus) on vcan2 at 0.5.
  Rig rig(
      "[{type: corrupt_frames, target: panda_joint1, corruption: bad_length, at: 0.0005, duration: 0.1},"
      " {type: corrupt_frames, target: vcan2, corruption: bad_data, rate: 0.5}]");
  ASSERT_TRUE(rig.enabled());
  const int n = 600;
  for (int k = 0; k < n; ++k) rig.tick();
  const auto& c = rig.can().fault_counters();
  const ciid::hw::BusHealth b0 = rig.sys().bus_health(0), b2 = rig.sys().bus_health(2);
  EXPECT_EQ(b0.rx_bad_reply, 100u);
  EXPECT_EQ(rig.missed(0), 100u);
  EXPECT_EQ(rig.missed(1), 0u);
  EXPECT_EQ(b2.rx_unknown_motor, c.replies_corrupted - 100u);
  EXPECT_EQ(rig.missed(4) + rig.missed(5) + rig.missed(6), b2.rx_unknown_motor);
  EXPECT_NEAR(static_cast<double>(b2.rx_unknown_motor), 0.5 * 3 * n, 5.0 * std::sqrt(3 * n * 0.25));
  EXPECT_EQ(b0.rx_unknown_motor + b2.rx_bad_reply, 0u);
  EXPECT_EQ(b0.counters.rx_malformed + b2.counters.rx_malformed, 0u) << "well-formed CAN frames, bad replies";
}

TEST(SimFaultCan, BusOffCutsTheDriversAndReachesTheHostErrorPassiveToo) {
  // Bus-off on vcan1 for ticks 51..250 (0.2 s of sim time, at ~1 ms of wall clock a tick: longer
  // than the drivers' 0.1 s timeout); error-passive on vcan2 for ticks 301..350.
  Rig rig(
      "[{type: bus_off, target: vcan1, at: 0.0505, duration: 0.2},"
      " {type: error_passive, target: vcan2, at: 0.3005, duration: 0.05}]");
  ASSERT_TRUE(rig.enabled());
  auto next = Clock::now();
  auto paced = [&](int ticks) {
    for (int k = 0; k < ticks; ++k) {
      rig.tick();
      next += 1ms;
      std::this_thread::sleep_until(next);
    }
  };
  paced(51);  // ticks 0..50
  EXPECT_EQ(rig.sys().bus_health(1).state, BusErrorState::error_active);
  paced(1);  // tick 51: the error frame is written at the edge and read by the host's collect
  EXPECT_EQ(rig.sys().bus_health(1).state, BusErrorState::bus_off);
  // hw latches the bus-off bus's motors at once, and only them: the other buses keep their commands.
  EXPECT_TRUE(rig.sys().health(2).faulted && rig.sys().health(3).faulted);
  EXPECT_FALSE(rig.sys().health(0).faulted || rig.sys().health(4).faulted);
  EXPECT_EQ(rig.sys().lifecycle(), ciid::hw::Lifecycle::active) << "one bus-off bus must not stop the others";
  const std::uint64_t got2 = rig.driver(2).commands_received();
  paced(190);  // ticks 52..241: > 0.1 s of wall clock without a frame on vcan1
  // Its motors silent for fault_after_misses ticks in a row: the system-wide latch (backstop).
  EXPECT_EQ(rig.sys().lifecycle(), ciid::hw::Lifecycle::fault);
  EXPECT_EQ(rig.driver(2).commands_received(), got2) << "no frame reaches a bus-off bus's drivers";
  const std::int64_t now = ciid::hw::monotonic_ns();
  EXPECT_TRUE(rig.driver(2).timed_out(now));
  EXPECT_EQ(rig.driver(2).joint_torque(now), 0.0);
  EXPECT_EQ(rig.driver(3).joint_torque(now), 0.0);
  EXPECT_GT(rig.driver(0).commands_received(), 200u) << "the other buses still carry frames";
  EXPECT_EQ(rig.missed(2), 191u);
  paced(10);  // tick 251: restarted
  EXPECT_EQ(rig.sys().bus_health(1).state, BusErrorState::error_active);
  EXPECT_TRUE(rig.sys().state(2).fresh);
  EXPECT_EQ(rig.missed(2), 200u) << "exactly the window";
  paced(49);  // ticks 252..300
  EXPECT_EQ(rig.sys().bus_health(2).state, BusErrorState::error_active);
  paced(1);  // tick 301
  EXPECT_EQ(rig.sys().bus_health(2).state, BusErrorState::error_passive);
  paced(49);
  EXPECT_EQ(rig.sys().bus_health(2).state, BusErrorState::error_passive);
  EXPECT_EQ(rig.missed(4) + rig.missed(5) + rig.missed(6), 0u) << "error-passive frames still flow";
  paced(1);  // tick 351: back to error-active
  EXPECT_EQ(rig.sys().bus_health(2).state, BusErrorState::error_active);
  EXPECT_EQ(rig.can().fault_counters().error_frames_sent, 4u);
  EXPECT_EQ(rig.can().fault_counters().frames_bus_off, 2u * 200u);
}

TEST(SimFaultCan, UnknownTargetIsAConfigErrorNamingTheKey) {
  const auto scene = ciid::sim::load_scene(ciid::test::config_path("scenes/panda_rest.yaml"),
                                           {"faults=[{type: bus_off, target: panda_joint1}, "
                                            "{type: motor_silent, target: vcan9}]"});
  try {
    CanFrontend c(*scene.model, layout(), {scene.faults[1]}, "s.yaml");
    ADD_FAILURE() << "vcan9 accepted";
  } catch (const ciid::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("s.yaml: faults[1].target"), std::string::npos) << e.what();
  }
  try {
    CanFrontend c(*scene.model, layout(), {scene.faults[0]}, "s.yaml");
    ADD_FAILURE() << "a joint accepted as a bus";
  } catch (const ciid::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("bus faults take a bus"), std::string::npos) << e.what();
  }
}

// ---------- 2. end to end: ciid-sim's loop + ciidd's core ----------

// The end-to-end runs put Mini Cheetah drivers (6-byte replies) on every joint of the Panda
// layout's buses: ciidd's io.mode can builds its motor models from `ranges` only, with the 6-byte
// reply of the Katz firmware (it has no reply_bytes setting yet), so it cannot decode the CubeMars
// drivers' 8-byte replies of panda_vcan_buses.yaml. The scene's own PD hold carries the arm.
std::filesystem::path write_e2e_layout() {
  YAML::Node l = YAML::LoadFile(layout().string());
  l["motor_models_file"] = ciid::test::config_path("hw/motor_models.yaml").string();
  for (auto bus : l["buses"])
    for (auto m : bus["motors"]) m["model"] = "mini_cheetah";
  const auto path =
      std::filesystem::temp_directory_path() / ("ciid_simfault_layout_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(path) << l;
  return path;
}

// The Panda as ciidd sees it on vcan0..2 (that layout's ids, ranges and buses).
const char* kDaemonYaml = R"(
io: {mode: can, reply_timeout_us: 900}
robot: {model: PANDA}
motors:
  - {joint: panda_joint1, bus: vcan0, can_id: 1, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
  - {joint: panda_joint2, bus: vcan0, can_id: 2, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
  - {joint: panda_joint3, bus: vcan1, can_id: 3, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
  - {joint: panda_joint4, bus: vcan1, can_id: 4, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
  - {joint: panda_joint5, bus: vcan2, can_id: 5, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
  - {joint: panda_joint6, bus: vcan2, can_id: 6, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
  - {joint: panda_joint7, bus: vcan2, can_id: 7, ranges: {p: [-12.5, 12.5], v: 65, kp: 500, kd: 5, t: 18}}
controller: {type: joint_hold, kp: 20, kd: 1}
safety: {motor_silent_ticks: 50, damping_time_s: 0.05}
shutdown: {timeout_s: 1}
)";

// ciid-sim's scene for the end-to-end runs: the Panda in free flight (no table to land on), its
// own PD hold on (the daemon's joint_hold adds to it), the drivers on the Panda layout.
std::filesystem::path write_scene(const std::string& faults) {
  const auto scenes = ciid::test::config_path("scenes");
  YAML::Node s = YAML::LoadFile((scenes / "panda_rest.yaml").string());
  s["robot"]["urdf"] = (scenes / s["robot"]["urdf"].as<std::string>()).lexically_normal().string();
  s.remove("environment_file");
  s["interfaces"]["can"]["config"] = write_e2e_layout().string();
  s["interfaces"]["dds"]["enabled"] = false;
  s["faults"] = YAML::Load(faults);
  const auto path =
      std::filesystem::temp_directory_path() / ("ciid_simfault_e2e_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(path) << s;
  return path;
}

struct TickLog {
  ciid::daemon::Mode mode;
  bool replied_target, others_replied, bus_off, error_passive;
  ciid::daemon::FaultSet cause;
  double max_abs_tau_cmd;
};

// Runs ciid-sim (thread) with `faults` and the daemon core here: activate, then tick until
// `until(log)` or `max_ticks`. `target` is the motor whose replies are logged separately.
std::vector<TickLog> run_e2e(const std::string& faults, std::size_t target, int max_ticks,
                             bool (*until)(const TickLog&)) {
  const auto scene = write_scene(faults);
  std::atomic<bool> stop{false};
  ciid::sim::RealtimeOptions o;
  o.config = scene.string();
  std::thread sim([&] { ciid::sim::run_realtime(o, stop); });

  YAML::Node root = YAML::Load(kDaemonYaml);
  root["robot"]["model"] = ciid::test::config_path("robots/panda/panda.urdf").string();
  const ciid::daemon::DaemonConfig cfg = ciid::daemon::parse_config(root, "fault_can_test.yaml");
  ciid::daemon::CanIo io(cfg);
  ciid::daemon::JointHoldController ctrl(std::vector<double>(kMotors, 20.0),
                                         std::vector<double>(kMotors, 1.0));
  ciid::daemon::CoreSettings cs;
  for (const auto& m : cfg.motors) {
    cs.command.push_back(m.command);
    cs.joints.push_back(m.joint_limit);
  }
  cs.thresholds = cfg.safety.thresholds;
  cs.thresholds.state_deadline_ns = 1'000'000'000;  // the guest's timing is loose
  cs.state_machine = cfg.safety.state_machine;
  ciid::daemon::DaemonCore core(cs, io, ctrl);

  std::vector<TickLog> log;
  auto next = Clock::now();
  auto tick = [&] {
    core.step(ciid::daemon::monotonic_now_ns());
    next += 1ms;
    std::this_thread::sleep_until(next);
  };
  // Until every driver answers (scene load), then activate.
  for (int i = 0; i < 10000 && !core.diagnostics().all_motors_valid; ++i) tick();
  core.requests().post(ciid::daemon::Request::kActivate);
  for (int i = 0; i < 200 && core.mode() != ciid::daemon::Mode::kActive; ++i) tick();
  {
    const auto d = core.diagnostics();
    std::string replied;
    for (auto r : core.state().replied) replied += r ? '1' : '0';
    EXPECT_EQ(core.mode(), ciid::daemon::Mode::kActive)
        << "the daemon did not activate: all valid " << d.all_motors_valid << ", ticks " << d.ticks
        << ", rejected requests " << d.rejected_requests << ", replied " << replied << ", faults "
        << d.faults.bits();
  }
  for (int i = 0; i < max_ticks && core.mode() == ciid::daemon::Mode::kActive; ++i) {
    tick();
    const auto& s = core.state();
    TickLog l{};
    l.mode = core.mode();
    l.replied_target = s.replied[target] != 0;
    l.others_replied = true;
    for (std::size_t m = 0; m < kMotors; ++m)
      if (m != target) l.others_replied = l.others_replied && s.replied[m] != 0;
    l.bus_off = s.bus_off;
    l.error_passive = s.bus_error_passive;
    l.cause = core.diagnostics().cause;
    for (const auto& c : core.last_command())
      l.max_abs_tau_cmd = std::max(l.max_abs_tau_cmd, std::isfinite(c.tau) ? std::abs(c.tau) : 1e300);
    log.push_back(l);
    if (until(l)) break;
  }
  for (int i = 0; i < 100; ++i) tick();  // damping ends, motors disabled
  EXPECT_FALSE(core.diagnostics().motors_enabled);
  stop = true;
  sim.join();
  std::filesystem::remove(scene);
  return log;
}

bool left_active(const TickLog& l) { return l.mode != ciid::daemon::Mode::kActive; }

// The TCG guest can stall both processes' threads for tens of ms when the host is busy; a run in
// which the daemon left `active` before the injected fault showed up (so for another reason, e.g.
// every motor silent through such a stall) says nothing about the injection. Such void runs are
// reported and repeated, at most three runs in all; a run that saw the injected condition is the
// one judged.
template <class Saw>
std::vector<TickLog> run_e2e_judged(const std::string& faults, std::size_t target, Saw saw) {
  std::vector<TickLog> log;
  for (int attempt = 1; attempt <= 3; ++attempt) {
    log = run_e2e(faults, target, 20000, left_active);
    if (log.empty() || saw(log)) return log;
    std::printf("void run %d: the daemon left active after %zu ticks, cause bits %u, before the injection\n",
                attempt, log.size(), log.back().cause.bits());
  }
  return log;
}

TEST(SimFaultCanEndToEnd, SilencedMotorFaultsTheDaemonOnTheNthSilentTick) {
  // Sim time 1.0 s: long after the daemon activated (it does so within ~0.1 s of the drivers
  // answering); silent until the end.
  const auto log =
      run_e2e_judged("[{type: motor_silent, target: panda_joint4, at: 1.0}]", 3, [](const auto& l) {
        // Seen: the target silent for N ticks while the other motors kept answering (a guest
        // stall silences every motor at once).
        int run = 0, others = 0;
        for (auto it = l.rbegin(); it != l.rend() && !it->replied_target; ++it) {
          ++run;
          others += it->others_replied;
        }
        return run >= 50 && others >= run / 2;
      });
  ASSERT_FALSE(log.empty());
  const TickLog& last = log.back();
  ASSERT_EQ(last.mode, ciid::daemon::Mode::kFault) << "mode " << static_cast<int>(last.mode);
  EXPECT_TRUE(last.cause.has(ciid::daemon::FaultKind::kMotorSilent)) << "cause bits " << last.cause.bits();
  // The silent run that ended in the fault: the documented N = motor_silent_ticks (50) ticks.
  int run = 0;
  for (auto it = log.rbegin(); it != log.rend() && !it->replied_target; ++it) ++run;
  EXPECT_EQ(run, 50) << "after " << log.size() << " active ticks, cause bits " << last.cause.bits();
  // It was the injected fault, not a stall of the guest: the other motors kept answering.
  int others = 0;
  for (std::size_t k = log.size() - static_cast<std::size_t>(run); k < log.size(); ++k)
    others += log[k].others_replied;
  EXPECT_GE(others, run / 2);
  EXPECT_GT(log.size(), 200u) << "active for a while before the injection";
  for (const TickLog& l : log) EXPECT_LE(l.max_abs_tau_cmd, 18.0) << "within the motors' torque limit";
}

TEST(SimFaultCanEndToEnd, BusOffFaultsTheDaemonInTheSameTick) {
  const auto log =
      run_e2e_judged("[{type: bus_off, target: vcan2, at: 1.0, duration: 0.5}]", 4, [](const auto& l) {
        return std::any_of(l.begin(), l.end(), [](const TickLog& t) { return t.bus_off; });
      });
  ASSERT_FALSE(log.empty());
  std::size_t first = 0;
  while (first < log.size() && !log[first].bus_off) ++first;
  ASSERT_LT(first, log.size()) << "the daemon never saw bus-off";
  EXPECT_EQ(log[first].mode, ciid::daemon::Mode::kFault) << "same tick";
  EXPECT_TRUE(log[first].cause.has(ciid::daemon::FaultKind::kBusOff));
}

TEST(SimFaultCanEndToEnd, ErrorPassiveDampsTheDaemonInTheSameTick) {
  const auto log =
      run_e2e_judged("[{type: error_passive, target: vcan1, at: 1.0, duration: 0.5}]", 2, [](const auto& l) {
        return std::any_of(l.begin(), l.end(), [](const TickLog& t) { return t.error_passive; });
      });
  ASSERT_FALSE(log.empty());
  std::size_t first = 0;
  while (first < log.size() && !log[first].error_passive) ++first;
  ASSERT_LT(first, log.size()) << "the daemon never saw error-passive";
  EXPECT_EQ(log[first].mode, ciid::daemon::Mode::kDamping) << "same tick";
  EXPECT_TRUE(log[first].cause.has(ciid::daemon::FaultKind::kBusErrorPassive));
}

// ---------- 3. SIGKILL of the commanding process ----------

TEST(SimFaultCanKill, SigkilledCommanderLeavesTheDriversAtZeroTorqueWithinTheirTimeout) {
  // The commander is forked before any thread exists here: it enables the drivers and sends
  // tau_ff = 1 N·m to each at ~1 kHz until it is killed.
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    close(ready[0]);
    auto sys = ciid::hw::make_motor_system(ciid::hw::load_hw_config(layout()));
    while (sys->enable(Clock::now() + 50ms) != ciid::hw::ExchangeStatus::all_fresh) sys->clear_faults();
    const char ok = 1;
    if (write(ready[1], &ok, 1) != 1) _exit(3);
    auto next = Clock::now();
    for (;;) {
      // A commander that keeps trying: the guest's stalls can cost it replies, and hw then latches
      // a fault (zero torque) that only a re-enable clears.
      if (sys->lifecycle() == ciid::hw::Lifecycle::fault) {
        sys->clear_faults();
        sys->enable(Clock::now() + 2ms);
      }
      for (std::size_t i = 0; i < kMotors; ++i) sys->set_command(i, JointCommand{0.0, 0.0, 0.0, 0.0, 1.0});
      sys->exchange(Clock::now() + 2ms);
      next += 1ms;
      std::this_thread::sleep_until(next);
    }
  }
  close(ready[1]);
  // ciid-sim's CAN face (its drivers) serviced every 100 us, as the real-time loop does between
  // steps; each pass records the time and the drivers' torques.
  const auto scene = ciid::sim::load_scene(ciid::test::config_path("scenes/panda_rest.yaml"));
  CanFrontend can(*scene.model, layout());
  const double timeout_s = can.robot().motor(0).config().model.timeout_s;
  ASSERT_EQ(timeout_s, 0.1);
  Eigen::VectorXd tau(kMotors);
  bool child_ready = false;
  std::int64_t kill_ns = 0, zero_ns = 0, last_cmd_ns = 0;
  std::uint64_t cmds = 0;
  const std::int64_t give_up = ciid::hw::monotonic_ns() + 20'000'000'000;
  while (ciid::hw::monotonic_ns() < give_up) {
    const std::int64_t now = ciid::hw::monotonic_ns();
    can.service(now);
    std::uint64_t c = 0;
    for (std::size_t i = 0; i < kMotors; ++i) c += can.robot().motor(i).commands_received();
    if (c != cmds) last_cmd_ns = now;
    cmds = c;
    can.torque(now, tau);
    if (!child_ready) {
      pollfd p{ready[0], POLLIN, 0};
      child_ready = poll(&p, 1, 0) == 1;
    } else if (kill_ns == 0 && cmds > 500 && (tau.array().abs() > 0.5).all()) {
      kill(child, SIGKILL);  // mid-stream: the drivers are applying its torque
      kill_ns = ciid::hw::monotonic_ns();
    } else if (kill_ns != 0 && tau.isZero(0.0)) {
      zero_ns = now;
      break;
    }
    std::this_thread::sleep_for(100us);
  }
  if (kill_ns == 0) kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  close(ready[0]);
  ASSERT_NE(kill_ns, 0) << "the commander never got every driver to 1 N·m: " << cmds << " commands, torques "
                        << tau.transpose() << (child_ready ? "" : ", the child never enabled");
  ASSERT_NE(zero_ns, 0) << "the drivers kept their torque after the commander died";
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
  const double after_kill = static_cast<double>(zero_ns - kill_ns) * 1e-9;
  const double after_last = static_cast<double>(zero_ns - last_cmd_ns) * 1e-9;
  std::printf("torque zero %.1f ms after SIGKILL, %.1f ms after the last command (timeout %.0f ms)\n",
              after_kill * 1e3, after_last * 1e3, timeout_s * 1e3);
  // Within the timeout of the kill (plus the polling period and a guest stall allowance)...
  EXPECT_LE(after_kill, timeout_s + 0.02);
  // ...and not before the timeout ran out since the last command the drivers got.
  EXPECT_GE(after_last, timeout_s - 0.001);
}

}  // namespace
