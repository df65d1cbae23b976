#include "ciid/daemon/config.hpp"

#include <gtest/gtest.h>

#include <fstream>

#include "ciid/common/config_error.hpp"
#if CIID_DAEMON_HAVE_CAN
#include "ciid/daemon/can_io.hpp"
#endif
#include "ciid/daemon/qpcc_controller.hpp"
#include "test_paths.hpp"

using namespace ciid::daemon;
using ciid::ConfigError;

namespace {
const char* kMinimal = R"(
io: {mode: loopback}
motors:
  - {joint: a, gear_ratio: 2.0, ranges: {p: [-12.5, 12.5], v: 40, kp: 500, kd: 5, t: 18}}
  - {joint: b, limits: {q: [-1, 1], tau: 5}}
)";

YAML::Node tree(const std::string& text) { return YAML::Load(text); }

// Parses and expects a ConfigError naming `file`, `key` and containing `reason`.
void expect_error(const YAML::Node& root, const std::string& key, const std::string& reason,
                  const std::vector<std::string>& overridden = {}) {
  try {
    parse_config(root, "robot.yaml", overridden);
    ADD_FAILURE() << "no error for " << key;
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(e.file().find("robot.yaml"), std::string::npos) << e.what();
    EXPECT_NE(e.reason().find(reason), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(DaemonConfig, MinimalLoopbackWithDefaultsAndGearScaling) {
  const DaemonConfig c = parse_config(tree(kMinimal), "robot.yaml");
  EXPECT_EQ(c.io, IoMode::kLoopback);
  EXPECT_EQ(c.loop.period_ns, 1'000'000);
  ASSERT_EQ(c.motors.size(), 2u);
  // Gear 2: joint torque 2·18, joint speed 40/2, joint range ±12.5/2, gains ×4.
  const MotorConfig& a = c.motors[0];
  EXPECT_DOUBLE_EQ(a.command.tau_max, 36.0);
  EXPECT_DOUBLE_EQ(a.joint_limit.dq_max, 20.0);
  EXPECT_DOUBLE_EQ(a.joint_limit.q_min, -6.25);
  EXPECT_DOUBLE_EQ(a.joint_limit.q_max, 6.25);
  EXPECT_DOUBLE_EQ(a.command.kp_max, 2000.0);
  EXPECT_DOUBLE_EQ(a.command.kd_max, 20.0);
  const MotorConfig& b = c.motors[1];
  EXPECT_DOUBLE_EQ(b.command.tau_max, 5.0);
  EXPECT_DOUBLE_EQ(b.joint_limit.q_max, 1.0);
  // 2 s of damping at 1 kHz.
  EXPECT_EQ(c.safety.state_machine.damping_ticks, 2000u);
  EXPECT_EQ(c.safety.state_machine.policy.of(FaultKind::kTargetLost), Reaction::kHold);
  // The daemon's DDS endpoints leave data-sharing off unless asked (DdsConfig::data_sharing).
  EXPECT_FALSE(c.dds.data_sharing);
  YAML::Node on = tree(kMinimal);
  apply_override(on, "dds.data_sharing=true");
  EXPECT_TRUE(parse_config(on, "robot.yaml").dds.data_sharing);
}

TEST(DaemonConfig, OverridesSetAnyKeyIncludingListEntriesAndNewKeys) {
  YAML::Node root = tree(kMinimal);
  apply_override(root, "loop.rate_hz=500");
  apply_override(root, "motors.1.limits.tau=2.5");
  apply_override(root, "safety.reactions.target_lost=damp");
  apply_override(root, "loop.cpu=1");
  const DaemonConfig c = parse_config(root, "robot.yaml");
  EXPECT_EQ(c.loop.period_ns, 2'000'000);
  EXPECT_DOUBLE_EQ(c.motors[1].command.tau_max, 2.5);
  EXPECT_EQ(c.safety.state_machine.policy.of(FaultKind::kTargetLost), Reaction::kDamp);
  EXPECT_EQ(c.loop.cpu, 1);
  // damping_ticks follows the overridden rate.
  EXPECT_EQ(c.safety.state_machine.damping_ticks, 1000u);
}

TEST(DaemonConfig, MalformedOverridesNameTheKey) {
  YAML::Node root = tree(kMinimal);
  EXPECT_THROW(apply_override(root, "no_equals_sign"), ConfigError);
  try {
    apply_override(root, "motors.7.joint=x");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "--set");
    EXPECT_EQ(e.key(), "motors.7.joint");
    EXPECT_NE(e.reason().find("out of range"), std::string::npos);
  }
  try {
    apply_override(root, "io.mode.deeper=1");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "io.mode.deeper");
  }
}

TEST(DaemonConfig, OverriddenBadValueIsBlamedOnTheOverride) {
  YAML::Node root = tree(kMinimal);
  apply_override(root, "loop.priority=120");
  try {
    parse_config(root, "robot.yaml", {"loop.priority"});
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "loop.priority");
    EXPECT_NE(e.file().find("--set loop.priority"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, EveryErrorNamesFileKeyAndReason) {
  const std::string base = kMinimal;
  auto with = [&](const std::string& key_value) {
    YAML::Node r = tree(base);
    apply_override(r, key_value);
    return r;
  };
  expect_error(with("io.mode=serial"), "io.mode", "expected dds, can or loopback");
  expect_error(with("loop.rate_hz=-5"), "loop.rate_hz", "must be > 0");
  expect_error(with("loop.rate_hz=fast"), "loop.rate_hz", "expected a number");
  expect_error(with("loop.priority=100"), "loop.priority", "0 (off) .. 99");
  expect_error(with("loop.cpu=-2"), "loop.cpu", "CPU index");
  expect_error(with("loop.require_realtime=maybe"), "loop.require_realtime", "expected a boolean");
  expect_error(with("loop.prority=80"), "loop.prority", "unknown key");
  expect_error(with("motors.0.gear_ratio=0"), "motors.0.gear_ratio", "must be > 0");
  expect_error(with("motors.0.direction=2"), "motors.0.direction", "1 or -1");
  expect_error(with("motors.1.joint=a"), "motors.1.joint", "listed twice");
  expect_error(with("motors.1.limits.q=[1, -1]"), "motors.1.limits.q", "min must be < max");
  expect_error(with("motors.1.limits.q=[-20, 1]"), "motors.1.limits.q", "position range");
  expect_error(with("motors.1.limits.tau=100"), "motors.1.limits.tau", "torque range");
  expect_error(with("motors.1.damping_kd=9"), "motors.1.damping_kd", "kd limit");
  expect_error(with("motors.0.ranges.t=.nan"), "motors.0.ranges.t", "finite");
  expect_error(with("motors.0.reply_bytes=7"), "motors.0.reply_bytes", "6 (Katz firmware) or 8 (CubeMars)");
  expect_error(with("safety.motor_silent_ticks=0"), "safety.motor_silent_ticks", ">= 1");
  expect_error(with("safety.solver_failure_ticks=-1"), "safety.solver_failure_ticks", "out of range");
  expect_error(with("safety.target_timeout_ms=-1"), "safety.target_timeout_ms", "must be >= 0");
  expect_error(with("safety.reactions.gremlins=fault"), "safety.reactions.gremlins", "unknown fault");
  expect_error(with("safety.reactions.bus_off=panic"), "safety.reactions.bus_off",
               "ignore, hold, damp, fault");
  expect_error(with("shutdown.timeout_s=0.5"), "shutdown.timeout_s", "damping");
  expect_error(with("dds.domain=300"), "dds.domain", "0..232");
  expect_error(with("dds.data_sharing=sometimes"), "dds.data_sharing", "expected a boolean");
  expect_error(with("io.mode=dds"), "robot.model", "required key is missing");
  expect_error(with("robot.model=/nonexistent/robot.urdf"), "robot.model", "file not found");
  expect_error(tree("io: {mode: loopback}\n"), "motors", "non-empty list");
  expect_error(tree("- 1\n- 2\n"), "", "YAML mapping");
}

// 0 turns the target-lost fault off; the default is 200 ms; the shipped qpcc configs choose 0
// explicitly (their targets are latched, not streamed).
TEST(DaemonConfig, TargetTimeoutZeroIsOffAndTheShippedQpccConfigsChooseIt) {
  EXPECT_EQ(parse_config(tree(kMinimal), "robot.yaml").safety.thresholds.target_timeout_ns, 200'000'000);
  YAML::Node r = tree(kMinimal);
  apply_override(r, "safety.target_timeout_ms=0");
  const DaemonConfig off = parse_config(r, "robot.yaml");
  EXPECT_EQ(off.safety.thresholds.target_timeout_ns, 0);
  EXPECT_NE(summarize(off).find("target timeout off"), std::string::npos) << summarize(off);
  for (const char* name :
       {"daemon/go2_qpcc.yaml", "daemon/go2_qpcc_lockstep.yaml", "daemon/go2_qpcc_lockstep_vcan.yaml"}) {
    const YAML::Node root = YAML::LoadFile(ciid::test::config_path(name).string());
    ASSERT_TRUE(root["safety"]["target_timeout_ms"].IsDefined()) << name << ": the choice is explicit";
    EXPECT_EQ(root["safety"]["target_timeout_ms"].as<double>(), 0.0) << name;
  }
}

TEST(DaemonConfig, CanModeNeedsBusAndUniqueIds) {
  YAML::Node r = tree(kMinimal);
  apply_override(r, "io.mode=can");
  apply_override(
      r, "robot.model=" + (ciid::test::source_dir() / "CMakeLists.txt").string());  // any existing file
  expect_error(r, "motors.0.bus", "required key is missing");
  apply_override(r, "motors.0.bus=can0");
  apply_override(r, "motors.0.can_id=1");
  apply_override(r, "motors.1.bus=can0");
  apply_override(r, "motors.1.can_id=1");
  expect_error(r, "motors.1.can_id", "used twice on bus can0");
  apply_override(r, "motors.1.can_id=0x800");
  expect_error(r, "motors.1.can_id", "0x7FF");
  apply_override(r, "motors.1.can_id=2");
  EXPECT_NO_THROW(parse_config(r, "robot.yaml"));
#if CIID_DAEMON_HAVE_CAN
  // ciid::hw's own silent-motor latch (zero torque to every motor) waits out the daemon's whole
  // motor_silent reaction (detection, then damping), so the damping reaches the motors
  // (tests/daemon/can_io_vcan_test.cpp shows it on vcan).
  apply_override(r, "safety.motor_silent_ticks=10");
  apply_override(r, "safety.damping_time_s=2");
  const DaemonConfig c = parse_config(r, "robot.yaml");
  const int after = hw_config(c).fault_after_misses;
  EXPECT_GT(after, 10 + 2000);
  EXPECT_EQ(after, hw_fault_after_misses(c));
#endif
}

TEST(DaemonConfig, ErrorsCarryTheLineNumber) {
  const std::string text =
      "io:\n  mode: loopback\nloop:\n  rate_hz: 1000\n  priority: 500\nmotors:\n  - {joint: a}\n";
  try {
    parse_config(tree(text), "robot.yaml");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "loop.priority");
    EXPECT_NE(e.reason().find("line 5"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, LoadFileReportsMissingFileAndSyntaxErrors) {
  try {
    load_config("/nonexistent/ciidd.yaml");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), "/nonexistent/ciidd.yaml");
    EXPECT_NE(e.reason().find("cannot open"), std::string::npos);
  }
  const auto path = std::filesystem::temp_directory_path() / "ciid_daemon_config_test_bad.yaml";
  std::ofstream(path) << "io: {mode: loopback\nmotors: [\n";
  try {
    load_config(path);
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), path.string());
    EXPECT_NE(e.reason().find("syntax"), std::string::npos) << e.what();
  }
  std::filesystem::remove(path);
}

TEST(DaemonConfig, ShippedConfigsAreValid) {
  const DaemonConfig lb = load_config(ciid::test::config_path("daemon/loopback.yaml"));
  EXPECT_EQ(lb.io, IoMode::kLoopback);
  EXPECT_EQ(lb.motors.size(), 3u);
  for (const char* name : {"daemon/go2.yaml"}) {
    const auto path = ciid::test::config_path(name);
    const YAML::Node root = YAML::LoadFile(path.string());
    const auto model = path.parent_path() / root["robot"]["model"].as<std::string>();
    if (!std::filesystem::exists(model)) {
      // The project's own model files land separately; the rest of the file is still checked.
      YAML::Node r = YAML::Clone(root);
      apply_override(r, "robot.model=" + (ciid::test::source_dir() / "CMakeLists.txt").string());
      const DaemonConfig c = parse_config(r, path);
      EXPECT_EQ(c.motors.size(), 12u);
      continue;
    }
    const DaemonConfig c = load_config(path);
    EXPECT_EQ(c.motors.size(), 12u);
  }
}

TEST(DaemonConfig, LockstepSectionAndTheShippedLockstepConfig) {
  const DaemonConfig d = load_config(ciid::test::config_path("daemon/go2_qpcc.yaml"));
  EXPECT_FALSE(d.lockstep.enabled);
  EXPECT_EQ(d.lockstep.activate_at_tick, -1);
  const DaemonConfig c = load_config(ciid::test::config_path("daemon/go2_qpcc_lockstep.yaml"));
  EXPECT_TRUE(c.lockstep.enabled);
  EXPECT_EQ(c.lockstep.activate_at_tick, 0);
  EXPECT_EQ(c.lockstep.trace_readers, 1u);
  EXPECT_EQ(c.lockstep.timeout_ns, 1'000'000'000);
  EXPECT_EQ(c.loop.priority, 0);
  const auto path = ciid::test::config_path("daemon/go2_qpcc.yaml");
  const DaemonConfig o = load_config(path, {"lockstep.enabled=true", "lockstep.timeout_ms=250"});
  EXPECT_EQ(o.lockstep.timeout_ns, 250'000'000);
  auto error_of = [&](const std::vector<std::string>& sets) -> std::string {
    try {
      load_config(path, sets);
    } catch (const ciid::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error_of({"lockstep.timeout_ms=0"}).find("lockstep.timeout_ms"), std::string::npos);
  EXPECT_NE(error_of({"lockstep.activate_at_tick=-2"}).find("lockstep.activate_at_tick"), std::string::npos);
  EXPECT_NE(error_of({"lockstep.wait=1"}).find("lockstep.wait: unknown key"), std::string::npos);
  const std::string lb = error_of({"io.mode=loopback", "lockstep.enabled=true"});
  EXPECT_NE(lb.find("lockstep needs a simulator"), std::string::npos) << lb;
}

// controller.solver overrides the controller file's QPCC settings with any qpcc::Settings key
// (the keys `ciid solve --settings` reads), through --set like any other key; what it does not
// name stays as the controller file has it. Bad names, types and values name the key.
TEST(DaemonConfig, ControllerSolverOverridesTheControllerFilesQpccSettings) {
  const auto path = ciid::test::config_path("daemon/go2_qpcc.yaml");
  const auto base = make_controller(load_config(path));
  auto* plain = dynamic_cast<QpccController*>(base.get());
  ASSERT_NE(plain, nullptr);
  const ciid::qpcc::Settings file_settings = plain->controller().settings().solver;
  EXPECT_FALSE(file_settings.polish_try_stick) << "the test needs the default off";

  const auto over = make_controller(load_config(
      path, {"controller.solver.polish_try_stick=true", "controller.solver.penalty_max=1e7",
             "controller.solver.bcl_alpha=0.2", "controller.solver.bcl_beta=0.8",
             "controller.solver.bcl_eta_init=5", "controller.solver.bcl_omega_init=0.5",
             "controller.solver.max_iter=77", "controller.solver.explore_warm=true",
             "controller.solver.polish_try_slide=true", "controller.solver.polish_slide_threshold=1e-5"}));
  const ciid::qpcc::Settings s = dynamic_cast<QpccController&>(*over).controller().settings().solver;
  EXPECT_TRUE(s.polish_try_stick);
  EXPECT_EQ(s.penalty_max, 1e7);
  EXPECT_EQ(s.bcl_alpha, 0.2);
  EXPECT_EQ(s.bcl_beta, 0.8);
  EXPECT_EQ(s.bcl_eta_init, 5.0);
  EXPECT_EQ(s.bcl_omega_init, 0.5);
  EXPECT_EQ(s.max_iter, 77);
  EXPECT_TRUE(s.explore_warm);
  EXPECT_TRUE(s.polish_try_slide);
  EXPECT_EQ(s.polish_slide_threshold, 1e-5);
  // Not named: the controller file's values.
  EXPECT_EQ(s.eps_abs, file_settings.eps_abs);
  EXPECT_EQ(s.polish, file_settings.polish);
  EXPECT_EQ(s.max_outer_iter, file_settings.max_outer_iter);
  EXPECT_EQ(s.mode_penalty_ratio, file_settings.mode_penalty_ratio);

  auto error_of = [&](const std::vector<std::string>& sets) -> std::string {
    try {
      make_controller(load_config(path, sets));
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(error_of({"controller.solver.polish_try_stik=true"}).find("controller.solver.polish_try_stik"),
            std::string::npos);
  EXPECT_NE(error_of({"controller.solver.polish_try_stick=maybe"}).find("expected true or false"),
            std::string::npos);
  EXPECT_NE(error_of({"controller.solver.polish_slide_threshold=-1"})
                .find("controller.solver.polish_slide_threshold"),
            std::string::npos);
  EXPECT_NE(error_of({"controller.solver.max_iter=1.5"}).find("controller.solver.max_iter"),
            std::string::npos);
  EXPECT_NE(error_of({"controller.solver.penalty_increase=1"}).find("controller.solver.penalty_increase"),
            std::string::npos);
  const std::string ex = error_of({"controller.solver.polish=false", "controller.solver.explore_cold=true"});
  EXPECT_NE(ex.find("controller.solver.explore_cold"), std::string::npos) << ex;
  EXPECT_NE(error_of({"controller.solver=3"}).find("controller.solver"), std::string::npos);
}
