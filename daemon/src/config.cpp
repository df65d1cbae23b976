#include "ciid/daemon/config.hpp"

#include <sched.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"
#include "ciid/daemon/core.hpp"

namespace ciid::daemon {

std::string_view to_string(IoMode m) noexcept {
  switch (m) {
    case IoMode::kDds:
      return "dds";
    case IoMode::kCan:
      return "can";
    case IoMode::kLoopback:
      return "loopback";
  }
  return "unknown";
}

namespace {

std::string join_key(const std::string& parent, const std::string& child) {
  return parent.empty() ? child : parent + "." + child;
}

bool is_index(const std::string& s) {
  return !s.empty() && s.size() < 10 &&
         std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

// Reads typed values out of the tree and turns every problem into a ConfigError that names the
// file (or `--set` when the key was overridden), the dotted key, the reason and the line.
class Reader {
 public:
  Reader(std::string file, const std::vector<std::string>& overridden) : file_(std::move(file)) {
    for (const auto& k : overridden) overridden_.insert(k);
  }

  [[noreturn]] void fail(const std::string& key, const YAML::Node& n, const std::string& reason) const {
    std::string where = file_;
    // An override of this key or of a parent of it is what the user has to fix.
    for (const auto& o : overridden_)
      if (key == o || key.rfind(o + ".", 0) == 0) where += " (--set " + o + ")";
    std::string why = reason;
    if (n.IsDefined() && !n.Mark().is_null()) why += " (line " + std::to_string(n.Mark().line + 1) + ")";
    throw ConfigError(where, key, why);
  }

  // Rejects keys the schema does not know: a typo in a safety setting must not pass silently.
  void only_keys(const YAML::Node& map, const std::string& key,
                 std::initializer_list<const char*> allowed) const {
    if (!map.IsDefined() || map.IsNull()) return;
    if (!map.IsMap()) fail(key, map, "expected a mapping");
    for (const auto& kv : map) {
      const auto name = kv.first.as<std::string>();
      if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return name == a; })) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail(join_key(key, name), kv.first, "unknown key (allowed: " + list + ")");
      }
    }
  }

  template <class T>
  T get(const YAML::Node& map, const std::string& parent, const char* name, T fallback,
        bool required = false) const {
    const std::string key = join_key(parent, name);
    if (!map.IsDefined() || map.IsNull()) {
      if (required) fail(key, map, "required key is missing");
      return fallback;
    }
    const YAML::Node n = map[name];
    if (!n.IsDefined() || n.IsNull()) {
      if (required) fail(key, map, "required key is missing");
      return fallback;
    }
    if (!n.IsScalar()) fail(key, n, std::string("expected a ") + type_name<T>());
    try {
      if constexpr (std::is_same_v<T, bool>) {
        return n.as<bool>();
      } else if constexpr (std::is_integral_v<T>) {
        // Through long long so "-1" into an unsigned or "2.5" into an int fails cleanly.
        const auto v = n.as<long long>();
        if (v < static_cast<long long>(std::numeric_limits<T>::min()) ||
            v > static_cast<long long>(std::numeric_limits<T>::max()))
          fail(key, n, "value " + n.Scalar() + " out of range");
        return static_cast<T>(v);
      } else if constexpr (std::is_floating_point_v<T>) {
        const auto v = n.as<double>();
        if (!std::isfinite(v)) fail(key, n, "must be a finite number (got " + n.Scalar() + ")");
        return v;
      } else {
        return n.as<T>();
      }
    } catch (const YAML::Exception&) {
      fail(key, n, std::string("expected a ") + type_name<T>() + " (got '" + n.Scalar() + "')");
    }
  }

  double positive(const YAML::Node& map, const std::string& parent, const char* name, double fallback) const {
    const double v = get<double>(map, parent, name, fallback);
    if (!(v > 0.0)) fail(join_key(parent, name), map[name], "must be > 0 (got " + num(v) + ")");
    return v;
  }
  double non_negative(const YAML::Node& map, const std::string& parent, const char* name,
                      double fallback) const {
    const double v = get<double>(map, parent, name, fallback);
    if (!(v >= 0.0)) fail(join_key(parent, name), map[name], "must be >= 0 (got " + num(v) + ")");
    return v;
  }
  // [min, max] pair with min < max.
  std::pair<double, double> range(const YAML::Node& map, const std::string& parent, const char* name,
                                  std::pair<double, double> fallback) const {
    const std::string key = join_key(parent, name);
    if (!map.IsDefined() || map.IsNull() || !map[name].IsDefined() || map[name].IsNull()) return fallback;
    const YAML::Node n = map[name];
    if (!n.IsSequence() || n.size() != 2) fail(key, n, "expected [min, max]");
    double v[2];
    for (int i = 0; i < 2; ++i) {
      try {
        v[i] = n[i].as<double>();
      } catch (const YAML::Exception&) {
        fail(key, n, "expected [min, max] of numbers");
      }
      if (!std::isfinite(v[i])) fail(key, n, "bounds must be finite");
    }
    if (!(v[0] < v[1])) fail(key, n, "min must be < max (got [" + num(v[0]) + ", " + num(v[1]) + "])");
    return {v[0], v[1]};
  }

  static std::string num(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
  }

 private:
  template <class T>
  static const char* type_name() {
    if constexpr (std::is_same_v<T, bool>)
      return "boolean";
    else if constexpr (std::is_integral_v<T>)
      return "integer";
    else if constexpr (std::is_floating_point_v<T>)
      return "number";
    else
      return "string";
  }

  std::string file_;
  std::set<std::string> overridden_;
};

std::filesystem::path resolve(const std::filesystem::path& file, const std::string& p) {
  if (p.empty()) return {};
  const std::filesystem::path path(p);
  if (path.is_absolute()) return path;
  return (file.has_parent_path() ? file.parent_path() : std::filesystem::path(".")) / path;
}

void parse_motor(const Reader& r, const YAML::Node& n, const std::string& key, IoMode io, MotorConfig& m) {
  r.only_keys(n, key,
              {"joint", "bus", "can_id", "protocol", "direction", "offset", "gear_ratio", "ranges", "limits",
               "damping_kd", "reply_bytes"});
  m.joint = r.get<std::string>(n, key, "joint", "", true);
  if (m.joint.empty()) r.fail(key + ".joint", n["joint"], "must not be empty");
  const bool can = io == IoMode::kCan;
  m.bus = r.get<std::string>(n, key, "bus", "", can);
  m.can_id = r.get<std::uint32_t>(n, key, "can_id", 0, can);
  if (m.can_id > 0x7FF) r.fail(key + ".can_id", n["can_id"], "11-bit CAN id must be <= 0x7FF");
  m.protocol = r.get<std::string>(n, key, "protocol", "mit");
  if (m.protocol.empty() || !std::all_of(m.protocol.begin(), m.protocol.end(), [](char c) {
        return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
      }))
    r.fail(key + ".protocol", n["protocol"], "expected a protocol name like 'mit'");
  m.direction = r.get<int>(n, key, "direction", 1);
  if (m.direction != 1 && m.direction != -1) r.fail(key + ".direction", n["direction"], "must be 1 or -1");
  m.offset = r.get<double>(n, key, "offset", 0.0);
  m.gear_ratio = r.positive(n, key, "gear_ratio", 1.0);
  m.reply_bytes = r.get<int>(n, key, "reply_bytes", 6);
  if (m.reply_bytes != 6 && m.reply_bytes != 8)
    r.fail(key + ".reply_bytes", n["reply_bytes"], "must be 6 (Katz firmware) or 8 (CubeMars)");

  const std::string rk = key + ".ranges";
  const YAML::Node rn = n["ranges"];
  r.only_keys(rn, rk, {"p", "v", "kp", "kd", "t"});
  const auto p = r.range(rn, rk, "p", {m.ranges.p_min, m.ranges.p_max});
  m.ranges.p_min = p.first;
  m.ranges.p_max = p.second;
  m.ranges.v_max = r.positive(rn, rk, "v", m.ranges.v_max);
  m.ranges.kp_max = r.positive(rn, rk, "kp", m.ranges.kp_max);
  m.ranges.kd_max = r.positive(rn, rk, "kd", m.ranges.kd_max);
  m.ranges.t_max = r.positive(rn, rk, "t", m.ranges.t_max);

  // Joint-side defaults follow from the gear: θ_motor = g·q, τ_joint = g·τ_motor, gains scale by g².
  const double g = m.gear_ratio;
  const std::string lk = key + ".limits";
  const YAML::Node ln = n["limits"];
  r.only_keys(ln, lk, {"q", "dq", "tau", "kp", "kd"});
  const auto q = r.range(ln, lk, "q", {m.ranges.p_min / g + m.offset, m.ranges.p_max / g + m.offset});
  if (q.first < std::min(m.ranges.p_min / g, m.ranges.p_max / g) + m.offset - 1e-12 ||
      q.second > std::max(m.ranges.p_min / g, m.ranges.p_max / g) + m.offset + 1e-12)
    r.fail(lk + ".q", ln["q"], "joint range exceeds what the motor's position range can encode");
  m.joint_limit.q_min = q.first;
  m.joint_limit.q_max = q.second;
  m.joint_limit.dq_max = r.positive(ln, lk, "dq", m.ranges.v_max / g);
  m.command.q_min = q.first;
  m.command.q_max = q.second;
  m.command.dq_max = m.joint_limit.dq_max;
  m.command.tau_max = r.positive(ln, lk, "tau", m.ranges.t_max * g);
  if (m.command.tau_max > m.ranges.t_max * g * (1 + 1e-12))
    r.fail(lk + ".tau", ln["tau"],
           "above the motor's torque range times the gear ratio (" + Reader::num(m.ranges.t_max * g) + ")");
  m.command.kp_max = r.non_negative(ln, lk, "kp", m.ranges.kp_max * g * g);
  m.command.kd_max = r.non_negative(ln, lk, "kd", m.ranges.kd_max * g * g);
  m.command.damping_kd = r.non_negative(n, key, "damping_kd", std::min(1.0, m.command.kd_max));
  if (m.command.damping_kd > m.command.kd_max)
    r.fail(key + ".damping_kd", n["damping_kd"],
           "above the joint's kd limit (" + Reader::num(m.command.kd_max) + ")");
}

Reaction parse_reaction(const Reader& r, const YAML::Node& n, const std::string& key) {
  if (!n.IsScalar()) r.fail(key, n, "expected one of ignore, hold, damp, fault");
  const auto v = reaction_from_string(n.Scalar());
  if (!v) r.fail(key, n, "expected one of ignore, hold, damp, fault (got '" + n.Scalar() + "')");
  return *v;
}

}  // namespace

std::optional<FaultKind> fault_kind_from_string(std::string_view s) noexcept {
  for (std::size_t i = 0; i < kFaultKindCount; ++i)
    if (to_string(static_cast<FaultKind>(i)) == s) return static_cast<FaultKind>(i);
  return std::nullopt;
}
std::optional<Reaction> reaction_from_string(std::string_view s) noexcept {
  for (int i = 0; i < 4; ++i)
    if (to_string(static_cast<Reaction>(i)) == s) return static_cast<Reaction>(i);
  return std::nullopt;
}

void apply_override(YAML::Node& root, const std::string& key_value) {
  const auto eq = key_value.find('=');
  if (eq == std::string::npos || eq == 0)
    throw ConfigError("--set", key_value, "expected key=value (e.g. loop.priority=80)");
  const std::string key = key_value.substr(0, eq);
  const std::string text = key_value.substr(eq + 1);
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError("--set", key, "value is not valid YAML: " + e.msg);
  }
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string p; std::getline(ss, p, '.');) {
    if (p.empty()) throw ConfigError("--set", key, "empty path segment");
    parts.push_back(p);
  }
  // yaml-cpp nodes are handles: walk with fresh handles so assignments land in the tree.
  std::vector<YAML::Node> chain{root};
  std::string walked;
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node cur = chain.back();
    walked = join_key(walked, parts[i]);
    if (cur.IsSequence() && is_index(parts[i])) {
      const auto idx = std::stoul(parts[i]);
      if (idx >= cur.size())
        throw ConfigError("--set", key,
                          walked + ": index out of range (" + std::to_string(cur.size()) + " entries)");
      chain.push_back(cur[idx]);
    } else if (cur.IsMap() || cur.IsNull() || !cur.IsDefined()) {
      YAML::Node next = cur[parts[i]];
      if (!next.IsDefined() || next.IsNull()) {
        cur[parts[i]] = YAML::Node(YAML::NodeType::Map);
        next = cur[parts[i]];
      }
      chain.push_back(next);
    } else {
      throw ConfigError("--set", key, walked + " is not a mapping or sequence");
    }
  }
  YAML::Node parent = chain.back();
  const std::string& last = parts.back();
  if (parent.IsSequence()) {
    if (!is_index(last) || std::stoul(last) >= parent.size())
      throw ConfigError("--set", key, "sequence index out of range");
    parent[std::stoul(last)] = value;
  } else if (parent.IsMap() || parent.IsNull()) {
    parent[last] = value;
  } else {
    throw ConfigError("--set", key, "parent is a scalar");
  }
}

DaemonConfig parse_config(const YAML::Node& root, const std::filesystem::path& file,
                          const std::vector<std::string>& overridden_keys) {
  const Reader r(file.string(), overridden_keys);
  if (!root.IsMap()) r.fail("", root, "the file must be a YAML mapping");
  r.only_keys(root, "",
              {"robot", "io", "loop", "dds", "motors", "safety", "controller", "systemd", "shutdown",
               "lockstep", "targets"});
  DaemonConfig c;
  c.file = file;

  r.only_keys(root["io"], "io", {"mode", "bitrate", "reply_timeout_us"});
  const auto mode = r.get<std::string>(root["io"], "io", "mode", "dds");
  if (mode == "dds")
    c.io = IoMode::kDds;
  else if (mode == "can")
    c.io = IoMode::kCan;
  else if (mode == "loopback")
    c.io = IoMode::kLoopback;
  else
    r.fail("io.mode", root["io"]["mode"], "expected dds, can or loopback (got '" + mode + "')");

  c.can.bitrate = r.positive(root["io"], "io", "bitrate", 1'000'000.0);
  const double reply_us = r.positive(root["io"], "io", "reply_timeout_us", 600.0);
  c.can.reply_timeout_ns = static_cast<std::int64_t>(reply_us * 1e3);
  // Loopback runs without a robot model; every other mode drives a real (or simulated) robot.
  r.only_keys(root["robot"], "robot", {"model"});
  const auto model = r.get<std::string>(root["robot"], "robot", "model", "", c.io != IoMode::kLoopback);
  c.model = resolve(file, model);
  if (!model.empty() && !std::filesystem::is_regular_file(c.model))
    r.fail("robot.model", root["robot"]["model"], "file not found: " + c.model.string());

  const YAML::Node loop = root["loop"];
  r.only_keys(loop, "loop",
              {"rate_hz", "priority", "cpu", "require_realtime", "lock_memory", "stack_prefault_kb"});
  c.rate_hz = r.positive(loop, "loop", "rate_hz", 1000.0);
  if (c.rate_hz > 10000.0) r.fail("loop.rate_hz", loop["rate_hz"], "must be <= 10000");
  c.loop.period_ns = static_cast<std::int64_t>(std::llround(1e9 / c.rate_hz));
  c.loop.priority = r.get<int>(loop, "loop", "priority", 0);
  if (c.loop.priority < 0 || c.loop.priority > 99)
    r.fail("loop.priority", loop["priority"], "SCHED_FIFO priority must be 0 (off) .. 99");
  c.loop.cpu = r.get<int>(loop, "loop", "cpu", -1);
  if (c.loop.cpu < -1 || c.loop.cpu >= CPU_SETSIZE)
    r.fail("loop.cpu", loop["cpu"], "must be -1 (any) or a CPU index");
  c.loop.require_realtime = r.get<bool>(loop, "loop", "require_realtime", false);
  c.loop.lock_memory = r.get<bool>(loop, "loop", "lock_memory", true);
  const auto kb = r.get<std::uint32_t>(loop, "loop", "stack_prefault_kb", 256);
  if (kb > 4096)
    r.fail("loop.stack_prefault_kb", loop["stack_prefault_kb"],
           "must be <= 4096 (the loop thread's stack is 8 MiB)");
  c.loop.stack_prefault_bytes = std::size_t{kb} * 1024;

  const YAML::Node dds = root["dds"];
  r.only_keys(dds, "dds", {"domain", "profile", "namespace", "data_sharing"});
  c.dds.domain = r.get<int>(dds, "dds", "domain", 0);
  if (c.dds.domain < 0 || c.dds.domain > 232)
    r.fail("dds.domain", dds["domain"], "DDS domain id must be 0..232");
  c.dds.profile = resolve(file, r.get<std::string>(dds, "dds", "profile", ""));
  c.dds.ns = r.get<std::string>(dds, "dds", "namespace", "");
  c.dds.data_sharing = r.get<bool>(dds, "dds", "data_sharing", false);

  const YAML::Node motors = root["motors"];
  if (!motors.IsDefined() || !motors.IsSequence() || motors.size() == 0)
    r.fail("motors", motors, "expected a non-empty list of motors, one per actuated joint");
  c.motors.resize(motors.size());
  std::set<std::string> joints;
  std::set<std::pair<std::string, std::uint32_t>> ids;
  for (std::size_t i = 0; i < motors.size(); ++i) {
    const std::string key = "motors." + std::to_string(i);
    parse_motor(r, motors[i], key, c.io, c.motors[i]);
    if (!joints.insert(c.motors[i].joint).second)
      r.fail(key + ".joint", motors[i]["joint"], "joint '" + c.motors[i].joint + "' listed twice");
    if (c.io == IoMode::kCan && !ids.insert({c.motors[i].bus, c.motors[i].can_id}).second)
      r.fail(key + ".can_id", motors[i]["can_id"],
             "CAN id " + std::to_string(c.motors[i].can_id) + " used twice on bus " + c.motors[i].bus);
  }

  const YAML::Node s = root["safety"];
  r.only_keys(s, "safety",
              {"damping_time_s", "hold_timeout_s", "motor_silent_ticks", "state_deadline_ms",
               "solver_failure_ticks", "joint_limit_margin", "target_timeout_ms", "reactions"});
  c.safety.damping_time_s = r.non_negative(s, "safety", "damping_time_s", 2.0);
  c.safety.hold_timeout_s = r.non_negative(s, "safety", "hold_timeout_s", 0.0);
  auto& t = c.safety.thresholds;
  t.motor_silent_ticks = r.get<std::uint32_t>(s, "safety", "motor_silent_ticks", 10);
  if (t.motor_silent_ticks == 0) r.fail("safety.motor_silent_ticks", s["motor_silent_ticks"], "must be >= 1");
  t.state_deadline_ns = static_cast<std::int64_t>(r.positive(s, "safety", "state_deadline_ms", 5.0) * 1e6);
  t.solver_failure_ticks = r.get<std::uint32_t>(s, "safety", "solver_failure_ticks", 5);
  if (t.solver_failure_ticks == 0)
    r.fail("safety.solver_failure_ticks", s["solver_failure_ticks"], "must be >= 1");
  t.joint_limit_margin = r.non_negative(s, "safety", "joint_limit_margin", 0.05);
  // 0 turns the target-lost fault off (a controller whose targets are latched, not streamed).
  t.target_timeout_ns =
      static_cast<std::int64_t>(r.non_negative(s, "safety", "target_timeout_ms", 200.0) * 1e6);
  auto& sm = c.safety.state_machine;
  const double ticks_per_s = c.rate_hz;
  sm.damping_ticks = static_cast<std::uint32_t>(std::llround(c.safety.damping_time_s * ticks_per_s));
  sm.hold_timeout_ticks = static_cast<std::uint32_t>(std::llround(c.safety.hold_timeout_s * ticks_per_s));
  const YAML::Node reactions = s.IsDefined() ? s["reactions"] : YAML::Node();
  if (reactions.IsDefined() && !reactions.IsNull()) {
    if (!reactions.IsMap()) r.fail("safety.reactions", reactions, "expected a mapping fault: reaction");
    for (const auto& kv : reactions) {
      const auto name = kv.first.as<std::string>();
      const std::string key = "safety.reactions." + name;
      const auto kind = fault_kind_from_string(name);
      if (!kind) {
        std::string list;
        for (std::size_t i = 0; i < kFaultKindCount; ++i)
          list += (i ? ", " : "") + std::string(to_string(static_cast<FaultKind>(i)));
        r.fail(key, kv.first, "unknown fault (known: " + list + ")");
      }
      sm.policy.reaction[static_cast<std::size_t>(*kind)] = parse_reaction(r, kv.second, key);
    }
  }

  c.controller =
      root["controller"].IsDefined() ? YAML::Clone(root["controller"]) : YAML::Node(YAML::NodeType::Map);

  const YAML::Node sd = root["systemd"];
  r.only_keys(sd, "systemd", {"notify", "status_period_s"});
  c.systemd.notify = r.get<bool>(sd, "systemd", "notify", true);
  c.systemd.status_period_s = r.positive(sd, "systemd", "status_period_s", 1.0);

  const YAML::Node ls = root["lockstep"];
  r.only_keys(
      ls, "lockstep",
      {"enabled", "timeout_ms", "start_timeout_s", "trace_readers", "activate_at_tick", "wait_for_targets"});
  c.lockstep.enabled = r.get<bool>(ls, "lockstep", "enabled", false);
  c.lockstep.timeout_ns = static_cast<std::int64_t>(r.positive(ls, "lockstep", "timeout_ms", 1000.0) * 1e6);
  c.lockstep.start_timeout_s = r.positive(ls, "lockstep", "start_timeout_s", 30.0);
  c.lockstep.trace_readers = r.get<std::uint32_t>(ls, "lockstep", "trace_readers", 0);
  c.lockstep.activate_at_tick = r.get<std::int64_t>(ls, "lockstep", "activate_at_tick", -1);
  if (c.lockstep.activate_at_tick < -1)
    r.fail("lockstep.activate_at_tick", ls["activate_at_tick"], "must be -1 (off) or a tick >= 0");
  if (c.lockstep.enabled && c.io == IoMode::kLoopback)
    r.fail("lockstep.enabled", ls["enabled"], "lockstep needs a simulator: io.mode dds or can");
  c.lockstep.wait_for_targets = r.get<bool>(ls, "lockstep", "wait_for_targets", false);
  if (c.lockstep.wait_for_targets && !c.lockstep.enabled)
    r.fail("lockstep.wait_for_targets", ls["wait_for_targets"], "needs lockstep.enabled: true");

  const YAML::Node tg = root["targets"];
  r.only_keys(tg, "targets", {"queue"});
  const auto queue = r.get<std::int64_t>(tg, "targets", "queue", 64);
  // 1..4096: each entry holds a whole TaskTargets (about 6 KB), preallocated.
  if (queue < 1 || queue > 4096) r.fail("targets.queue", tg["queue"], "must be 1..4096 entries");
  c.targets.queue = static_cast<std::size_t>(queue);

  const YAML::Node sh = root["shutdown"];
  r.only_keys(sh, "shutdown", {"timeout_s"});
  c.shutdown_timeout_s = r.positive(sh, "shutdown", "timeout_s", 5.0);
  if (c.can.reply_timeout_ns >= c.loop.period_ns)
    r.fail("io.reply_timeout_us", root["io"]["reply_timeout_us"], "must be shorter than the loop period");
  if (c.shutdown_timeout_s < c.safety.damping_time_s)
    r.fail("shutdown.timeout_s", sh["timeout_s"], "must be >= safety.damping_time_s so damping can finish");
  return c;
}

DaemonConfig load_config(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  YAML::Node root = ciid::detail::load_yaml_file(file.string());
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  std::vector<std::string> keys;
  for (const auto& o : overrides) {
    apply_override(root, o);
    keys.push_back(o.substr(0, o.find('=')));
  }
  return parse_config(root, file, keys);
}

std::string summarize(const DaemonConfig& c) {
  std::ostringstream os;
  os << "config " << c.file.string() << "\n"
     << "  model " << c.model.string() << "\n"
     << "  io " << to_string(c.io) << ", " << c.motors.size() << " motors\n"
     << "  loop " << c.rate_hz << " Hz, priority " << c.loop.priority << ", cpu " << c.loop.cpu
     << (c.loop.require_realtime ? ", real-time required" : "")
     << (c.loop.lock_memory ? ", memory locked" : "") << "\n"
     << "  dds domain " << c.dds.domain << ", namespace '" << c.dds.ns << "'"
     << (c.dds.profile.empty() ? std::string() : ", profile " + c.dds.profile.string())
     << (c.dds.data_sharing ? ", data-sharing on" : ", data-sharing off") << "\n"
     << "  safety: damping " << c.safety.damping_time_s << " s, motor silent "
     << c.safety.thresholds.motor_silent_ticks << " ticks, state deadline "
     << c.safety.thresholds.state_deadline_ns / 1e6 << " ms, solver failure "
     << c.safety.thresholds.solver_failure_ticks << " ticks, target timeout ";
  if (c.safety.thresholds.target_timeout_ns > 0)
    os << c.safety.thresholds.target_timeout_ns / 1e6 << " ms";
  else
    os << "off";
  os << "\n  reactions:";
  for (std::size_t i = 0; i < kFaultKindCount; ++i)
    os << " " << to_string(static_cast<FaultKind>(i)) << "="
       << to_string(c.safety.state_machine.policy.reaction[i]);
  os << "\n";
  return os.str();
}

CoreSettings make_core_settings(const DaemonConfig& c) {
  CoreSettings s;
  for (const auto& m : c.motors) {
    s.command.push_back(m.command);
    s.joints.push_back(m.joint_limit);
  }
  s.thresholds = c.safety.thresholds;
  s.state_machine = c.safety.state_machine;
  s.activate_at_tick = c.lockstep.activate_at_tick;
  return s;
}

}  // namespace ciid::daemon
