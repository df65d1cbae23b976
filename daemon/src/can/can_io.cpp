#include "ciid/daemon/can_io.hpp"

#include <algorithm>
#include <chrono>
#include <limits>
#include <map>

#include "ciid/common/config_error.hpp"

namespace ciid::daemon {

namespace {
// Lockstep: longest wait for the replies of the previous tick (wall clock); see read(). Long while
// every motor answers (a stalled QEMU guest on a loaded host delayed a reply past 20 ms: that
// tick ran on a stale joint state and the run was no longer repeatable); short once one did not
// (a silent motor, e.g. an injected fault, then costs 20 ms a tick, not seconds).
constexpr std::int64_t kLockstepReplyWaitNs = 2'000'000'000;
constexpr std::int64_t kLockstepSilentReplyWaitNs = 20'000'000;

hw::Clock::time_point at(std::int64_t ns) noexcept {
  return hw::Clock::time_point(std::chrono::duration_cast<hw::Clock::duration>(std::chrono::nanoseconds(ns)));
}

hw::MotorModel model_of(const MotorConfig& m) {
  hw::MotorModel mm;
  mm.name = m.joint + "_motor";
  mm.protocol = hw::Protocol::mit;
  mm.ranges.position = {m.ranges.p_min, m.ranges.p_max};
  mm.ranges.velocity = {-m.ranges.v_max, m.ranges.v_max};
  mm.ranges.kp = {0.0, m.ranges.kp_max};
  mm.ranges.kd = {0.0, m.ranges.kd_max};
  mm.ranges.torque = {-m.ranges.t_max, m.ranges.t_max};
  mm.ranges.current = {-m.ranges.t_max, m.ranges.t_max};
  mm.reply_bytes = m.reply_bytes;
  return mm;
}

// Daemon motor order → MotorSystem order (configuration order, bus after bus).
std::vector<std::size_t> hw_index(const DaemonConfig& c) {
  std::vector<std::string> buses;
  for (const auto& m : c.motors)
    if (std::find(buses.begin(), buses.end(), m.bus) == buses.end()) buses.push_back(m.bus);
  std::vector<std::size_t> index(c.motors.size());
  std::size_t k = 0;
  for (const auto& b : buses)
    for (std::size_t i = 0; i < c.motors.size(); ++i)
      if (c.motors[i].bus == b) index[i] = k++;
  return index;
}
}  // namespace

int hw_fault_after_misses(const DaemonConfig& c) {
  // The daemon's fault monitor owns the silent motor (motor_silent after motor_silent_ticks): its
  // reaction damps every motor (zero feed-forward torque, joint damping only) for damping_time_s,
  // then disables them. ciid::hw's own latch sends zero torque to every motor until cleared, so
  // at the same threshold it turned that damping into zero torque. Its latch comes after the
  // daemon's whole reaction instead (detection, damping, one more detection time to disable): a
  // backstop for a daemon that kept commanding (e.g. safety.reactions.motor_silent: ignore).
  const std::int64_t silent = c.safety.thresholds.motor_silent_ticks;
  const std::int64_t n = 2 * silent + static_cast<std::int64_t>(c.safety.state_machine.damping_ticks);
  return static_cast<int>(std::clamp<std::int64_t>(n, 1, std::numeric_limits<int>::max()));
}

hw::HwConfig hw_config(const DaemonConfig& c) {
  hw::HwConfig h;
  h.source = c.file.string();
  h.loop_rate_hz = c.rate_hz;
  h.reply_timeout_s = static_cast<double>(c.can.reply_timeout_ns) * 1e-9;
  h.fault_after_misses = hw_fault_after_misses(c);
  for (const auto& m : c.motors) {
    auto it = std::find_if(h.buses.begin(), h.buses.end(),
                           [&](const hw::BusConfig& b) { return b.interface == m.bus; });
    if (it == h.buses.end()) {
      hw::BusConfig b;
      b.interface = m.bus;
      b.bitrate = c.can.bitrate;
      h.buses.push_back(b);
      it = h.buses.end() - 1;
    }
    hw::MotorConfig mc;
    mc.joint = m.joint;
    mc.can_id = m.can_id;
    mc.model = model_of(m);
    mc.map.direction = m.direction;
    mc.map.gear_ratio = m.gear_ratio;
    mc.map.zero_offset = m.offset;
    it->motors.push_back(mc);
  }
  hw::validate(h);
  return h;
}

CanIo::CanIo(const DaemonConfig& c)
    : CanIo(hw::make_motor_system(hw_config(c)), hw_index(c), c.can.reply_timeout_ns) {}

CanIo::CanIo(std::unique_ptr<hw::MotorSystem> sys, std::vector<std::size_t> index,
             std::int64_t reply_timeout_ns)
    : sys_(std::move(sys)), index_(std::move(index)), reply_timeout_ns_(reply_timeout_ns) {}

void CanIo::read(std::int64_t now_ns, RobotState& s) noexcept {
  now_ns_ = lockstep_ ? monotonic_now_ns() : now_ns;
  // Lockstep: the simulator answered these frames before it stepped, so they are normally queued
  // already; a loaded kernel may still be delivering them, and a reply taken one tick late would
  // make the run depend on timing. Wait longer (returns as soon as every motor answered).
  const std::int64_t lockstep_wait = all_replied_ ? kLockstepReplyWaitNs : kLockstepSilentReplyWaitNs;
  sys_->collect_replies(
      at(now_ns_ + (lockstep_ ? std::max(reply_timeout_ns_, lockstep_wait) : reply_timeout_ns_)));
  bool all = true;
  for (std::size_t i = 0; i < index_.size(); ++i) {
    const hw::JointState& st = sys_->state(index_[i]);
    s.replied[i] = st.fresh ? 1 : 0;
    all = all && st.fresh;
    if (st.fresh) {
      s.q[i] = st.q;
      s.dq[i] = st.qd;
      s.tau[i] = st.tau;
    }
  }
  // Joint state from CAN is as old as this tick when every motor answered.
  if (all) s.stamp_ns = now_ns;
  all_replied_ = all;
  s.bus_off = false;
  s.bus_error_passive = false;
  for (std::size_t b = 0; b < sys_->bus_count(); ++b) {
    const hw::BusErrorState e = sys_->bus_health(b).state;
    s.bus_off = s.bus_off || e == hw::BusErrorState::bus_off;
    s.bus_error_passive = s.bus_error_passive || e == hw::BusErrorState::error_passive;
  }
}

bool CanIo::hw_latched() const noexcept {
  // The system-wide latch (a motor silent past hw_fault_after_misses) or a bus-off bus's motors.
  if (sys_->lifecycle() == hw::Lifecycle::fault) return true;
  for (std::size_t i = 0; i < sys_->motor_count(); ++i)
    if (sys_->health(i).faulted) return true;
  return false;
}

void CanIo::write(std::span<const JointCommand> c, bool enable, Mode) noexcept {
  const auto deadline =
      lockstep_ ? at(monotonic_now_ns() + enable_timeout_ns_) : at(now_ns_ + reply_timeout_ns_);
  if (enable && !motors_on_) {
    if (sys_->enable(deadline) == hw::ExchangeStatus::all_fresh)
      motors_on_ = true;
    else
      ++enable_failures_;  // retried next tick; the silent motor shows up in the fault monitor
  } else if (!enable && motors_on_) {
    // Exit motor mode on every motor, whatever the driver layer's lifecycle (also after its own
    // fault latch, which only sends zero torque).
    sys_->disable(deadline);
    motors_on_ = false;
  }
  if (!enable && hw_latched()) {
    // The daemon's state machine holds the fault now (motors off until reset + activate); the
    // driver layer goes back to inactive so state keeps flowing, and a bus that stays bus-off
    // latches its motors again at the next exchange.
    sys_->clear_faults();
  }
  for (std::size_t i = 0; i < index_.size(); ++i) {
    const JointCommand z = enable ? c[i] : JointCommand{};
    sys_->set_command(index_[i], hw::JointCommand{z.q, z.dq, z.kp, z.kd, z.tau});
  }
  sys_->send_commands();
}

}  // namespace ciid::daemon
