#include "ciid/transport/validate.hpp"

#include <cmath>
#include <cstring>

namespace ciid::transport {

const char* reject_name(Reject r) noexcept {
  switch (r) {
    case Reject::none:
      return "none";
    case Reject::bad_size:
      return "bad_size";
    case Reject::non_finite:
      return "non_finite";
    case Reject::out_of_range:
      return "out_of_range";
    case Reject::bad_name:
      return "bad_name";
    case Reject::bad_enum:
      return "bad_enum";
  }
  return "unknown";
}

namespace {

// First failure wins; checks run in the order sizes, enums, finiteness, ranges so the reason is
// the most basic one.
template <std::size_t N>
bool finite(const std::array<double, N>& a, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(a[i])) return false;
  return true;
}
template <std::size_t N>
bool within(const std::array<double, N>& a, std::size_t n, double lo, double hi) noexcept {
  for (std::size_t i = 0; i < n; ++i)
    if (a[i] < lo || a[i] > hi) return false;
  return true;
}
template <std::size_t N>
bool within_abs(const std::array<double, N>& a, std::size_t n, double bound) noexcept {
  return within(a, n, -bound, bound);
}
bool unit_quaternion(const std::array<double, 4>& q, double tol) noexcept {
  const double norm = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  return std::abs(norm - 1.0) <= tol;
}
bool terminated(const std::array<std::uint8_t, msg::NAME_LEN>& name) noexcept {
  return std::memchr(name.data(), 0, name.size()) != nullptr;
}
bool joints_ok(std::uint32_t n, const Limits& l) noexcept {
  return n <= msg::MAX_JOINTS && (l.joints == 0 || n == l.joints);
}
bool flag_ok(std::uint32_t f) noexcept { return f <= 1; }

Reject check_base(const msg::BaseState& b, const Limits& l) noexcept {
  if (!finite(b.position(), 3) || !finite(b.orientation(), 4) || !finite(b.linear_velocity(), 3) ||
      !finite(b.angular_velocity(), 3))
    return Reject::non_finite;
  if (!within_abs(b.position(), 3, l.max_abs_position) ||
      !unit_quaternion(b.orientation(), l.quaternion_norm_tolerance) ||
      !within_abs(b.linear_velocity(), 3, l.max_abs_velocity) ||
      !within_abs(b.angular_velocity(), 3, l.max_abs_velocity))
    return Reject::out_of_range;
  return Reject::none;
}

}  // namespace

Reject validate(const msg::RobotState& s, const Limits& l) noexcept {
  const auto& j = s.joints();
  if (!joints_ok(j.n(), l)) return Reject::bad_size;
  if (!flag_ok(s.has_base())) return Reject::bad_enum;
  if (!finite(j.position(), j.n()) || !finite(j.velocity(), j.n()) || !finite(j.effort(), j.n()))
    return Reject::non_finite;
  if (!within_abs(j.position(), j.n(), l.max_abs_position) ||
      !within_abs(j.velocity(), j.n(), l.max_abs_velocity) ||
      !within_abs(j.effort(), j.n(), l.max_abs_effort))
    return Reject::out_of_range;
  return s.has_base() ? check_base(s.base(), l) : Reject::none;
}

Reject validate(const msg::BaseStateStamped& s, const Limits& l) noexcept {
  const std::uint32_t n = s.n_measured_contacts();
  if (n > msg::MAX_CONTACTS) return Reject::bad_size;
  for (std::uint32_t c = 0; c < n; ++c)
    if (!finite(s.measured_force()[c], 3) || !std::isfinite(s.measured_gap()[c])) return Reject::non_finite;
  return check_base(s.base(), l);
}

Reject validate(const msg::MotorCommand& s, const Limits& l) noexcept {
  const std::uint32_t n = s.n();
  if (!joints_ok(n, l)) return Reject::bad_size;
  if (s.mode() > msg::MODE_FAULT) return Reject::bad_enum;
  if (!finite(s.tau_ff(), n) || !finite(s.q_des(), n) || !finite(s.v_des(), n) || !finite(s.kp(), n) ||
      !finite(s.kd(), n))
    return Reject::non_finite;
  if (!within_abs(s.tau_ff(), n, l.max_abs_effort) || !within_abs(s.q_des(), n, l.max_abs_position) ||
      !within_abs(s.v_des(), n, l.max_abs_velocity) || !within(s.kp(), n, 0.0, l.max_kp) ||
      !within(s.kd(), n, 0.0, l.max_kd))
    return Reject::out_of_range;
  return Reject::none;
}

Reject validate(const msg::TaskTargets& s, const Limits& l) noexcept {
  if (s.n() > msg::MAX_TASKS) return Reject::bad_size;
  for (std::uint32_t i = 0; i < s.n(); ++i) {
    const auto& t = s.tasks()[i];
    if (!terminated(t.name())) return Reject::bad_name;
    if (t.name()[0] == 0) return Reject::bad_name;
    if (t.kind() == msg::TASK_NONE || t.kind() > msg::TASK_ANGULAR_MOMENTUM || !flag_ok(t.active()) ||
        !flag_ok(t.gains_override()))
      return Reject::bad_enum;
    if (!finite(t.position(), 3) || !finite(t.orientation(), 4) || !finite(t.linear_velocity(), 3) ||
        !finite(t.angular_velocity(), 3) || !finite(t.force(), 3) ||
        !finite(t.joint_positions(), msg::MAX_JOINTS) || !std::isfinite(t.kp()) || !std::isfinite(t.kd()) ||
        !std::isfinite(t.weight()))
      return Reject::non_finite;
    const bool oriented = t.kind() == msg::TASK_FRAME_ORIENTATION || t.kind() == msg::TASK_FRAME_POSE ||
                          t.kind() == msg::TASK_BASE_POSE;
    if (oriented && !unit_quaternion(t.orientation(), l.quaternion_norm_tolerance))
      return Reject::out_of_range;
    if (!within_abs(t.position(), 3, l.max_abs_position) ||
        !within_abs(t.linear_velocity(), 3, l.max_abs_velocity) ||
        !within_abs(t.angular_velocity(), 3, l.max_abs_velocity) ||
        !within_abs(t.force(), 3, l.max_abs_force) ||
        !within_abs(t.joint_positions(), msg::MAX_JOINTS, l.max_abs_position))
      return Reject::out_of_range;
    if (t.gains_override() && (t.kp() < 0 || t.kp() > l.max_kp || t.kd() < 0 || t.kd() > l.max_kd ||
                               t.weight() < 0 || t.weight() > l.max_weight))
      return Reject::out_of_range;
  }
  return Reject::none;
}

Reject validate(const msg::ModeRequest& s, const Limits&) noexcept {
  if (s.mode() < msg::MODE_ACTIVATE || s.mode() > msg::MODE_RESET) return Reject::bad_enum;
  if (!terminated(s.source())) return Reject::bad_name;
  return Reject::none;
}

Reject validate(const msg::Diagnostics& s, const Limits&) noexcept {
  if (s.n_contacts() > msg::MAX_CONTACTS) return Reject::bad_size;
  if (s.mode() > msg::MODE_FAULT) return Reject::bad_enum;
  for (std::uint32_t i = 0; i < s.n_contacts(); ++i)
    if (s.contact_mode()[i] > msg::CONTACT_SLIDE) return Reject::bad_enum;
  return Reject::none;
}

Reject validate(const msg::Trace& s, const Limits& l) noexcept {
  if (!joints_ok(s.n_joints(), l) || s.n_tasks() > msg::MAX_TASKS || s.n_contacts() > msg::MAX_CONTACTS)
    return Reject::bad_size;
  if (s.mode() > msg::MODE_FAULT) return Reject::bad_enum;
  for (std::uint32_t i = 0; i < s.n_tasks(); ++i)
    if (s.task_kind()[i] > msg::TASK_ANGULAR_MOMENTUM) return Reject::bad_enum;
  for (std::uint32_t i = 0; i < s.n_contacts(); ++i)
    if (s.contact_mode()[i] > msg::CONTACT_SLIDE || s.measured_force_valid()[i] > 1) return Reject::bad_enum;
  return Reject::none;
}

}  // namespace ciid::transport
