#include "ciid/hw/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"

namespace ciid::hw {

namespace {

using Models = std::map<std::string, MotorModel>;

std::string fmt(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

template <typename T>
T get(const YAML::Node& n, const std::string& file, const std::string& key) {
  if (!n) throw ConfigError(file, key, "missing");
  try {
    return n.as<T>();
  } catch (const YAML::Exception& e) {
    throw ConfigError(file, key, std::string("wrong type: ") + e.what());
  }
}

template <typename T>
T get_or(const YAML::Node& parent, const char* name, T fallback, const std::string& file,
         const std::string& key_prefix) {
  const YAML::Node n = parent[name];
  if (!n) return fallback;
  return get<T>(n, file, key_prefix + name);
}

mit::Range get_range(const YAML::Node& parent, const char* name, const std::string& file,
                     const std::string& prefix) {
  const std::string key = prefix + name;
  const YAML::Node n = parent[name];
  if (!n) throw ConfigError(file, key, "missing (expected [min, max])");
  if (!n.IsSequence() || n.size() != 2) throw ConfigError(file, key, "expected [min, max]");
  mit::Range r{get<double>(n[0], file, key + "[0]"), get<double>(n[1], file, key + "[1]")};
  if (!std::isfinite(r.min) || !std::isfinite(r.max) || !(r.max > r.min))
    throw ConfigError(file, key, "needs finite min < max, got [" + fmt(r.min) + ", " + fmt(r.max) + "]");
  return r;
}

void read_models(const YAML::Node& node, const std::string& file, Models& out) {
  if (!node.IsMap()) throw ConfigError(file, "motor_models", "expected a map of model name -> ranges");
  for (const auto& kv : node) {
    const std::string name = kv.first.as<std::string>();
    const YAML::Node m = kv.second;
    const std::string p = "motor_models." + name + ".";
    MotorModel model;
    model.name = name;
    const std::string proto = get_or<std::string>(m, "protocol", "mit", file, p);
    if (proto != "mit")
      throw ConfigError(file, p + "protocol", "unknown protocol '" + proto + "' (known: mit)");
    model.ranges.position = get_range(m, "position", file, p);
    model.ranges.velocity = get_range(m, "velocity", file, p);
    model.ranges.kp = get_range(m, "kp", file, p);
    model.ranges.kd = get_range(m, "kd", file, p);
    model.ranges.torque = get_range(m, "torque", file, p);
    model.reply_bytes = get_or<int>(m, "reply_bytes", 6, file, p);
    if (model.reply_bytes != 6 && model.reply_bytes != 8)
      throw ConfigError(file, p + "reply_bytes",
                        "must be 6 (Katz) or 8 (CubeMars), got " + std::to_string(model.reply_bytes));
    const std::string reply = get_or<std::string>(m, "reply", "torque", file, p);
    if (reply == "current") {
      model.reply_is_current = true;
      model.ranges.current = get_range(m, "current", file, p);
      model.torque_constant = get<double>(m["torque_constant"], file, p + "torque_constant");
      if (!(model.torque_constant > 0.0) || !std::isfinite(model.torque_constant))
        throw ConfigError(file, p + "torque_constant", "must be > 0 (N*m/A)");
    } else if (reply != "torque") {
      throw ConfigError(file, p + "reply", "must be 'torque' or 'current', got '" + reply + "'");
    }
    const double timeout_ms = get_or<double>(m, "timeout_ms", 100.0, file, p);
    if (!(timeout_ms > 0.0)) throw ConfigError(file, p + "timeout_ms", "must be > 0");
    model.timeout_s = timeout_ms * 1e-3;
    out[name] = model;
  }
}

}  // namespace

HwConfig load_hw_config(const std::filesystem::path& path) {
  const std::string file = path.string();
  const YAML::Node root = ciid::detail::load_yaml_file(file);
  Models models;
  if (const YAML::Node f = root["motor_models_file"]) {
    const auto models_path = path.parent_path() / get<std::string>(f, file, "motor_models_file");
    const YAML::Node mroot = ciid::detail::load_yaml_file(models_path.string());  // its errors name that file
    if (!mroot["motor_models"]) throw ConfigError(models_path.string(), "motor_models", "missing");
    read_models(mroot["motor_models"], models_path.string(), models);
  }
  if (const YAML::Node m = root["motor_models"]) read_models(m, file, models);

  HwConfig cfg;
  cfg.source = file;
  cfg.loop_rate_hz = get_or<double>(root, "loop_rate_hz", cfg.loop_rate_hz, file, "");
  cfg.load_ceiling = get_or<double>(root, "load_ceiling", cfg.load_ceiling, file, "");
  cfg.reply_timeout_s = get_or<double>(root, "reply_timeout_us", cfg.reply_timeout_s * 1e6, file, "") * 1e-6;
  cfg.fault_after_misses = get_or<int>(root, "fault_after_misses", cfg.fault_after_misses, file, "");
  const YAML::Node buses = root["buses"];
  if (!buses || !buses.IsSequence() || buses.size() == 0)
    throw ConfigError(file, "buses", "missing or empty (expected a list of buses)");
  for (std::size_t b = 0; b < buses.size(); ++b) {
    const YAML::Node bn = buses[b];
    const std::string bp = "buses[" + std::to_string(b) + "].";
    BusConfig bus;
    bus.interface = get<std::string>(bn["interface"], file, bp + "interface");
    bus.bitrate = get_or<double>(bn, "bitrate", bus.bitrate, file, bp);
    bus.fd = get_or<bool>(bn, "fd", bus.fd, file, bp);
    bus.reply_can_id = get_or<std::uint32_t>(bn, "reply_can_id", bus.reply_can_id, file, bp);
    bus.rcvbuf_bytes = get_or<int>(bn, "rcvbuf_bytes", bus.rcvbuf_bytes, file, bp);
    const YAML::Node motors = bn["motors"];
    if (!motors || !motors.IsSequence() || motors.size() == 0)
      throw ConfigError(file, bp + "motors", "missing or empty");
    for (std::size_t i = 0; i < motors.size(); ++i) {
      const YAML::Node mn = motors[i];
      const std::string mp = bp + "motors[" + std::to_string(i) + "].";
      MotorConfig m;
      m.joint = get<std::string>(mn["joint"], file, mp + "joint");
      m.can_id = get<std::uint32_t>(mn["id"], file, mp + "id");
      const std::string model = get<std::string>(mn["model"], file, mp + "model");
      const auto it = models.find(model);
      if (it == models.end()) {
        std::string known;
        for (const auto& [k, v] : models) known += (known.empty() ? "" : ", ") + k;
        throw ConfigError(file, mp + "model", "unknown motor model '" + model + "' (known: " + known + ")");
      }
      m.model = it->second;
      m.map.direction = get_or<double>(mn, "direction", 1.0, file, mp);
      m.map.gear_ratio = get_or<double>(mn, "gear_ratio", 1.0, file, mp);
      m.map.zero_offset = get_or<double>(mn, "zero_offset", 0.0, file, mp);
      bus.motors.push_back(m);
    }
    cfg.buses.push_back(bus);
  }
  validate(cfg);
  return cfg;
}

BusLoad bus_load(const BusConfig& bus, double loop_rate_hz) {
  std::vector<int> frames;
  for (const MotorConfig& m : bus.motors) {
    frames.push_back(8);
    frames.push_back(m.model.reply_bytes);
  }
  return compute_bus_load(frames, loop_rate_hz, bus.bitrate);
}

void validate(const HwConfig& cfg) {
  const std::string& file = cfg.source;
  if (!(cfg.loop_rate_hz > 0.0) || !std::isfinite(cfg.loop_rate_hz))
    throw ConfigError(file, "loop_rate_hz", "must be > 0");
  if (!(cfg.load_ceiling > 0.0 && cfg.load_ceiling <= 1.0))
    throw ConfigError(file, "load_ceiling", "must be in (0, 1], got " + fmt(cfg.load_ceiling));
  if (!(cfg.reply_timeout_s > 0.0 && cfg.reply_timeout_s < 1.0 / cfg.loop_rate_hz))
    throw ConfigError(file, "reply_timeout_us",
                      "must be > 0 and shorter than the tick (" + fmt(1e6 / cfg.loop_rate_hz) + " us)");
  if (cfg.fault_after_misses < 1) throw ConfigError(file, "fault_after_misses", "must be >= 1");
  std::set<std::string> interfaces, joints;
  for (std::size_t b = 0; b < cfg.buses.size(); ++b) {
    const BusConfig& bus = cfg.buses[b];
    const std::string bp = "buses[" + std::to_string(b) + "].";
    if (bus.interface.empty() || bus.interface.size() >= 16)
      throw ConfigError(file, bp + "interface", "must be a network interface name (1..15 characters)");
    if (!interfaces.insert(bus.interface).second)
      throw ConfigError(file, bp + "interface", "'" + bus.interface + "' is used by two buses");
    if (!(bus.bitrate > 0.0)) throw ConfigError(file, bp + "bitrate", "must be > 0");
    if (bus.reply_can_id > 0x7FF) throw ConfigError(file, bp + "reply_can_id", "must be an 11-bit id");
    if (bus.rcvbuf_bytes < 4096) throw ConfigError(file, bp + "rcvbuf_bytes", "must be >= 4096");
    std::set<std::uint32_t> ids;
    for (std::size_t i = 0; i < bus.motors.size(); ++i) {
      const MotorConfig& m = bus.motors[i];
      const std::string mp = bp + "motors[" + std::to_string(i) + "].";
      // The reply names its motor in one byte, so ids above 0xFF could not be told apart.
      if (m.can_id == 0 || m.can_id > 0xFF) throw ConfigError(file, mp + "id", "must be 1..255");
      if (m.can_id == bus.reply_can_id)
        throw ConfigError(file, mp + "id",
                          "equals the bus's reply_can_id " + std::to_string(bus.reply_can_id));
      if (!ids.insert(m.can_id).second)
        throw ConfigError(file, mp + "id", "id " + std::to_string(m.can_id) + " used twice on this bus");
      if (!joints.insert(m.joint).second)
        throw ConfigError(file, mp + "joint", "joint '" + m.joint + "' driven by two motors");
      if (m.map.direction != 1.0 && m.map.direction != -1.0)
        throw ConfigError(file, mp + "direction", "must be 1 or -1");
      if (!(m.map.gear_ratio > 0.0) || !std::isfinite(m.map.gear_ratio))
        throw ConfigError(file, mp + "gear_ratio", "must be > 0");
      if (!std::isfinite(m.map.zero_offset)) throw ConfigError(file, mp + "zero_offset", "must be finite");
    }
    const BusLoad load = bus_load(bus, cfg.loop_rate_hz);
    if (load.load_worst > cfg.load_ceiling) {
      throw ConfigError(file, bp + "motors",
                        "bus " + bus.interface + " worst-case load too high: " + load.arithmetic +
                            " > ceiling " + fmt(100.0 * cfg.load_ceiling) +
                            "% (load_ceiling); move motors to another bus or lower loop_rate_hz");
    }
  }
}

}  // namespace ciid::hw
