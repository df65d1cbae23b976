// The fault schedule of ciid-sim (ciid/sim/fault.hpp) on the host: parsing and its errors, --set
// on the list, activation windows, the stream faults the DDS face reads, the per-frame draws, and
// push faults measured on the physics (momentum change = applied impulse). The CAN faults on real
// sockets are in fault_can_test.cpp (vcan, QEMU guest).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/sim/fault.hpp"
#include "ciid/sim/scene.hpp"
#include "test_paths.hpp"

namespace {

using ciid::sim::FaultSpec;
using ciid::sim::FaultType;

ciid::sim::Scene scene(const std::string& name, const std::vector<std::string>& overrides = {}) {
  return ciid::sim::load_scene(ciid::test::config_path("scenes/" + name), overrides);
}

// The ConfigError message of loading `name` with `overrides` ("" if none was thrown).
std::string error_of(const std::string& name, const std::vector<std::string>& overrides) {
  try {
    scene(name, overrides);
  } catch (const ciid::ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(SimFaults, ParsesEveryTypeWithItsOptions) {
  const auto sc = scene("panda_rest.yaml",
                        {"faults=[{type: motor_silent, target: panda_joint4, at: 1.0, duration: 0.5},"
                         " {type: drop_frames, target: vcan0, rate: 0.25, frames: commands, at: 2},"
                         " {type: corrupt_frames, target: all, corruption: bad_data, rate: 0.5, seed: 7},"
                         " {type: bus_off, target: vcan2, at: 3, duration: 0.1},"
                         " {type: error_passive, target: vcan1, at: 4, duration: 0.2},"
                         " {type: push, target: panda_link7, force: [0, 0, -10], torque: [1, 0, 0], at: 5,"
                         " duration: 0.3},"
                         " {type: freeze_state, at: 6, duration: 0.05},"
                         " {type: non_finite, target: panda_joint2, at: 7, duration: 0.01}]"});
  ASSERT_EQ(sc.faults.size(), 8u);
  const FaultSpec& s = sc.faults[0];
  EXPECT_EQ(s.type, FaultType::kMotorSilent);
  EXPECT_EQ(s.target, "panda_joint4");
  EXPECT_EQ(s.joint, 3);
  EXPECT_EQ(s.at, 1.0);
  EXPECT_EQ(s.duration, 0.5);
  EXPECT_EQ(sc.faults[1].rate, 0.25);
  EXPECT_EQ(sc.faults[1].frames, ciid::sim::FrameKind::kCommands);
  EXPECT_TRUE(std::isinf(sc.faults[1].duration)) << "no duration: until the end";
  EXPECT_EQ(sc.faults[2].corruption, ciid::sim::Corruption::kBadData);
  EXPECT_EQ(sc.faults[2].seed, 7u);
  EXPECT_NE(sc.faults[1].seed, sc.faults[3].seed) << "default seeds differ per entry";
  EXPECT_EQ(sc.faults[3].type, FaultType::kBusOff);
  EXPECT_EQ(sc.faults[4].type, FaultType::kErrorPassive);
  EXPECT_EQ(sc.faults[6].type, FaultType::kFreezeState);
  EXPECT_EQ(sc.faults[7].joint, 1);
  // The push fault reaches the physics as a push.
  ASSERT_EQ(sc.pushes.size(), 1u);
  EXPECT_EQ(sc.pushes[0].start, 5.0);
  EXPECT_EQ(sc.pushes[0].duration, 0.3);
  EXPECT_EQ(sc.pushes[0].force, Eigen::Vector3d(0, 0, -10));
  EXPECT_EQ(sc.pushes[0].torque, Eigen::Vector3d(1, 0, 0));
}

TEST(SimFaults, SetIndexesTheListByNumber) {
  const auto sc =
      scene("panda_rest.yaml", {"faults=[{type: freeze_state, at: 1}, {type: freeze_state, at: 2}]",
                                "faults.1.at=2.5", "faults.0.duration=0.25"});
  ASSERT_EQ(sc.faults.size(), 2u);
  EXPECT_EQ(sc.faults[0].at, 1.0);
  EXPECT_EQ(sc.faults[0].duration, 0.25);
  EXPECT_EQ(sc.faults[1].at, 2.5);
  EXPECT_NE(
      error_of("panda_rest.yaml", {"faults=[{type: freeze_state}]", "faults.3.at=1"}).find("faults.3.at"),
      std::string::npos);
}

TEST(SimFaults, ErrorsNameFileAndKey) {
  struct Case {
    std::string set, key, reason;
  };
  const Case cases[] = {
      {"faults=[{type: nope, target: x}]", "faults[0].type", "unknown fault 'nope'"},
      {"faults=[{type: motor_silent}]", "faults[0].target", "missing"},
      {"faults=[{target: x}]", "faults[0].type", "missing"},
      {"faults=[{type: freeze_state, target: x}]", "faults[0].target", "takes no target"},
      {"faults=[{type: drop_frames, target: vcan0, rate: 1.5}]", "faults[0].rate", "[0, 1]"},
      {"faults=[{type: motor_silent, target: j, rate: 0.5}]", "faults[0].rate", "only drop_frames"},
      {"faults=[{type: drop_frames, target: vcan0, frames: all}]", "faults[0].frames", "commands or replies"},
      {"faults=[{type: corrupt_frames, target: vcan0, corruption: flip}]", "faults[0].corruption",
       "bad_length"},
      {"faults=[{type: freeze_state, at: -1}]", "faults[0].at", ">= 0"},
      {"faults=[{type: freeze_state, duration: 0}]", "faults[0].duration", "> 0"},
      {"faults=[{type: push, target: panda_link7, force: [1, 0, 0]}]", "faults[0].duration", "finite"},
      {"faults=[{type: push, target: nolink, duration: 1}]", "faults[0].target", "no link named nolink"},
      {"faults=[{type: push, target: panda_link7, force: [1, 0], duration: 1}]", "faults[0].force",
       "3 numbers"},
      {"faults=[{type: non_finite, target: nojoint}]", "faults[0].target", "no 1-DoF joint"},
      {"faults=[{type: freeze_state, when: 1}]", "faults[0].when", "unknown key"},
      {"faults={type: freeze_state}", "faults", "a list"},
  };
  for (const Case& c : cases) {
    const std::string e = error_of("panda_rest.yaml", {c.set});
    EXPECT_NE(e.find("panda_rest.yaml"), std::string::npos) << c.set << " -> " << e;
    EXPECT_NE(e.find(c.key), std::string::npos) << c.set << " -> " << e;
    EXPECT_NE(e.find(c.reason), std::string::npos) << c.set << " -> " << e;
  }
}

TEST(SimFaults, InterfacesMustCarryTheFault) {
  const auto sc = scene("panda_rest.yaml", {"faults=[{type: freeze_state}, {type: motor_silent, target: all},"
                                            " {type: freeze_base_state}]"});
  auto message = [&](bool can, bool joints, bool base) -> std::string {
    try {
      ciid::sim::check_fault_interfaces(sc.faults, can, joints, base, "s.yaml");
    } catch (const ciid::ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_EQ(message(true, true, true), "");
  EXPECT_NE(message(false, true, true).find("faults[1].type: motor_silent needs the CAN interface"),
            std::string::npos);
  EXPECT_NE(message(true, false, true).find("faults[0].type: freeze_state needs the DDS joint state"),
            std::string::npos);
  EXPECT_NE(message(true, true, false).find("faults[2].type: freeze_base_state needs the DDS base state"),
            std::string::npos);
}

TEST(SimFaults, ActiveOnHalfOpenWindowAndStreamFaultsFollowIt) {
  const auto sc =
      scene("panda_rest.yaml", {"faults=[{type: freeze_state, at: 0.5, duration: 0.25},"
                                " {type: non_finite, target: panda_joint6, at: 0.6, duration: 0.1}]"});
  const FaultSpec& f = sc.faults[0];
  EXPECT_FALSE(f.active(0.4999));
  EXPECT_TRUE(f.active(0.5));
  EXPECT_TRUE(f.active(0.7499));
  EXPECT_FALSE(f.active(0.75));
  ciid::test::start_counting_allocations();
  const auto s0 = ciid::sim::stream_faults(sc.faults, 0.1);
  const auto s1 = ciid::sim::stream_faults(sc.faults, 0.55);
  const auto s2 = ciid::sim::stream_faults(sc.faults, 0.65);
  const auto s3 = ciid::sim::stream_faults(sc.faults, 0.8);
  EXPECT_EQ(ciid::test::stop_counting_allocations(), 0u);
  EXPECT_FALSE(s0.freeze_state);
  EXPECT_EQ(s0.nan_joint, -1);
  EXPECT_TRUE(s1.freeze_state);
  EXPECT_EQ(s1.nan_joint, -1);
  EXPECT_TRUE(s2.freeze_state);
  EXPECT_EQ(s2.nan_joint, 5);
  EXPECT_FALSE(s3.freeze_state);
  EXPECT_EQ(s3.nan_joint, -1);
  EXPECT_FALSE(s2.freeze_base_state);
}

TEST(SimFaults, DrawsAreDeterministicAndHaveTheirRate) {
  // Same seed, same sequence (a lockstep run drops the same frames every time).
  ciid::sim::FaultRng a{42}, b{42}, c{43};
  int same = 0, differ = 0;
  for (int i = 0; i < 1000; ++i) {
    const auto x = a.next(), y = b.next(), z = c.next();
    same += x == y;
    differ += x != z;
  }
  EXPECT_EQ(same, 1000);
  EXPECT_EQ(differ, 1000);
  // Frequency within 5 standard deviations of the rate.
  for (double p : {0.01, 0.25, 0.5, 0.9}) {
    ciid::sim::FaultRng r{7};
    const int n = 200000;
    int hits = 0;
    for (int i = 0; i < n; ++i) hits += r.bernoulli(p);
    const double sd = std::sqrt(n * p * (1 - p));
    EXPECT_NEAR(hits, n * p, 5 * sd) << p;
  }
  ciid::sim::FaultRng r{1};
  int always = 0, never = 0;
  for (int i = 0; i < 1000; ++i) {
    always += r.bernoulli(1.0);
    never += r.bernoulli(0.0);
  }
  EXPECT_EQ(always, 1000);
  EXPECT_EQ(never, 0);
}

// Momentum of a 1 kg ball (no gravity, no ground) before, during-free and after one push fault.
struct PushRun {
  Eigen::Matrix<double, 6, 1> before, at_start, after;
};
PushRun push_ball(const std::string& wrench) {
  auto sc = scene("ball_drop.yaml", {"sim.gravity=[0, 0, 0]", "faults=[{type: push, target: ball, " + wrench +
                                                                  ", at: 0.1, duration: 0.2}]"});
  sc.root.remove("environment");
  auto sim = ciid::sim::make_simulator(sc);
  PushRun r;
  r.before = sim->momentum();
  for (int k = 0; k < 100; ++k) sim->step();
  r.at_start = sim->momentum();
  for (int k = 0; k < 300; ++k) sim->step();
  r.after = sim->momentum();
  return r;
}

TEST(SimFaults, PushFaultChangesMomentumByItsImpulse) {
  // Only the push acts: a force F for d changes the linear momentum by F·d, a pure torque τ the
  // angular one by τ·d and the linear one not at all. Exact up to round-off for one body started at
  // rest (one push per run: a spinning, moving ball would add the scheme's O(h) Coriolis error).
  const PushRun f = push_ball("force: [3, -2, 1]");
  EXPECT_LT((f.at_start - f.before).norm(), 1e-14) << "nothing before the fault's time";
  EXPECT_LT((f.after.head<3>() - f.before.head<3>() - Eigen::Vector3d(3, -2, 1) * 0.2).norm(), 1e-12);
  const PushRun t = push_ball("torque: [0.05, 0, -0.1]");
  EXPECT_LT((t.after.head<3>() - t.before.head<3>()).norm(), 1e-12)
      << "a pure torque leaves the linear momentum";
  EXPECT_LT((t.after.tail<3>() - t.before.tail<3>() - Eigen::Vector3d(0.05, 0, -0.1) * 0.2).norm(), 1e-12);
}

}  // namespace
