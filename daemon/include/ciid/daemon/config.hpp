#pragma once
// The daemon's YAML configuration: what `ciidd --config FILE [--set key=value ...] [--check]`
// reads. Loading validates everything and throws ciid::ConfigError naming the file, the key
// (dotted path, e.g. `motors.3.can_id`) and the reason; nothing is read at tick time.
// The full schema is documented in docs/daemon.md.
#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "ciid/daemon/command_filter.hpp"
#include "ciid/daemon/fault_monitor.hpp"
#include "ciid/daemon/loop_runner.hpp"
#include "ciid/daemon/state_machine.hpp"

namespace ciid::daemon {

enum class IoMode : std::uint8_t {
  kDds,       // joint and base state and motor commands over DDS (a simulator without CAN)
  kCan,       // motors on SocketCAN, base state over DDS
  kLoopback,  // no robot: each motor "answers" its own command (daemon bring-up and tests)
};
std::string_view to_string(IoMode m) noexcept;

// Encoding ranges of the motor's protocol (motor side, before the gear).
struct MotorRanges {
  double p_min = -12.5, p_max = 12.5;  // rad
  double v_max = 65.0;                 // rad/s
  double kp_max = 500.0, kd_max = 5.0;
  double t_max = 18.0;  // N·m
};

struct MotorConfig {
  std::string joint;  // joint name in the model
  std::string bus;    // CAN interface (can mode)
  std::uint32_t can_id = 0;
  std::string protocol = "mit";
  int direction = 1;        // +1 or −1: motor axis relative to the joint axis
  double offset = 0.0;      // joint position at motor zero, rad
  double gear_ratio = 1.0;  // motor turns per joint turn
  MotorRanges ranges{};
  int reply_bytes = 6;       // MIT reply length: 6 (Katz firmware), 8 (CubeMars: + temperature, error)
  JointLimit joint_limit{};  // joint side, checked by the fault monitor
  CommandLimits command{};   // joint side, enforced by the command filter
};

struct DdsConfig {
  int domain = 0;
  std::filesystem::path profile;  // Fast DDS XML profile; empty: built-in SHM + 127.0.0.1 profile
  std::string ns;                 // topic namespace: rt/<ns>/ciid/... (empty: rt/ciid/...)
  // Fast DDS data-sharing on the daemon's endpoints (off: the SHM transport carries everything).
  // Off by default: a data-sharing reader runs a Fast DDS thread that terminates the process when
  // a peer died holding the shared notification mutex (docs/daemon.md), and no catch of ours can
  // reach it; the cost is about 20 µs per round trip.
  bool data_sharing = false;
};

struct CanIoConfig {
  double bitrate = 1'000'000.0;             // every bus (checked against the bus load)
  std::int64_t reply_timeout_ns = 600'000;  // replies are awaited until tick start + this
};

struct SafetyConfig {
  FaultThresholds thresholds{};
  StateMachineSettings state_machine{};
  double damping_time_s = 2.0;
  double hold_timeout_s = 0.0;
};

// Lockstep with a simulator (docs/daemon.md "Lockstep"): the loop waits for the state of tick k
// instead of a wall-clock deadline. io.mode dds (joints and base) or can (base over DDS).
struct LockstepConfig {
  bool enabled = false;
  std::int64_t timeout_ns = 1'000'000'000;  // bounded wait for the state of one tick
  double start_timeout_s = 30.0;            // wait for the simulator (and trace readers) at start
  std::uint32_t trace_readers = 0;          // tick 0 waits until this many trace readers matched
  std::int64_t activate_at_tick = -1;       // >= 0: activate locally at this tick (deterministic)
  // Tick k also waits (within timeout_ms) until rt/ciid/target_schedule has delivered a sample for
  // tick >= k: a scripted target source becomes a lockstep participant (docs/daemon.md). Start-up
  // waits for its writer; once it has sent and then stays silent for timeout_ms, ticks stop
  // waiting for it (its script ended) until it sends again.
  bool wait_for_targets = false;
};

// Task targets scheduled ahead (TaskTargets.apply_at_tick, docs/daemon.md "Scheduled targets").
struct TargetsConfig {
  std::size_t queue = 64;  // entries held until their tick; a full queue drops and counts
};

struct SystemdConfig {
  bool notify = true;            // sd_notify READY/STATUS/STOPPING when NOTIFY_SOCKET is set
  double status_period_s = 1.0;  // how often STATUS= and diagnostics are refreshed
};

struct DaemonConfig {
  std::filesystem::path file;   // the YAML file read (for messages)
  std::filesystem::path model;  // robot model (URDF), resolved against the file's folder
  IoMode io = IoMode::kDds;
  LoopSettings loop{};
  double rate_hz = 1000.0;
  DdsConfig dds{};
  CanIoConfig can{};
  std::vector<MotorConfig> motors;
  SafetyConfig safety{};
  YAML::Node controller;  // handed unchanged to the controller's own parser
  SystemdConfig systemd{};
  LockstepConfig lockstep{};
  TargetsConfig targets{};
  double shutdown_timeout_s = 5.0;  // SIGTERM: longest wait for damping to finish before exiting
};

// Applies one `key=value` override to a parsed YAML tree. The key is a dotted path (numbers index
// sequences); the value is parsed as YAML (`3`, `true`, `[1, 2]`, `{a: 1}`). Missing map keys are
// created, so optional keys can be set; schema checks happen in parse_config.
void apply_override(YAML::Node& root, const std::string& key_value);

// Validates a tree. `file` names the source in errors; keys set by `--set` are reported as such.
DaemonConfig parse_config(const YAML::Node& root, const std::filesystem::path& file,
                          const std::vector<std::string>& overridden_keys = {});

// Reads FILE, applies the overrides in order, validates. Throws ciid::ConfigError.
DaemonConfig load_config(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

// One line per setting, for `ciidd --check` and the start-up log.
std::string summarize(const DaemonConfig& c);

struct CoreSettings;  // ciid/daemon/core.hpp
// The tick's settings from a configuration (per-motor command and joint limits, fault thresholds,
// state machine, lockstep.activate_at_tick): what ciidd runs with, for tests that build the tick.
CoreSettings make_core_settings(const DaemonConfig& c);

}  // namespace ciid::daemon
