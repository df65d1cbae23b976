#pragma once
// What the DdsIo tests share: a 3-joint robot's limits, the daemon's options for it, a fake peer's
// participant in the test's namespace, and the lockstep simulator's reliable topics.
#include <chrono>
#include <string>
#include <thread>

#include "ciid/daemon/dds_io.hpp"
#include "ciid/transport/participant.hpp"
#include "ciid/transport/types.hpp"

namespace ciid::test {

using namespace std::chrono_literals;

inline constexpr std::size_t kN = 3;

// Polls c every ms until it holds or timeout passes.
template <class Cond>
bool eventually(Cond c, std::chrono::milliseconds timeout = 5000ms) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (c()) return true;
    std::this_thread::sleep_for(1ms);
  }
  return c();
}

inline daemon::CommandLimits limits() {
  daemon::CommandLimits l;
  l.tau_max = 10;
  l.kp_max = 100;
  l.kd_max = 5;
  l.q_min = -2;
  l.q_max = 2;
  l.dq_max = 20;
  l.damping_kd = 0.7;
  return l;
}

inline transport::Participant fake_participant(const std::string& ns) {
  transport::ParticipantOptions po;
  po.ns = ns;
  po.name = "fake-peer";
  return transport::Participant(po);
}

inline daemon::DdsIoOptions options(const std::string& ns, bool lockstep, bool joint_io = true) {
  daemon::DdsIoOptions o;
  o.ns = ns;
  o.joints = kN;
  o.limits.assign(kN, limits());
  o.lockstep = lockstep;
  o.joint_io = joint_io;
  o.base_deadline_ns = 50'000'000;
  return o;
}

// The endpoints of a lockstep simulator (reliable; see DdsIo).
inline constexpr transport::TopicSpec kLockState{"ciid/state", transport::QosClass::diagnostics};
inline constexpr transport::TopicSpec kLockCommand{"ciid/command", transport::QosClass::diagnostics};

}  // namespace ciid::test
