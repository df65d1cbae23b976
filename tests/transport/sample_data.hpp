#pragma once
// Deterministic, valid samples of every ciid_msgs type (shared by the tests and transport_peer):
// every used field gets a distinct value derived from seed, so an echo that drops or swaps a field
// fails the equality check.
#include <cmath>
#include <cstdint>
#include <string>

#include "ciid/transport/types.hpp"

namespace ciid::test {

namespace msg = ciid::transport::msg;

inline double val(std::uint64_t seed, int i) { return std::sin(0.37 * static_cast<double>(seed) + 0.11 * i); }

template <std::size_t N>
void fill_array(std::array<double, N>& a, std::uint64_t seed, int base) {
  for (std::size_t i = 0; i < N; ++i) a[i] = val(seed, base + static_cast<int>(i));
}
inline void fill_quat(std::array<double, 4>& q, std::uint64_t seed) {
  fill_array(q, seed, 900);
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  for (auto& x : q) x /= n;
}
inline void fill_header(msg::MsgHeader& h, std::uint64_t seq) {
  h.seq(seq);
  h.stamp_ns(1'000'000'000ull + seq);
}
inline void fill_base(msg::BaseState& b, std::uint64_t seed) {
  fill_array(b.position(), seed, 10);
  fill_quat(b.orientation(), seed);
  fill_array(b.linear_velocity(), seed, 20);
  fill_array(b.angular_velocity(), seed, 30);
}

inline void fill(msg::RobotState& s, std::uint64_t seq, std::uint32_t joints = 12) {
  fill_header(s.header(), seq);
  s.has_base(1);
  s.joints().n(joints);
  fill_array(s.joints().position(), seq, 100);
  fill_array(s.joints().velocity(), seq, 200);
  fill_array(s.joints().effort(), seq, 300);
  fill_base(s.base(), seq);
}
inline void fill(msg::BaseStateStamped& s, std::uint64_t seq) {
  fill_header(s.header(), seq);
  s.tick(seq + 7);
  fill_base(s.base(), seq);
  s.n_measured_contacts(4);
  for (std::size_t c = 0; c < msg::MAX_CONTACTS; ++c)
    fill_array(s.measured_force()[c], seq, 700 + 10 * static_cast<int>(c));
  fill_array(s.measured_gap(), seq, 800);
}
inline void fill(msg::MotorCommand& s, std::uint64_t seq, std::uint32_t joints = 12) {
  fill_header(s.header(), seq);
  s.n(joints);
  s.mode(msg::MODE_ACTIVATE);
  fill_array(s.tau_ff(), seq, 100);
  fill_array(s.q_des(), seq, 200);
  fill_array(s.v_des(), seq, 300);
  for (std::size_t i = 0; i < msg::MAX_JOINTS; ++i) {
    s.kp()[i] = 10.0 + std::abs(val(seq, 400 + static_cast<int>(i)));
    s.kd()[i] = 0.5 + std::abs(val(seq, 500 + static_cast<int>(i)));
  }
}
inline void fill(msg::TaskTargets& s, std::uint64_t seq, std::uint32_t n = 3) {
  fill_header(s.header(), seq);
  s.n(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    auto& t = s.tasks()[i];
    ciid::transport::set_name(t.name(), "task_" + std::to_string(i));
    t.kind(msg::TASK_FRAME_POSE);
    t.active(1);
    fill_array(t.position(), seq + i, 10);
    fill_quat(t.orientation(), seq + i);
    fill_array(t.linear_velocity(), seq + i, 20);
    fill_array(t.angular_velocity(), seq + i, 30);
    fill_array(t.force(), seq + i, 40);
    fill_array(t.joint_positions(), seq + i, 50);
    t.gains_override(1);
    t.kp(100.0 + i);
    t.kd(10.0 + i);
    t.weight(1.0 + i);
  }
}
inline void fill(msg::ModeRequest& s, std::uint64_t seq) {
  fill_header(s.header(), seq);
  s.mode(msg::MODE_HOLD);
  ciid::transport::set_name(s.source(), "test");
}
inline void fill(msg::Diagnostics& s, std::uint64_t seq) {
  fill_header(s.header(), seq);
  s.ticks(1000 * seq);
  s.overruns(seq);
  s.rate_hz(999.5);
  s.period_mean_us(1000.0 + val(seq, 1));
  s.wakeup_latency_p99_us(60.0 + val(seq, 2));
  s.solve_time_p50_us(40.0 + val(seq, 3));
  s.primal_residual(1e-9);
  s.mode(msg::MODE_ACTIVATE);
  s.n_contacts(4);
  for (int c = 0; c < 4; ++c) {
    s.contact_mode()[c] = msg::CONTACT_STICK;
    for (int k = 0; k < 3; ++k) s.contact_force()[c][k] = val(seq, 10 * c + k);
  }
}
inline void fill(msg::Trace& s, std::uint64_t seq) {
  fill_header(s.header(), seq);
  s.time(0.001 * static_cast<double>(seq));
  s.n_joints(12);
  s.n_tasks(2);
  s.n_contacts(4);
  fill_array(s.q(), seq, 100);
  fill_array(s.v(), seq, 200);
  fill_array(s.tau(), seq, 300);
  fill_base(s.base(), seq);
  for (int t = 0; t < 2; ++t) {
    s.task_kind()[t] = msg::TASK_BASE_POSE;
    fill_array(s.task_target()[t], seq, 400 + 10 * t);
    fill_array(s.task_measured()[t], seq, 500 + 10 * t);
  }
  for (int c = 0; c < 4; ++c) {
    s.contact_mode()[c] = msg::CONTACT_SLIDE;
    s.measured_force_valid()[c] = 1;
    fill_array(s.contact_impulse()[c], seq, 600 + 10 * c);
    fill_array(s.measured_force()[c], seq, 700 + 10 * c);
  }
  s.primal_residual(1e-8);
  s.dual_residual(2e-8);
  s.complementarity(3e-9);
  s.solve_time_us(42.0);
  s.tick_duration_us(80.0);
  s.wakeup_latency_us(60.0);
  s.solver_status(0);
  s.inner_iterations(7);
  s.outer_iterations(3);
}

}  // namespace ciid::test
