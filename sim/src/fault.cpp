#include "ciid/sim/fault.hpp"

#include <cmath>

#include "ciid/common/config_error.hpp"

namespace ciid::sim {

namespace {

struct TypeName {
  FaultType type;
  const char* name;
};
constexpr TypeName kTypes[] = {
    {FaultType::kMotorSilent, "motor_silent"},
    {FaultType::kDropFrames, "drop_frames"},
    {FaultType::kCorruptFrames, "corrupt_frames"},
    {FaultType::kBusOff, "bus_off"},
    {FaultType::kErrorPassive, "error_passive"},
    {FaultType::kPush, "push"},
    {FaultType::kFreezeBaseState, "freeze_base_state"},
    {FaultType::kFreezeState, "freeze_state"},
    {FaultType::kNonFinite, "non_finite"},
};

double number(const YAML::Node& n, const std::string& file, const std::string& key) {
  try {
    const double d = n.as<double>();
    if (std::isnan(d)) throw ConfigError(file, key, "must be a number");
    return d;
  } catch (const YAML::Exception&) {
    throw ConfigError(file, key, "expected a number");
  }
}

Eigen::Vector3d vec3(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n.IsSequence() || n.size() != 3) throw ConfigError(file, key, "expected a list of 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    v(i) = number(n[static_cast<std::size_t>(i)], file, key);
    if (!std::isfinite(v(i))) throw ConfigError(file, key, "must be finite");
  }
  return v;
}

bool needs_target(FaultType t) { return t != FaultType::kFreezeBaseState && t != FaultType::kFreezeState; }

}  // namespace

const char* to_string(FaultType t) noexcept {
  for (const TypeName& tn : kTypes)
    if (tn.type == t) return tn.name;
  return "unknown";
}

int joint_index(const dynamics::Model& model, const std::string& name) {
  for (std::size_t k = 0; k < model.joint_names.size(); ++k)
    if (model.joint_names[k] == name) return static_cast<int>(k);
  return -1;
}

std::vector<FaultSpec> parse_faults(const YAML::Node& root, const dynamics::Model& model,
                                    const std::string& file) {
  std::vector<FaultSpec> out;
  if (!root.IsMap() || !root["faults"]) return out;
  const YAML::Node list = root["faults"];
  if (list.IsNull()) return out;
  if (!list.IsSequence()) throw ConfigError(file, "faults", "expected a list of faults");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node e = list[i];
    FaultSpec f;
    f.key = "faults[" + std::to_string(i) + "]";
    const std::string k = f.key + ".";
    if (!e.IsMap()) throw ConfigError(file, f.key, "expected a map {type, target, at, duration, ...}");
    for (auto it = e.begin(); it != e.end(); ++it) {
      static const char* const kKeys[] = {"type",   "target",     "at",    "duration", "rate",
                                          "frames", "corruption", "force", "torque",   "seed"};
      const std::string key = it->first.as<std::string>();
      bool known = false;
      for (const char* kk : kKeys) known = known || key == kk;
      if (!known) throw ConfigError(file, k + key, "unknown key");
    }
    if (!e["type"]) throw ConfigError(file, k + "type", "missing");
    const std::string type = e["type"].as<std::string>();
    bool found = false;
    for (const TypeName& tn : kTypes)
      if (type == tn.name) {
        f.type = tn.type;
        found = true;
      }
    if (!found)
      throw ConfigError(file, k + "type",
                        "unknown fault '" + type +
                            "' (motor_silent, drop_frames, corrupt_frames, bus_off, error_passive, push, "
                            "freeze_base_state, freeze_state, non_finite)");
    if (e["target"]) f.target = e["target"].as<std::string>();
    if (needs_target(f.type) && f.target.empty()) throw ConfigError(file, k + "target", "missing");
    if (!needs_target(f.type) && !f.target.empty())
      throw ConfigError(file, k + "target", std::string(to_string(f.type)) + " takes no target");
    if (e["at"]) f.at = number(e["at"], file, k + "at");
    if (!(f.at >= 0.0) || !std::isfinite(f.at)) throw ConfigError(file, k + "at", "must be a time >= 0 s");
    if (e["duration"]) f.duration = number(e["duration"], file, k + "duration");
    if (!(f.duration > 0.0))
      throw ConfigError(file, k + "duration", "must be > 0 s (omit it for 'until the end')");
    if (e["rate"]) {
      if (f.type != FaultType::kDropFrames && f.type != FaultType::kCorruptFrames)
        throw ConfigError(file, k + "rate", "only drop_frames and corrupt_frames take a rate");
      f.rate = number(e["rate"], file, k + "rate");
      if (!(f.rate >= 0.0 && f.rate <= 1.0)) throw ConfigError(file, k + "rate", "must be in [0, 1]");
    }
    if (e["frames"]) {
      const std::string s = e["frames"].as<std::string>();
      if (f.type != FaultType::kDropFrames)
        throw ConfigError(file, k + "frames", "only drop_frames takes frames");
      if (s == "commands")
        f.frames = FrameKind::kCommands;
      else if (s == "replies")
        f.frames = FrameKind::kReplies;
      else
        throw ConfigError(file, k + "frames", "expected commands or replies, got " + s);
    }
    if (e["corruption"]) {
      const std::string s = e["corruption"].as<std::string>();
      if (f.type != FaultType::kCorruptFrames)
        throw ConfigError(file, k + "corruption", "only corrupt_frames takes corruption");
      if (s == "bad_length")
        f.corruption = Corruption::kBadLength;
      else if (s == "bad_data")
        f.corruption = Corruption::kBadData;
      else
        throw ConfigError(file, k + "corruption", "expected bad_length or bad_data, got " + s);
    }
    if (e["force"] || e["torque"]) {
      if (f.type != FaultType::kPush)
        throw ConfigError(file, k + "force", "only push takes force and torque");
      if (e["force"]) f.force = vec3(e["force"], file, k + "force");
      if (e["torque"]) f.torque = vec3(e["torque"], file, k + "torque");
    }
    if (f.type == FaultType::kPush && !std::isfinite(f.duration))
      throw ConfigError(file, k + "duration", "a push needs a finite duration");
    f.seed = e["seed"] ? e["seed"].as<std::uint64_t>() : 0x5EED0000ull + i;
    // Targets the model can check now; bus names are checked by the CAN face.
    if (f.type == FaultType::kPush && dynamics::find_frame(model, f.target) < 0)
      throw ConfigError(file, k + "target", "no link named " + f.target);
    f.joint = f.target.empty() ? -1 : joint_index(model, f.target);
    if (f.type == FaultType::kNonFinite && f.joint < 0)
      throw ConfigError(file, k + "target", "no 1-DoF joint named " + f.target);
    out.push_back(std::move(f));
  }
  return out;
}

void check_fault_interfaces(const std::vector<FaultSpec>& faults, bool can, bool dds_joints, bool dds_base,
                            const std::string& file) {
  for (const FaultSpec& f : faults) {
    const std::string what = std::string(to_string(f.type));
    switch (f.type) {
      case FaultType::kMotorSilent:
      case FaultType::kDropFrames:
      case FaultType::kCorruptFrames:
      case FaultType::kBusOff:
      case FaultType::kErrorPassive:
        if (!can)
          throw ConfigError(file, f.key + ".type", what + " needs the CAN interface (interfaces.can)");
        break;
      case FaultType::kFreezeState:
      case FaultType::kNonFinite:
        if (!dds_joints)
          throw ConfigError(file, f.key + ".type",
                            what + " needs the DDS joint state (interfaces.dds.joints)");
        break;
      case FaultType::kFreezeBaseState:
        if (!dds_base)
          throw ConfigError(file, f.key + ".type",
                            what + " needs the DDS base state (floating base, interfaces.dds.base_state)");
        break;
      case FaultType::kPush:
        break;
    }
  }
}

StreamFaults stream_faults(const std::vector<FaultSpec>& faults, double t) noexcept {
  StreamFaults s;
  for (const FaultSpec& f : faults) {
    if (!f.active(t)) continue;
    switch (f.type) {
      case FaultType::kFreezeState:
        s.freeze_state = true;
        break;
      case FaultType::kFreezeBaseState:
        s.freeze_base_state = true;
        break;
      case FaultType::kNonFinite:
        s.nan_joint = f.joint;
        break;
      default:
        break;
    }
  }
  return s;
}

}  // namespace ciid::sim
