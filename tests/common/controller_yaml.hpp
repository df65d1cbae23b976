#pragma once
// Shipped controller configs as YAML a test can change: the relative robot and environment paths
// are made absolute, so the changed file loads from a temporary folder.
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "test_paths.hpp"

namespace ciid::test {

// configs/controllers/NAME with absolute paths.
inline YAML::Node shipped_controller_yaml(const std::string& name) {
  const std::filesystem::path src = config_path("controllers/" + name);
  YAML::Node c = YAML::LoadFile(src.string());
  c["robot"]["urdf"] = (src.parent_path() / c["robot"]["urdf"].as<std::string>()).string();
  if (c["environment"] && c["environment"].IsScalar())
    c["environment"] = (src.parent_path() / c["environment"].as<std::string>()).string();
  return c;
}

// Writes `c` to a temporary file named ciid_TAG.yaml and returns its path.
inline std::string write_temp_yaml(const YAML::Node& c, const std::string& tag) {
  const std::filesystem::path out = std::filesystem::temp_directory_path() / ("ciid_" + tag + ".yaml");
  std::ofstream(out) << YAML::Dump(c);
  return out.string();
}

}  // namespace ciid::test
