#pragma once
// Reading numbers and fixed-length number lists from YAML with errors that name file, key and
// reason: shared by the scene loader (sim/src/scene.cpp) and the scenario loader (scenario/).
// Configure time only (allocates, throws ciid::ConfigError).
#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <cmath>
#include <string>

#include "ciid/common/config_error.hpp"

namespace ciid::sim {

// A finite number at `key`.
inline double get_double(const YAML::Node& n, const std::string& file, const std::string& key) {
  double d = 0.0;
  try {
    d = n.as<double>();
  } catch (const YAML::Exception&) {
    throw ConfigError(file, key, "expected a number");
  }
  if (!std::isfinite(d)) throw ConfigError(file, key, "must be a finite number");
  return d;
}

// A list of exactly `size` finite numbers at `key` (an entry's error names key[i]).
inline Eigen::VectorXd get_vector(const YAML::Node& n, int size, const std::string& file,
                                  const std::string& key) {
  if (!n.IsSequence() || static_cast<int>(n.size()) != size)
    throw ConfigError(file, key, "expected a list of " + std::to_string(size) + " numbers");
  Eigen::VectorXd v(size);
  for (int i = 0; i < size; ++i)
    v(i) = get_double(n[static_cast<std::size_t>(i)], file, key + "[" + std::to_string(i) + "]");
  return v;
}

}  // namespace ciid::sim
