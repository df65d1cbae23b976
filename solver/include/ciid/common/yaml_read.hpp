#pragma once
// Configure-time YAML readers shared by every ciid loader (contacts, controller, scene, scenario), so
// each reports the same way: every failure throws ConfigError naming the file, the full key path and
// the reason. Not part of the solver's run-time API (allocates, throws).
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "ciid/common/config_error.hpp"

namespace ciid::detail {

inline std::string join_key(const std::string& prefix, const std::string& key) {
  return prefix.empty() ? key : prefix + "." + key;
}
inline std::string index_key(const std::string& prefix, std::size_t i) {
  return prefix + "[" + std::to_string(i) + "]";
}

// Throws if `node` (a map) has a key outside `allowed`: a typo must not silently fall back to a default.
inline void check_keys(const YAML::Node& node, const std::string& file, const std::string& prefix,
                       const std::set<std::string>& allowed) {
  if (!node.IsMap()) throw ConfigError(file, prefix.empty() ? "<root>" : prefix, "expected a map");
  for (const auto& kv : node) {
    const std::string k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ConfigError(file, join_key(prefix, k), "unknown key (allowed: " + list + ")");
    }
  }
}

inline YAML::Node require(const YAML::Node& node, const std::string& file, const std::string& prefix,
                          const std::string& key) {
  if (!node.IsMap() || !node[key]) throw ConfigError(file, join_key(prefix, key), "missing key");
  return node[key];
}

inline double read_double(const YAML::Node& v, const std::string& file, const std::string& key) {
  double x = 0.0;
  try {
    x = v.as<double>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file, key, "expected a number");
  }
  if (!std::isfinite(x)) throw ConfigError(file, key, "must be finite");
  return x;
}

inline double read_double(const YAML::Node& node, const std::string& file, const std::string& prefix,
                          const std::string& key, double fallback) {
  if (!node[key]) return fallback;
  return read_double(node[key], file, join_key(prefix, key));
}

inline std::string read_string(const YAML::Node& v, const std::string& file, const std::string& key) {
  if (!v.IsScalar()) throw ConfigError(file, key, "expected a string");
  return v.as<std::string>();
}

inline bool read_bool(const YAML::Node& v, const std::string& file, const std::string& key) {
  try {
    return v.as<bool>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file, key, "expected true or false");
  }
}

inline int read_int(const YAML::Node& v, const std::string& file, const std::string& key) {
  try {
    return v.as<int>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file, key, "expected an integer");
  }
}

inline Eigen::VectorXd read_vector(const YAML::Node& v, const std::string& file, const std::string& key,
                                   int expected_size = -1) {
  if (!v.IsSequence()) throw ConfigError(file, key, "expected a list of numbers");
  if (expected_size >= 0 && static_cast<int>(v.size()) != expected_size)
    throw ConfigError(
        file, key, "expected " + std::to_string(expected_size) + " numbers, got " + std::to_string(v.size()));
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i)
    out[static_cast<Eigen::Index>(i)] = read_double(v[i], file, index_key(key, i));
  return out;
}

inline Eigen::Vector3d read_vec3(const YAML::Node& v, const std::string& file, const std::string& key) {
  return read_vector(v, file, key, 3);
}

// Reads a whole file: the one YAML loader of every config reader, so a missing file or a syntax
// error reads the same everywhere: "FILE: cannot open file", "FILE: line N: YAML syntax error: ...".
inline YAML::Node load_yaml_file(const std::string& path) {
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::BadFile&) {
    throw ConfigError(path, "", "cannot open file");
  } catch (const YAML::ParserException& e) {
    throw ConfigError(path, "line " + std::to_string(e.mark.line + 1), "YAML syntax error: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw ConfigError(path, "", std::string("not valid YAML: ") + e.what());
  }
}

}  // namespace ciid::detail
