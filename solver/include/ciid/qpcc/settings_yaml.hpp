#pragma once
// qpcc::Settings from YAML, for every place a user sets them: `ciid solve --settings FILE` and the
// daemon's `controller.solver` overrides. One reader so both take the same keys, with the same
// messages and the same checks. Configure time only (allocates, throws ciid::ConfigError).
#include <yaml-cpp/yaml.h>

#include <string>

#include "ciid/qpcc/qpcc.hpp"

namespace ciid::qpcc {

// Sets each `name: value` of the map on s, then checks the whole of s. Errors name file and
// prefix.name (just name when prefix is empty): an unknown name, a value of the wrong type, a
// setting out of range.
void apply_settings_yaml(const YAML::Node& map, Settings& s, const std::string& file,
                         const std::string& prefix);

// A settings file (`ciid solve --settings`): the defaults with the file's map applied; an empty
// file keeps the defaults. Errors name the file: a folder, unreadable, not YAML, or a bad setting.
Settings read_settings_yaml(const std::string& path);

}  // namespace ciid::qpcc
