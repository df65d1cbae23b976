// ciid-sim's DDS stream faults (freeze_state, non_finite) on the host, measured twice in one run:
// by a plain peer subscriber (the sim stops publishing / publishes NaN, rejected at the transport
// boundary and counted) and end to end by ciidd's DaemonCore + DdsIo ticking here against
// ciid-sim's real-time loop in a thread: the daemon damps on `stale_state` in the tick the state's
// age passes the deadline (150 ms here), and never sees a NaN. Own domain and namespace per process.
#include <gtest/gtest.h>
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

#include "ciid/daemon/builtin.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/daemon/dds_io.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"
#include "realtime.hpp"
#include "test_paths.hpp"

namespace {

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;
using namespace std::chrono_literals;
using ciid::daemon::Mode;

constexpr std::size_t kJoints = 7;

// The simulator's frontend, the daemon's DdsIo and a peer are three participants in this process:
// Fast DDS's intraprocess delivery off before any exists, so they talk over shared memory as the
// processes do. With it on, two participants' liveliness announcements deadlocked their event
// threads under load and the simulator's teardown (delete_datawriter) waited on them for good:
// the 180 s hang (transport::set_intraprocess_delivery).
const bool kIntraprocessOff = (tr::set_intraprocess_delivery(false), true);
// safety.state_deadline_ms: 150. The simulator runs in a thread of this test at normal priority:
// with 50 ms, a loaded machine (load ~12 on 2 cores) starved it past the deadline before the
// injection in ~1.5% of runs (the daemon damped on a stale state before any NaN was published).
// Still below the 0.5 s of each injected fault and the 200 silent ticks.
constexpr std::int64_t kDeadlineNs = 150'000'000;

std::uint32_t test_domain() { return 40u + static_cast<std::uint32_t>(getpid() % 80); }
std::string test_ns() { return "simfault" + std::to_string(getpid()); }

// panda_rest.yaml (its own PD hold carries the arm), on the floor, DDS on this test's domain.
std::filesystem::path write_scene(const std::string& faults) {
  const auto scenes = ciid::test::config_path("scenes");
  YAML::Node s = YAML::LoadFile((scenes / "panda_rest.yaml").string());
  s["robot"]["urdf"] = (scenes / s["robot"]["urdf"].as<std::string>()).lexically_normal().string();
  s["environment_file"] = ciid::test::config_path("environments/flat_ground.yaml").string();
  s["interfaces"]["dds"]["domain"] = test_domain();
  s["interfaces"]["dds"]["namespace"] = test_ns();
  s["faults"] = YAML::Load(faults);
  const auto path =
      std::filesystem::temp_directory_path() / ("ciid_simfault_dds_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(path) << s;
  return path;
}

struct Tick {
  Mode mode;
  std::int64_t age_ns;
  ciid::daemon::FaultSet cause;
  std::uint64_t peer_accepted, peer_nonfinite;
  bool state_finite;
};

struct RunLog {
  std::vector<Tick> ticks;
  std::uint64_t daemon_rejected = 0;
};

// ciid-sim with `faults` in a thread; here a peer subscriber and the daemon core on DdsIo, ticking
// at ~1 kHz: activate once every joint has delivered a state, then run until the daemon leaves
// active (or 8 s), then let the damping finish.
RunLog run(const std::string& faults) {
  const auto scene = write_scene(faults);
  std::atomic<bool> stop{false};
  ciid::sim::RealtimeOptions o;
  o.config = scene.string();
  std::thread sim([&] { ciid::sim::run_realtime(o, stop); });

  tr::ParticipantOptions po;
  po.domain = test_domain();
  po.ns = test_ns();
  po.name = "fault_dds_test_peer";
  tr::Participant peer(po);
  tr::SubscriberOptions<msg::RobotState> so;
  so.limits.joints = kJoints;
  tr::Subscriber<msg::RobotState> state(peer, so);

  ciid::daemon::CommandLimits lim;
  lim.tau_max = 87;
  lim.kp_max = 1000;
  lim.kd_max = 50;
  lim.q_min = -4;
  lim.q_max = 4;
  lim.dq_max = 20;
  lim.damping_kd = 1.0;
  ciid::daemon::DdsIoOptions io_opt;
  io_opt.domain = test_domain();
  io_opt.ns = test_ns();
  io_opt.joints = kJoints;
  io_opt.limits.assign(kJoints, lim);
  ciid::daemon::DdsIo io(io_opt);
  EXPECT_TRUE(io.wait_for_peers(0, 20s)) << "the simulator's endpoints did not match";
  ciid::daemon::JointHoldController ctrl(std::vector<double>(kJoints, 20.0),
                                         std::vector<double>(kJoints, 1.0));
  ciid::daemon::CoreSettings cs;
  cs.command.assign(kJoints, lim);
  cs.joints.assign(kJoints, ciid::daemon::JointLimit{-4, 4, 20});
  cs.thresholds.motor_silent_ticks = 200;
  cs.thresholds.state_deadline_ns = kDeadlineNs;
  cs.state_machine.damping_ticks = 50;
  ciid::daemon::DaemonCore core(cs, io, ctrl);

  RunLog r;
  auto next = std::chrono::steady_clock::now();
  auto tick = [&] {
    core.step(ciid::daemon::monotonic_now_ns());
    state.update();
    next += 1ms;
    std::this_thread::sleep_until(next);
  };
  for (int i = 0; i < 20000 && !core.diagnostics().all_motors_valid; ++i) tick();
  core.requests().post(ciid::daemon::Request::kActivate);
  for (int i = 0; i < 500 && core.mode() != Mode::kActive; ++i) tick();
  EXPECT_EQ(core.mode(), Mode::kActive) << "the daemon did not activate";
  for (int i = 0; i < 8000 && core.mode() == Mode::kActive; ++i) {
    tick();
    const auto d = core.diagnostics();
    Tick t{};
    t.mode = core.mode();
    t.age_ns = d.state_age_ns;
    t.cause = d.cause;
    t.peer_accepted = state.counters().accepted;
    t.peer_nonfinite = state.counters().rejected_by[static_cast<int>(tr::Reject::non_finite)];
    t.state_finite = true;
    for (double q : core.state().q) t.state_finite = t.state_finite && std::isfinite(q);
    r.ticks.push_back(t);
  }
  for (int i = 0; i < 100; ++i) tick();
  EXPECT_FALSE(core.diagnostics().motors_enabled) << "damping ended with the motors disabled";
  r.daemon_rejected = io.samples_rejected();
  stop = true;
  sim.join();
  std::filesystem::remove(scene);
  return r;
}

// The daemon damps on stale_state in the first tick whose state is older than the deadline.
void expect_stale_damping(const RunLog& r) {
  ASSERT_FALSE(r.ticks.empty());
  const Tick& last = r.ticks.back();
  EXPECT_EQ(last.mode, Mode::kDamping);
  EXPECT_TRUE(last.cause.has(ciid::daemon::FaultKind::kStaleState)) << "cause bits " << last.cause.bits();
  EXPECT_FALSE(last.cause.has(ciid::daemon::FaultKind::kNonFinite));
  std::size_t first = 0;
  while (first < r.ticks.size() && r.ticks[first].age_ns <= kDeadlineNs) ++first;
  ASSERT_LT(first, r.ticks.size());
  EXPECT_EQ(first, r.ticks.size() - 1) << "damping in the tick the age passed the deadline";
  EXPECT_GT(r.ticks.size(), 300u) << "active for a while before the injection";
  for (const Tick& t : r.ticks) EXPECT_TRUE(t.state_finite) << "a NaN reached the daemon";
}

TEST(SimFaultDds, FrozenStateStreamStopsTheSamplesAndTheDaemonDamps) {
  const RunLog r = run("[{type: freeze_state, at: 1.0, duration: 0.5}]");
  expect_stale_damping(r);
  // The peer got nothing during the freeze: no new sample in the last deadline's worth of ticks.
  ASSERT_GT(r.ticks.size(), 30u);
  const Tick& last = r.ticks.back();
  EXPECT_EQ(last.peer_accepted, r.ticks[r.ticks.size() - 15].peer_accepted) << "samples kept coming";
  EXPECT_EQ(last.peer_nonfinite, 0u);
  EXPECT_EQ(r.daemon_rejected, 0u);
}

TEST(SimFaultDds, NonFiniteStateIsRejectedAtTheBoundaryAndTheDaemonDamps) {
  const RunLog r = run("[{type: non_finite, target: panda_joint2, at: 1.0, duration: 0.5}]");
  expect_stale_damping(r);
  // The sim did publish (NaN samples, each rejected and counted by the peer and by the daemon).
  const Tick& last = r.ticks.back();
  EXPECT_GE(last.peer_nonfinite, 15u) << "the NaN samples were not published or not rejected";
  EXPECT_GE(r.daemon_rejected, 15u);
  std::printf("NaN samples rejected: peer %llu, daemon %llu (by the time it damped)\n",
              static_cast<unsigned long long>(last.peer_nonfinite),
              static_cast<unsigned long long>(r.daemon_rejected));
}

TEST(SimFaultDds, FrozenBaseStateStreamHasAGapOfItsDuration) {
  // Go2 (floating base) publishing only rt/ciid/base_state; frozen for 0.5 s of sim time from 2.5 s
  // (after discovery, which can take a few hundred ms here).
  const auto scenes = ciid::test::config_path("scenes");
  YAML::Node s = YAML::LoadFile((scenes / "go2_drop.yaml").string());
  s["robot"]["urdf"] = (scenes / s["robot"]["urdf"].as<std::string>()).lexically_normal().string();
  s["interfaces"]["dds"]["domain"] = test_domain();
  s["interfaces"]["dds"]["namespace"] = test_ns();
  s["interfaces"]["dds"]["joints"] = false;
  s["faults"] = YAML::Load("[{type: freeze_base_state, at: 2.5, duration: 0.5}]");
  const auto scene =
      std::filesystem::temp_directory_path() / ("ciid_simfault_base_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(scene) << s;

  tr::ParticipantOptions po;
  po.domain = test_domain();
  po.ns = test_ns();
  po.name = "fault_dds_test_base";
  tr::Participant peer(po);
  tr::Subscriber<msg::BaseStateStamped> base(peer);
  std::atomic<bool> stop{false};
  ciid::sim::RealtimeOptions o;
  o.config = scene.string();
  ciid::sim::RealtimeReport rep;
  std::thread sim([&] { rep = ciid::sim::run_realtime(o, stop); });
  ASSERT_TRUE(base.wait_for_accepted(10, 20s)) << "no base state from the simulator";
  // Sample the accepted count every ms (up to 8 s, until 0.3 s after the gap); the longest stretch
  // without a new sample.
  std::uint64_t last = base.counters().accepted;
  auto last_t = std::chrono::steady_clock::now();
  double longest = 0.0;
  const auto end = last_t + 8000ms;
  auto gap_end = end;
  while (std::chrono::steady_clock::now() < std::min(end, gap_end + 300ms)) {
    std::this_thread::sleep_for(1ms);
    const std::uint64_t a = base.counters().accepted;
    const auto now = std::chrono::steady_clock::now();
    if (a != last) {
      const double gap = std::chrono::duration<double>(now - last_t).count();
      longest = std::max(longest, gap);
      if (gap > 0.45) gap_end = now;
      last = a;
      last_t = now;
    }
  }
  stop = true;
  sim.join();
  std::filesystem::remove(scene);
  std::printf("longest base-state gap %.3f s (freeze 0.5 s of sim time), %llu steps, %llu overruns\n",
              longest, static_cast<unsigned long long>(rep.steps),
              static_cast<unsigned long long>(rep.overruns));
  // 0.5 s of sim time; the sim can lag the wall clock on a loaded machine (skipped slots), which
  // only stretches the gap.
  EXPECT_GT(longest, 0.45);
  EXPECT_LT(longest, 1.5);
  EXPECT_EQ(rep.steps_failed, 0u);
}

}  // namespace
