// Every YAML config reader goes through one loader (ciid::detail::load_yaml_file), so a missing
// file and a syntax error read the same whichever file it is: "FILE: cannot open file" and
// "FILE: line N: YAML syntax error: ...". Checked on each reader: controller, environment, solver
// settings, CAN buses, daemon, scene, scenario.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "ciid/common/config_error.hpp"
#include "ciid/contact/environment.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/hw/config.hpp"
#include "ciid/qpcc/settings_yaml.hpp"
#include "ciid/scenario/scenario.hpp"
#include "ciid/sim/scene.hpp"

namespace {

namespace fs = std::filesystem;

struct Reader {
  std::string name;
  std::function<void(const fs::path&)> load;
};

std::vector<Reader> readers() {
  const fs::path out = fs::temp_directory_path() / ("ciid_yaml_errors_out_" + std::to_string(::getpid()));
  return {
      {"controller", [](const fs::path& p) { (void)ciid::control::Controller::from_yaml(p.string()); }},
      {"environment", [](const fs::path& p) { (void)ciid::contact::load_environment(p.string()); }},
      {"solver settings", [](const fs::path& p) { (void)ciid::qpcc::read_settings_yaml(p.string()); }},
      {"CAN buses", [](const fs::path& p) { (void)ciid::hw::load_hw_config(p); }},
      {"daemon", [](const fs::path& p) { (void)ciid::daemon::load_config(p); }},
      {"scene", [](const fs::path& p) { (void)ciid::sim::load_scene(p); }},
      {"scenario", [out](const fs::path& p) { (void)ciid::scenario::load_scenario(p, {}, out); }},
  };
}

// The message of the ConfigError `load` throws for `file` ("" if it throws none).
std::string error_of(const Reader& r, const fs::path& file) {
  try {
    r.load(file);
  } catch (const ciid::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(YamlErrors, AMissingFileReadsTheSameInEveryReader) {
  const fs::path missing = fs::temp_directory_path() / "ciid_yaml_errors_no_such_file.yaml";
  fs::remove(missing);
  for (const Reader& r : readers())
    EXPECT_EQ(error_of(r, missing), missing.string() + ": cannot open file") << r.name;
}

TEST(YamlErrors, ASyntaxErrorNamesItsLineInEveryReader) {
  const fs::path bad =
      fs::temp_directory_path() / ("ciid_yaml_errors_bad_" + std::to_string(::getpid()) + ".yaml");
  std::ofstream(bad) << "name: x\nitems: [1, 2\n";  // the flow sequence is never closed
  for (const Reader& r : readers())
    EXPECT_EQ(error_of(r, bad).rfind(bad.string() + ": line 3: YAML syntax error: ", 0), 0u)
        << r.name << ": " << error_of(r, bad);
  fs::remove(bad);
}

}  // namespace
