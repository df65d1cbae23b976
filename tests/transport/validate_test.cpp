// validate(): a valid sample of each type passes; each fault is rejected with its own reason.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "ciid/transport/validate.hpp"
#include "sample_data.hpp"

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using tr::Reject;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

TEST(Validate, FilledSamplesOfEveryTypeAreValid) {
  const tr::Limits l;
  msg::RobotState s;
  ciid::test::fill(s, 1);
  EXPECT_EQ(tr::validate(s, l), Reject::none);
  msg::BaseStateStamped b;
  ciid::test::fill(b, 1);
  EXPECT_EQ(tr::validate(b, l), Reject::none);
  msg::MotorCommand c;
  ciid::test::fill(c, 1);
  EXPECT_EQ(tr::validate(c, l), Reject::none);
  msg::TaskTargets t;
  ciid::test::fill(t, 1);
  EXPECT_EQ(tr::validate(t, l), Reject::none);
  msg::ModeRequest m;
  ciid::test::fill(m, 1);
  EXPECT_EQ(tr::validate(m, l), Reject::none);
  msg::Diagnostics d;
  ciid::test::fill(d, 1);
  EXPECT_EQ(tr::validate(d, l), Reject::none);
  msg::Trace tr_;
  ciid::test::fill(tr_, 1);
  EXPECT_EQ(tr::validate(tr_, l), Reject::none);
}

TEST(Validate, RobotStateFaults) {
  tr::Limits l;
  l.joints = 12;
  msg::RobotState s;
  auto fresh = [&] { ciid::test::fill(s, 3); };
  fresh();
  s.joints().n(33);
  EXPECT_EQ(tr::validate(s, l), Reject::bad_size);
  fresh();
  s.joints().n(7);  // not the configured robot
  EXPECT_EQ(tr::validate(s, l), Reject::bad_size);
  fresh();
  s.joints().velocity()[11] = kNaN;
  EXPECT_EQ(tr::validate(s, l), Reject::non_finite);
  fresh();
  s.joints().velocity()[12] = kNaN;  // beyond n: unused, ignored
  EXPECT_EQ(tr::validate(s, l), Reject::none);
  fresh();
  s.base().position()[2] = kInf;
  EXPECT_EQ(tr::validate(s, l), Reject::non_finite);
  fresh();
  s.base().orientation()[3] *= 1.1;  // not a unit quaternion
  EXPECT_EQ(tr::validate(s, l), Reject::out_of_range);
  fresh();
  s.has_base(0);
  s.base().orientation()[3] = kNaN;  // base not used on a fixed-base robot
  EXPECT_EQ(tr::validate(s, l), Reject::none);
  fresh();
  s.has_base(2);
  EXPECT_EQ(tr::validate(s, l), Reject::bad_enum);
  fresh();
  s.joints().effort()[0] = 2 * l.max_abs_effort;
  EXPECT_EQ(tr::validate(s, l), Reject::out_of_range);
}

// The measured contacts a base-state source sends with the base (ciid-sim over CAN): bounded count,
// finite values in the used entries, the rest ignored.
TEST(Validate, BaseStateStampedContacts) {
  const tr::Limits l;
  msg::BaseStateStamped b;
  auto fresh = [&] { ciid::test::fill(b, 4); };
  fresh();
  EXPECT_EQ(tr::validate(b, l), Reject::none);
  b.n_measured_contacts(msg::MAX_CONTACTS + 1);
  EXPECT_EQ(tr::validate(b, l), Reject::bad_size);
  fresh();
  b.n_measured_contacts(msg::MAX_CONTACTS);
  EXPECT_EQ(tr::validate(b, l), Reject::none);
  fresh();
  b.measured_force()[3][2] = kNaN;  // entry 3 of 4 used
  EXPECT_EQ(tr::validate(b, l), Reject::non_finite);
  fresh();
  b.measured_gap()[0] = kInf;
  EXPECT_EQ(tr::validate(b, l), Reject::non_finite);
  fresh();
  b.measured_force()[4][0] = kNaN;  // beyond n: unused, ignored
  b.measured_gap()[15] = kNaN;
  EXPECT_EQ(tr::validate(b, l), Reject::none);
  fresh();
  b.base().orientation()[3] *= 1.1;  // the base is still checked
  EXPECT_EQ(tr::validate(b, l), Reject::out_of_range);
}

TEST(Validate, MotorCommandGainsAndTorques) {
  tr::Limits l;
  l.max_kp = 200;
  l.max_kd = 10;
  l.max_abs_effort = 50;
  msg::MotorCommand c;
  auto fresh = [&] { ciid::test::fill(c, 5); };
  fresh();
  EXPECT_EQ(tr::validate(c, l), Reject::none);
  c.kp()[2] = -1;
  EXPECT_EQ(tr::validate(c, l), Reject::out_of_range);
  fresh();
  c.kp()[2] = 201;
  EXPECT_EQ(tr::validate(c, l), Reject::out_of_range);
  fresh();
  c.kd()[0] = 10.5;
  EXPECT_EQ(tr::validate(c, l), Reject::out_of_range);
  fresh();
  c.tau_ff()[3] = -51;
  EXPECT_EQ(tr::validate(c, l), Reject::out_of_range);
  fresh();
  c.q_des()[1] = kNaN;
  EXPECT_EQ(tr::validate(c, l), Reject::non_finite);
  fresh();
  c.mode(99);
  EXPECT_EQ(tr::validate(c, l), Reject::bad_enum);
  fresh();
  c.n(40);
  EXPECT_EQ(tr::validate(c, l), Reject::bad_size);
}

TEST(Validate, TaskTargetsNamesKindsAndGains) {
  const tr::Limits l;
  msg::TaskTargets t;
  auto fresh = [&] { ciid::test::fill(t, 9); };
  fresh();
  t.n(17);
  EXPECT_EQ(tr::validate(t, l), Reject::bad_size);
  fresh();
  t.tasks()[1].name().fill('x');  // no terminator
  EXPECT_EQ(tr::validate(t, l), Reject::bad_name);
  fresh();
  tr::set_name(t.tasks()[0].name(), "");
  EXPECT_EQ(tr::validate(t, l), Reject::bad_name);
  fresh();
  t.tasks()[2].kind(42);
  EXPECT_EQ(tr::validate(t, l), Reject::bad_enum);
  fresh();
  t.tasks()[2].kind(msg::TASK_CONTACT_VELOCITY);  // weight only
  EXPECT_EQ(tr::validate(t, l), Reject::none);
  t.tasks()[2].kind(msg::TASK_ANGULAR_MOMENTUM);  // the last kind
  EXPECT_EQ(tr::validate(t, l), Reject::none);
  t.tasks()[2].kind(msg::TASK_ANGULAR_MOMENTUM + 1);
  EXPECT_EQ(tr::validate(t, l), Reject::bad_enum);
  fresh();
  t.tasks()[2].force()[1] = kNaN;
  EXPECT_EQ(tr::validate(t, l), Reject::non_finite);
  fresh();
  t.tasks()[0].kp(-5);
  EXPECT_EQ(tr::validate(t, l), Reject::out_of_range);
  fresh();
  t.tasks()[0].gains_override(0);
  t.tasks()[0].kp(-5);  // ignored unless the override is on
  EXPECT_EQ(tr::validate(t, l), Reject::none);
  fresh();
  t.tasks()[0].orientation() = {0, 0, 0, 0};
  EXPECT_EQ(tr::validate(t, l), Reject::out_of_range);
}

TEST(Validate, ModeDiagnosticsAndTraceEnums) {
  const tr::Limits l;
  msg::ModeRequest m;
  ciid::test::fill(m, 1);
  m.mode(msg::MODE_FAULT);  // reported only, never requested
  EXPECT_EQ(tr::validate(m, l), Reject::bad_enum);
  m.mode(msg::MODE_NONE);
  EXPECT_EQ(tr::validate(m, l), Reject::bad_enum);
  m.mode(msg::MODE_ESTOP);
  EXPECT_EQ(tr::validate(m, l), Reject::none);
  m.source().fill(1);
  EXPECT_EQ(tr::validate(m, l), Reject::bad_name);

  msg::Diagnostics d;
  ciid::test::fill(d, 1);
  d.contact_mode()[3] = 9;
  EXPECT_EQ(tr::validate(d, l), Reject::bad_enum);
  d.contact_mode()[3] = msg::CONTACT_BREAK;
  d.primal_residual(kNaN);  // statistics may be "not available"
  EXPECT_EQ(tr::validate(d, l), Reject::none);
  d.n_contacts(17);
  EXPECT_EQ(tr::validate(d, l), Reject::bad_size);

  msg::Trace t;
  ciid::test::fill(t, 1);
  t.measured_force_valid()[0] = 0;
  t.measured_force()[0] = {kNaN, kNaN, kNaN};
  EXPECT_EQ(tr::validate(t, l), Reject::none);
  t.n_tasks(20);
  EXPECT_EQ(tr::validate(t, l), Reject::bad_size);
}
