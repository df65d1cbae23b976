#include "dds_frontend.hpp"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "ciid/common/config_error.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/futex.hpp"
#include "ciid/transport/participant.hpp"

namespace ciid::sim {

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;

namespace {
// Lockstep topics are reliable (QoS class diagnostics): in strict alternation a lost sample would
// stall the pair. Same names as in real time, so tools still see them.
constexpr tr::TopicSpec kLockstepState{"ciid/state", tr::QosClass::diagnostics};
constexpr tr::TopicSpec kLockstepBase{"ciid/base_state", tr::QosClass::diagnostics};
constexpr tr::TopicSpec kLockstepCommand{"ciid/command", tr::QosClass::diagnostics};
constexpr std::int64_t kMaxSleepNs = 10'000'000;  // a stop request is seen within this

using ciid::transport::futex_wait;
using ciid::transport::futex_wake;
}  // namespace

struct DdsFrontend::Impl {
  Impl(const DdsFrontendOptions& o, std::uint32_t n_joints)
      : participant(participant_options(o)), command(participant, command_options(o, n_joints, &arrivals)) {}

  static tr::ParticipantOptions participant_options(const DdsFrontendOptions& o) {
    tr::ParticipantOptions p;
    p.domain = o.domain;
    p.profile_file = o.profile_file;
    p.ns = o.ns;
    p.name = "ciid-sim";
    return p;
  }
  static tr::SubscriberOptions<msg::MotorCommand> command_options(const DdsFrontendOptions& o,
                                                                  std::uint32_t nj,
                                                                  std::atomic<std::uint32_t>* arrivals) {
    tr::SubscriberOptions<msg::MotorCommand> s;
    s.limits.joints = nj;  // a command for another robot is rejected whole by the transport
    if (o.lockstep) {
      s.topic = kLockstepCommand;
      s.on_sample = [arrivals](const msg::MotorCommand&) {
        arrivals->fetch_add(1, std::memory_order_release);
        futex_wake(*arrivals);
      };
    }
    return s;
  }

  std::atomic<std::uint32_t> arrivals{0};  // futex word: bumped per accepted command (lockstep)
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
  tr::PublisherOptions sp, bp;
  if (o.lockstep) {
    sp.topic = kLockstepState;
    bp.topic = kLockstepBase;
  }
  d.state = std::make_unique<tr::Publisher<msg::RobotState>>(d.participant, sp);
  // Without joints over DDS (motors on CAN) the base state is the only state topic: it carries the
  // contacts and, in lockstep, the tick the daemon waits for, so a fixed base sends it too (the
  // identity pose).
  if ((d.floating || !o.joints) && o.base_state)
    d.base = std::make_unique<tr::Publisher<msg::BaseStateStamped>>(d.participant, bp);
  d.st.has_base(d.floating ? 1u : 0u);
  d.st.joints().n(static_cast<std::uint32_t>(joints_ ? nj : 0));
  // A fixed base is reported as the identity pose (the validator wants a unit quaternion).
  d.st.base().orientation()[3] = 1.0;
  d.bs.base().orientation()[3] = 1.0;
}

DdsFrontend::~DdsFrontend() = default;

void DdsFrontend::publish(const Eigen::VectorXd& q, const Eigen::VectorXd& v, const Eigen::VectorXd& tau,
                          std::int64_t now_ns, std::uint64_t tick) noexcept {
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
  d.st.tick(tick);
  // With CAN driving the joints the daemon takes only the base from DDS (rt/ciid/base_state).
  if (joints_ && !faults_.freeze_state) {
    d.st.header().seq(++d.seq);
    if (d.state->publish(d.st)) ++published_;
  }
  if (d.base && !faults_.freeze_base_state) {
    d.bs.base() = b;
    d.bs.header().stamp_ns(static_cast<std::uint64_t>(now_ns));
    d.bs.tick(tick);
    d.bs.header().seq(++d.base_seq);
    d.base->publish(d.bs);
  }
}

void DdsFrontend::set_contacts(const Simulator& sim) noexcept {
  msg::RobotState& st = impl_->st;
  msg::BaseStateStamped& bs = impl_->bs;
  const int n = std::min(sim.num_contacts(), static_cast<int>(msg::MAX_CONTACTS));
  // The impulses are of the last sub-step (h = dt / substeps), as the scenario harness reads them.
  const double h = sim.settings().dt / sim.settings().substeps;
  for (int i = 0; i < n; ++i) {
    const auto c = static_cast<std::size_t>(i);
    const Eigen::Vector3d f = sim.contact(i).frame * (sim.impulse(i) / h);
    for (int k = 0; k < 3; ++k) {
      st.measured_force()[c][static_cast<std::size_t>(k)] = f[k];
      bs.measured_force()[c][static_cast<std::size_t>(k)] = f[k];  // the same over CAN (base state)
    }
    st.measured_gap()[c] = sim.contact(i).gap;
    bs.measured_gap()[c] = sim.contact(i).gap;
  }
  st.n_measured_contacts(static_cast<std::uint32_t>(n));
  bs.n_measured_contacts(static_cast<std::uint32_t>(n));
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

bool DdsFrontend::wait_command(std::uint64_t tick, std::int64_t deadline_ns,
                               const std::atomic<bool>& stop) noexcept {
  Impl& d = *impl_;
  for (;;) {
    // The word is read before looking, so a command landing in between wakes the wait at once.
    const std::uint32_t seen = d.arrivals.load(std::memory_order_acquire);
    d.command.update();
    // A command for an earlier tick is one sent again while the daemon waited: already applied.
    if (d.command.has_sample() && d.command.latest().tick() == tick) return true;
    const auto now = static_cast<std::int64_t>(tr::monotonic_ns());
    if (now >= deadline_ns || stop.load(std::memory_order_relaxed)) return false;
    futex_wait(d.arrivals, seen, std::min(deadline_ns - now, kMaxSleepNs));
  }
}

void DdsFrontend::lockstep_torque(const Eigen::VectorXd& q, const Eigen::VectorXd& v,
                                  Eigen::VectorXd& tau) noexcept {
  Impl& d = *impl_;
  tau.setZero();
  if (!joints_ || !d.command.has_sample()) return;
  const msg::MotorCommand& c = d.command.latest();
  for (int k = 0; k < d.nj; ++k) {
    const auto s = static_cast<std::size_t>(k);
    tau(k) = c.kp()[s] * (c.q_des()[s] - q(d.qoff + k)) + c.kd()[s] * (c.v_des()[s] - v(d.voff + k)) +
             c.tau_ff()[s];
  }
}

bool DdsFrontend::command_active() noexcept {
  Impl& d = *impl_;
  if (!joints_) return false;
  d.command.update();
  return d.command.has_sample() && d.command.latest().mode() == msg::MODE_ACTIVATE;
}

std::uint32_t DdsFrontend::command_writers_matched() const noexcept { return impl_->command.matched(); }

}  // namespace ciid::sim
