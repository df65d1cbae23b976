#pragma once
// The sanding metrics every run between ciidd and ciid-sim must meet (over DDS or over vcan): the
// simulator's force came back to the daemon's trace, tracked to within 1 N of the 20 N target and
// of the controller's prediction, the pad landed, slid while moving and stuck at rest.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

namespace ciid::test {

inline void expect_sanding_metrics(const nlohmann::json& m) {
  EXPECT_LT(m["force_rms"]["value"].get<double>(), 1.0);
  EXPECT_LT(m["force_prediction_rms"]["value"].get<double>(), 1.0);
  EXPECT_GT(m["touchdown_force_peak"]["value"].get<double>(), 15.0);
  EXPECT_GE(m["slide_fraction"]["value"].get<double>(), 0.9);
  EXPECT_GE(m["stick_fraction"]["value"].get<double>(), 0.9);
}

}  // namespace ciid::test
