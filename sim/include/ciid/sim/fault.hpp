#pragma once
// Fault injection in ciid-sim: a schedule of faults read from the scene's `faults:` list (or given
// with --set faults=[...]). Each fault is "at sim time t, fault X on target Y, for duration d"
// (docs/scenes.md, "Fault injection"). Times are simulated time (Simulator::time()), so a lockstep
// run injects at the same step every time; in real time sim time follows the wall clock (minus the
// slots skipped on overruns).
//
// Parsing is configure time (allocates, throws ciid::ConfigError naming the file and the key).
// The queries (active(), stream_faults()) are real-time safe.
#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "ciid/dynamics/model.hpp"

namespace ciid::sim {

enum class FaultType : std::uint8_t {
  kMotorSilent,      // CAN: the emulated driver neither answers nor takes commands (it times out)
  kDropFrames,       // CAN: a fraction `rate` of the target's command or reply frames is lost
  kCorruptFrames,    // CAN: a fraction `rate` of the target's replies is malformed (bad length/data)
  kBusOff,           // CAN: the bus goes bus-off (drivers cut off; an error frame tells the host)
  kErrorPassive,     // CAN: the host controller reports error-passive (error frame), frames still flow
  kPush,             // physics: an external wrench on a frame (world axes) for the duration
  kFreezeBaseState,  // DDS: rt/ciid/base_state stops (no samples) for the duration
  kFreezeState,      // DDS: rt/ciid/state stops (no samples) for the duration
  kNonFinite,        // DDS: rt/ciid/state carries NaN as the target joint's position
};
const char* to_string(FaultType t) noexcept;

enum class FrameKind : std::uint8_t { kCommands, kReplies };    // which frames kDropFrames loses
enum class Corruption : std::uint8_t { kBadLength, kBadData };  // what kCorruptFrames does

struct FaultSpec {
  FaultType type = FaultType::kMotorSilent;
  std::string target;  // joint, bus interface or "all" (CAN); frame/link (push); joint (non_finite)
  double at = 0.0;     // s of sim time
  double duration = std::numeric_limits<double>::infinity();  // s; absent: until the end
  double rate = 1.0;                                          // drop / corrupt fraction in [0, 1]
  FrameKind frames = FrameKind::kReplies;
  Corruption corruption = Corruption::kBadLength;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   // push, N
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();  // push, N m
  std::uint64_t seed = 0;  // drop/corrupt draws (deterministic); default: from the entry index
  std::string key;         // "faults[i]" for messages
  int joint = -1;          // the target as an actuated-joint index (model order), -1: not a joint

  // Real-time safe. Active during [at, at + duration).
  bool active(double t) const noexcept { return t >= at && t - at < duration; }
};

// What the DDS face does differently this step.
struct StreamFaults {
  bool freeze_state = false;
  bool freeze_base_state = false;
  int nan_joint = -1;  // joint index (model order) whose published position is NaN, -1: none
};

// Parses root["faults"] (absent: none). Joint and frame targets are checked against the model;
// bus targets are checked by the CAN face when it is built (it knows the layout).
std::vector<FaultSpec> parse_faults(const YAML::Node& root, const dynamics::Model& model,
                                    const std::string& file);

// Configure time: refuses faults the emulated interfaces cannot carry (a CAN fault without CAN,
// freeze_state / non_finite without the DDS joint stream, freeze_base_state without the base stream,
// a push on a robot without that link is already refused by parse_faults).
void check_fault_interfaces(const std::vector<FaultSpec>& faults, bool can, bool dds_joints, bool dds_base,
                            const std::string& file);

// Real-time safe: the DDS stream faults active at sim time t.
StreamFaults stream_faults(const std::vector<FaultSpec>& faults, double t) noexcept;

// Index of a 1-DoF joint among the model's actuated joints (0 .. nv - joint_v_offset - 1), or -1.
int joint_index(const dynamics::Model& model, const std::string& name);

// splitmix64: a tiny, well-mixed, allocation-free generator for the per-frame draws.
struct FaultRng {
  std::uint64_t state = 0;
  std::uint64_t next() noexcept {
    std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // True with probability p (p >= 1: always, p <= 0: never).
  bool bernoulli(double p) noexcept {
    if (p >= 1.0) return true;
    if (p <= 0.0) return false;
    return static_cast<double>(next() >> 11) * 0x1.0p-53 < p;
  }
};

}  // namespace ciid::sim
