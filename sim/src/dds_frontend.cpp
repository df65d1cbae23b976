#include "dds_frontend.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ciid/common/config_error.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"

namespace ciid::sim {

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;

struct DdsFrontend::Impl {
  Impl(const DdsFrontendOptions& o, std::uint32_t n_joints)
      : participant(participant_options(o)), command(participant, command_options(n_joints)) {}

  static tr::ParticipantOptions participant_options(const DdsFrontendOptions& o) {
    tr::ParticipantOptions p;
    p.domain = o.domain;
    p.profile_file = o.profile_file;
    p.ns = o.ns;
    p.name = "ciid-sim";
    return p;
  }
  static tr::SubscriberOptions<msg::MotorCommand> command_options(std::uint32_t nj) {
    tr::SubscriberOptions<msg::MotorCommand> s;
    s.limits.joints = nj;  // a command for another robot is rejected whole by the transport
    return s;
  }

  tr::Participant participant;
  tr::Subscriber<msg::MotorCommand> command;
  std::unique_ptr<tr::Publisher<msg::RobotState>> state;
  std::unique_ptr<tr::Publisher<msg::BaseStateStamped>> base;
  msg::RobotState st{};
  msg::BaseStateStamped bs{};
  std::uint64_t seq = 0, base_seq = 0;
  std::int64_t timeout_ns = 0;
  int nj = 0, qoff = 0, voff = 0;
  bool floating = false;
};

DdsFrontend::DdsFrontend(const dynamics::Model& model, const DdsFrontendOptions& o) : joints_(o.joints) {
  const int nj = model.nv - model.joint_v_offset();
  if (nj > static_cast<int>(msg::MAX_JOINTS))
    throw ConfigError("", "interfaces.dds", "the robot has more joints than a RobotState holds");
  if (!(o.command_timeout > 0.0) || !std::isfinite(o.command_timeout))
    throw ConfigError("", "interfaces.dds.command_timeout", "must be > 0 s");
  impl_ = std::make_unique<Impl>(o, static_cast<std::uint32_t>(nj));
  Impl& d = *impl_;
  d.nj = nj;
  d.qoff = model.joint_q_offset();
  d.voff = model.joint_v_offset();
  d.floating = model.floating_base;
  d.timeout_ns = static_cast<std::int64_t>(std::llround(o.command_timeout * 1e9));
  d.state = std::make_unique<tr::Publisher<msg::RobotState>>(d.participant);
  if (d.floating && o.base_state)
    d.base = std::make_unique<tr::Publisher<msg::BaseStateStamped>>(d.participant);
  d.st.has_base(d.floating ? 1u : 0u);
  d.st.joints().n(static_cast<std::uint32_t>(joints_ ? nj : 0));
  // A fixed base is reported as the identity pose (the validator wants a unit quaternion).
  d.st.base().orientation()[3] = 1.0;
  d.bs.base().orientation()[3] = 1.0;
}

DdsFrontend::~DdsFrontend() = default;

void DdsFrontend::publish(const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& tau,
                          std::int64_t now_ns) noexcept {
  Impl& d = *impl_;
  msg::BaseState& b = d.st.base();
  if (d.floating) {
    for (int i = 0; i < 3; ++i) {
      b.position()[static_cast<std::size_t>(i)] = q(i);
      b.linear_velocity()[static_cast<std::size_t>(i)] = v(i);
      b.angular_velocity()[static_cast<std::size_t>(i)] = v(3 + i);
    }
    for (int i = 0; i < 4; ++i) b.orientation()[static_cast<std::size_t>(i)] = q(3 + i);
  }
  if (joints_) {
    auto& j = d.st.joints();
    for (int k = 0; k < d.nj; ++k) {
      const auto s = static_cast<std::size_t>(k);
      j.position()[s] = q(d.qoff + k);
      j.velocity()[s] = v(d.voff + k);
      j.effort()[s] = tau(k);
    }
    if (faults_.nan_joint >= 0 && faults_.nan_joint < d.nj)
      j.position()[static_cast<std::size_t>(faults_.nan_joint)] = std::numeric_limits<double>::quiet_NaN();
  }
  d.st.header().stamp_ns(static_cast<std::uint64_t>(now_ns));
  // With CAN driving the joints the daemon takes only the base from DDS (rt/ciid/base_state).
  if (joints_ && !faults_.freeze_state) {
    d.st.header().seq(++d.seq);
    if (d.state->publish(d.st)) ++published_;
  }
  if (d.base && !faults_.freeze_base_state) {
    d.bs.base() = b;
    d.bs.header().stamp_ns(static_cast<std::uint64_t>(now_ns));
    d.bs.header().seq(++d.base_seq);
    d.base->publish(d.bs);
  }
}

bool DdsFrontend::command_torque(const Eigen::VectorXd& q, const Eigen::VectorXd& v, std::int64_t now_ns,
                                 Eigen::VectorXd& tau) noexcept {
  Impl& d = *impl_;
  tau.setZero();
  if (!joints_) return false;
  d.command.update();
  if (!d.command.has_sample()) return false;
  // Age from the local receipt time (same CLOCK_MONOTONIC), so the writer's clock does not matter.
  if (now_ns - static_cast<std::int64_t>(d.command.last_accept_ns()) > d.timeout_ns) return false;
  const msg::MotorCommand& c = d.command.latest();
  for (int k = 0; k < d.nj; ++k) {
    const auto s = static_cast<std::size_t>(k);
    tau(k) = c.kp()[s] * (c.q_des()[s] - q(d.qoff + k)) + c.kd()[s] * (c.v_des()[s] - v(d.voff + k)) +
             c.tau_ff()[s];
  }
  return true;  // the simulator saturates at the effort limits
}

}  // namespace ciid::sim
