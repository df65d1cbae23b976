// ciid-sim in real time facing a DDS peer (this test), the way ciidd's io.mode dds sees it
// (daemon/src/dds/dds_io.cpp): RobotState out at ~1 kHz, MotorCommand in, applied like a motor
// driver (PD + feed-forward, zero torque once commands stop). Own domain id and namespace so
// parallel tests do not hear each other. Timing bounds are wide on purpose: the machine is loaded.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"
#include "realtime.hpp"
#include "test_paths.hpp"

extern char** environ;

namespace {

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;
using namespace std::chrono_literals;

constexpr int kJoints = 7;
// The simulator's frontend and the peer are two participants in this process: intraprocess delivery
// off before either exists (transport::set_intraprocess_delivery: with it on, Fast DDS 2.9 can
// deadlock two participants' event threads, and the next endpoint deletion then hangs).
const bool kIntraprocessOff = (tr::set_intraprocess_delivery(false), true);
// The scene's ready pose (configs/scenes/panda_rest.yaml).
const double kQ0[kJoints] = {0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785};

std::uint32_t test_domain() { return 150u + static_cast<std::uint32_t>(getpid() % 80); }
std::string test_ns() { return "simio" + std::to_string(getpid()); }

// panda_rest.yaml with absolute paths, the scene's own PD hold off (the commands are the drivers'
// only input), an interfaces section on this test's domain, and the floor instead of the sanding
// table: the test's falls are free falls. (With the table the pad lands on it 0.14 s into a fall,
// the arm folds over it past joint 6's end stop, which the sim does not model, and the PD re-hold
// then wedges the pad against the table: tests/sim/physics_test.cpp, PandaFallenOntoTheTable....)
std::filesystem::path write_scene(const std::string& tag, double command_timeout = 0.1) {
  const auto scenes = ciid::test::config_path("scenes");
  YAML::Node s = YAML::LoadFile((scenes / "panda_rest.yaml").string());
  s["robot"]["urdf"] = (scenes / s["robot"]["urdf"].as<std::string>()).lexically_normal().string();
  s["environment_file"] = ciid::test::config_path("environments/flat_ground.yaml").string();
  s["control"]["mode"] = "zero";
  s["interfaces"]["dds"]["domain"] = test_domain();
  s["interfaces"]["dds"]["namespace"] = test_ns();
  s["interfaces"]["dds"]["command_timeout"] = command_timeout;
  const auto path = std::filesystem::temp_directory_path() /
                    ("ciid_simio_" + tag + "_" + std::to_string(getpid()) + ".yaml");
  std::ofstream(path) << s;
  return path;
}

tr::ParticipantOptions peer_options() {
  tr::ParticipantOptions p;
  p.domain = test_domain();
  p.ns = test_ns();
  p.name = "frontend_dds_test";
  return p;
}

tr::SubscriberOptions<msg::RobotState> state_options() {
  tr::SubscriberOptions<msg::RobotState> o;
  o.limits.joints = kJoints;
  return o;
}

msg::MotorCommand hold_command(double kp, double kd) {
  msg::MotorCommand c{};
  c.n(kJoints);
  for (int k = 0; k < kJoints; ++k) {
    c.q_des()[static_cast<std::size_t>(k)] = kQ0[k];
    c.kp()[static_cast<std::size_t>(k)] = kp;
    c.kd()[static_cast<std::size_t>(k)] = kd;
  }
  return c;
}

double max_deviation(const msg::RobotState& s) {
  double d = 0.0;
  for (int k = 0; k < kJoints; ++k)
    d = std::max(d, std::abs(s.joints().position()[static_cast<std::size_t>(k)] - kQ0[k]));
  return d;
}
double max_effort(const msg::RobotState& s) {
  double e = 0.0;
  for (int k = 0; k < kJoints; ++k)
    e = std::max(e, std::abs(s.joints().effort()[static_cast<std::size_t>(k)]));
  return e;
}

// Publishes `mode` commands at ~1 kHz from its own thread: 0 none, 1 PD hold, 2 all zero.
class Commander {
 public:
  explicit Commander(tr::Participant& p) : pub_(p), th_([this] { run(); }) {}
  ~Commander() {
    quit_ = true;
    th_.join();
  }
  void set(int mode) { mode_ = mode; }
  tr::Publisher<msg::MotorCommand>& publisher() { return pub_; }

 private:
  void run() {
    const msg::MotorCommand hold = hold_command(600.0, 20.0);
    const msg::MotorCommand zero = hold_command(0.0, 0.0);
    std::uint64_t seq = 0;
    while (!quit_) {
      const int m = mode_;
      if (m != 0) {
        msg::MotorCommand c = m == 1 ? hold : zero;
        c.header().seq(++seq);
        c.header().stamp_ns(tr::monotonic_ns());
        pub_.write(c);
      }
      std::this_thread::sleep_for(1ms);
    }
  }
  tr::Publisher<msg::MotorCommand> pub_;
  std::atomic<int> mode_{0};
  std::atomic<bool> quit_{false};
  std::thread th_;
};

// Latest state after letting `d` pass.
msg::RobotState state_after(tr::Subscriber<msg::RobotState>& sub, std::chrono::milliseconds d) {
  std::this_thread::sleep_for(d);
  msg::RobotState s{};
  EXPECT_TRUE(sub.read_latest(s)) << "no fresh state in " << d.count() << " ms";
  return s;
}

void loop_enter() { ciid::test::start_counting_allocations(); }
std::size_t g_allocations = 0;
void loop_exit() { g_allocations = ciid::test::stop_counting_allocations(); }

TEST(FrontendDds, PdCommandHoldsZeroCommandFallsTimeoutZeroesTorqueWithoutAllocating) {
  const auto scene = write_scene("hold");
  tr::Participant peer(peer_options());
  tr::Subscriber<msg::RobotState> state(peer, state_options());
  Commander cmd(peer);
  cmd.set(1);  // hold from the start: the arm may sag during discovery, PD brings it back

  std::atomic<bool> stop{false};
  ciid::sim::RealtimeReport rep;
  ciid::sim::RealtimeOptions o;
  o.config = scene.string();
  o.on_loop_enter = loop_enter;
  o.on_loop_exit = loop_exit;
  std::thread sim([&] { rep = ciid::sim::run_realtime(o, stop); });

  ASSERT_TRUE(state.wait_for_accepted(10, 15s)) << "no state from the simulator";
  ASSERT_TRUE(cmd.publisher().wait_for_matched(1, 10s));

  // PD hold (kp 600, kd 20): sags by g(q)/kp only, i.e. a few hundredths of a radian.
  const msg::RobotState held = state_after(state, 1500ms);
  EXPECT_EQ(held.joints().n(), static_cast<std::uint32_t>(kJoints));
  EXPECT_EQ(held.has_base(), 0u);
  EXPECT_LT(max_deviation(held), 0.08);
  EXPECT_GT(max_effort(held), 5.0) << "holding against gravity needs torque";

  // All-zero command: zero torque applied, the arm falls.
  cmd.set(2);
  const msg::RobotState fallen = state_after(state, 700ms);
  EXPECT_EQ(max_effort(fallen), 0.0);
  EXPECT_GT(max_deviation(fallen), 0.2);

  // Hold again, then stop commanding: after the 0.1 s timeout the driver applies zero torque.
  cmd.set(1);
  const msg::RobotState back = state_after(state, 1500ms);
  EXPECT_LT(max_deviation(back), 0.08);
  cmd.set(0);
  const msg::RobotState timed_out = state_after(state, 400ms);
  EXPECT_EQ(max_effort(timed_out), 0.0);
  const msg::RobotState fallen2 = state_after(state, 600ms);
  EXPECT_GT(max_deviation(fallen2), 0.2);

  stop = true;
  sim.join();
  EXPECT_GT(rep.steps, 3000u);
  EXPECT_GT(rep.commands_applied, 2000u);
  EXPECT_GT(rep.command_timeouts, 200u);
  EXPECT_EQ(rep.steps_failed, 0u);
  EXPECT_EQ(g_allocations, 0u) << "the real-time loop allocated";
  std::filesystem::remove(scene);
}

TEST(FrontendDds, BadInterfacesKeyNamesFileAndKey) {
  const auto scene = write_scene("bad");
  std::atomic<bool> stop{true};
  ciid::sim::RealtimeOptions o;
  o.config = scene.string();
  o.overrides = {"interfaces.dds.command_timeout=-1"};
  try {
    ciid::sim::run_realtime(o, stop);
    ADD_FAILURE() << "a negative command timeout was accepted";
  } catch (const ciid::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("interfaces.dds.command_timeout"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(scene.filename().string()), std::string::npos) << e.what();
  }
  std::filesystem::remove(scene);
}

// The executable: state at ~1 kHz to another process, clean exit 0 on SIGTERM.
TEST(FrontendDds, ProcessStreamsStateAtAboutOneKilohertzAndExitsOnSigterm) {
  const auto scene = write_scene("proc");
  tr::Participant peer(peer_options());
  tr::Subscriber<msg::RobotState> state(peer, state_options());

  std::vector<std::string> args = {CIID_SIM_EXE, "--config", scene.string()};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, CIID_SIM_EXE, nullptr, nullptr, argv.data(), environ), 0);

  const bool got = state.wait_for_accepted(10, 20s);
  double rate = 0.0;
  if (got) {
    const auto a0 = state.counters().accepted;
    const auto t0 = std::chrono::steady_clock::now();
    std::this_thread::sleep_for(1s);
    const auto a1 = state.counters().accepted;
    rate = static_cast<double>(a1 - a0) /
           std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  kill(pid, SIGTERM);
  int status = -1;
  pid_t w = 0;
  for (int i = 0; i < 100 && w == 0; ++i) {
    w = waitpid(pid, &status, WNOHANG);
    if (w == 0) std::this_thread::sleep_for(100ms);
  }
  if (w == 0) {
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    ADD_FAILURE() << "ciid-sim did not exit within 10 s of SIGTERM";
  }
  ASSERT_TRUE(got) << "no state from the ciid-sim process";
  // 1 kHz nominal; wide bounds for a loaded machine (listener threads late, steps skipped).
  EXPECT_GT(rate, 500.0);
  EXPECT_LT(rate, 1300.0);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
  std::filesystem::remove(scene);
}

}  // namespace
