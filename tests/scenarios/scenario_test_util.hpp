#pragma once
// Runs a shipped scenario in the in-process lockstep harness and checks its summary.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
#include <vector>

#include "ciid/scenario/scenario.hpp"
#include "test_paths.hpp"

namespace ciid::test {

struct Run {
  scenario::Scenario sc;
  scenario::Trace trace;
  nlohmann::json summary;
};

inline Run run_scenario(const std::string& name, const std::vector<std::string>& sets,
                        const std::string& tag) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("ciid_scenario_test_" + tag);
  Run r{scenario::load_scenario(config_path("scenarios/" + name + ".yaml"), sets, dir), {}, {}};
  scenario::Harness h(r.sc);
  h.run();
  r.trace = h.trace();
  r.summary = scenario::summarize(r.sc, r.trace, "in-process lockstep");
  std::filesystem::remove_all(dir);
  return r;
}

// Every bounded metric within its bound (each reported on its own so a failure names it).
inline void expect_within_bounds(const nlohmann::json& summary) {
  for (const auto& [name, m] : summary["metrics"].items())
    EXPECT_TRUE(m["ok"].get<bool>()) << name << ": " << m.dump();
  EXPECT_TRUE(summary["passed"].get<bool>());
}

// Same numbers in both runs, except the wall-clock columns.
inline void expect_same_trace(const scenario::Trace& a, const scenario::Trace& b) {
  ASSERT_EQ(a.names(), b.names());
  ASSERT_EQ(a.rows(), b.rows());
  for (std::size_t c = 0; c < a.names().size(); ++c) {
    const std::string& n = a.names()[c];
    if (n == "solve_us" || n == "step_us") continue;
    for (std::size_t r = 0; r < a.rows(); ++r)
      if (a.col(static_cast<int>(c))[r] != b.col(static_cast<int>(c))[r]) {
        ADD_FAILURE() << "column " << n << " differs at row " << r << ": " << a.col(static_cast<int>(c))[r]
                      << " vs " << b.col(static_cast<int>(c))[r];
        break;
      }
  }
}

}  // namespace ciid::test
