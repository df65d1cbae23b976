#pragma once
// Scene files (YAML) for ciid-sim: robot, initial state, environment, control, pushes, stepping.
// Schema: docs/scenes.md. Configure time only: everything here allocates and throws
// ciid::ConfigError(file, key, reason) on bad input.
#include <Eigen/Core>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "ciid/dynamics/model.hpp"
#include "ciid/sim/fault.hpp"
#include "ciid/sim/simulator.hpp"

namespace ciid::sim {

struct Scene {
  std::filesystem::path file;  // the scene file (for error messages and relative paths)
  YAML::Node root;             // after parameter substitution and --set overrides
  std::shared_ptr<const dynamics::Model> model;
  Eigen::VectorXd q0, v0;  // initial state (nq, nv)
  JointProperties joints;
  PdHold pd;
  std::vector<Push> pushes;       // the scene's `pushes:` plus every `push` fault of `faults:`
  std::vector<FaultSpec> faults;  // the `faults:` schedule (docs/scenes.md), pushes included
  SimSettings settings;
  double duration = 1.0;  // default run length (s), `duration:` in the file
};

// Applies "key=value" overrides to a parsed scene document: a key naming an entry of the top-level
// `parameters:` map sets that parameter; any other key is a dotted path (e.g. sim.substeps,
// robot.initial.position, faults.0.at: a number indexes a list) whose node is replaced by the value
// parsed as YAML.
void apply_overrides(YAML::Node& root, const std::vector<std::string>& overrides, const std::string& file);

// Loads a scene: parses the YAML, applies overrides, substitutes "$name" strings by the parameter
// values, loads the URDF and validates everything.
Scene load_scene(const std::filesystem::path& file, const std::vector<std::string>& overrides = {});

// Builds the simulator of a scene (environment → contact detector), in its initial state.
std::unique_ptr<Simulator> make_simulator(const Scene& scene);

// Resolves a model path of a scene: "models:REL" is REL under the shared models folder
// (CIID_SHARED_DIR environment variable, else the build's default); otherwise relative to the
// scene file's folder.
std::filesystem::path resolve_model_path(const std::string& path, const std::filesystem::path& scene_file);

}  // namespace ciid::sim
