// ciid-sim's DDS face sends the simulator's contacts with the base state too
// (BaseStateStamped.measured_*), so a daemon whose joints are on CAN traces them as the dds mode
// does from RobotState (docs/scenarios.md, "process lockstep over CAN"). In process: the Go2 of
// go2_drop.yaml falls onto the ground; once its feet touch, the two topics must carry the same
// contacts, equal to the simulator's (force = frame · impulse / sub-step). And a fixed-base arm
// with its joints off DDS (motors on CAN) still sends the base state: there it is the only state
// topic (the lockstep tick, the contacts), the identity pose.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <string>

#include "ciid/sim/scene.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/participant.hpp"
#include "ciid/transport/validate.hpp"
#include "dds_frontend.hpp"
#include "test_paths.hpp"

namespace {

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;
using namespace std::chrono_literals;

// The simulator's frontend and the peer are two participants in this process: intraprocess delivery
// off before either exists (transport::set_intraprocess_delivery: with it on, Fast DDS 2.9 can
// deadlock two participants' event threads, and the next endpoint deletion then hangs).
const bool kIntraprocessOff = (tr::set_intraprocess_delivery(false), true);

tr::ParticipantOptions peer(const std::string& ns) {
  tr::ParticipantOptions p;
  p.ns = ns;
  p.name = "frontend_base_contacts_test";
  return p;
}

ciid::sim::DdsFrontendOptions frontend(const std::string& ns, bool joints) {
  ciid::sim::DdsFrontendOptions o;
  o.ns = ns;
  o.joints = joints;
  o.base_state = true;
  return o;
}

// Publishes until the subscriber has a sample of `tick` (best effort: the first may precede the match).
template <class T>
bool publish_until(ciid::sim::DdsFrontend& f, const ciid::sim::Simulator& sim, const Eigen::VectorXd& tau,
                   tr::Subscriber<T>& sub, std::uint64_t tick, T& out) {
  const auto end = std::chrono::steady_clock::now() + 10s;
  while (std::chrono::steady_clock::now() < end) {
    f.publish(sim.q(), sim.v(), tau, static_cast<std::int64_t>(tr::monotonic_ns()), tick);
    std::this_thread::sleep_for(5ms);
    if (sub.read_latest(out) && out.tick() == tick) return true;
  }
  return false;
}

}  // namespace

TEST(FrontendBaseContacts, BaseStateCarriesTheSameContactsAsTheRobotState) {
  const std::string ns = "simbase" + std::to_string(getpid());
  const ciid::sim::Scene scene = ciid::sim::load_scene(ciid::test::config_path("scenes/go2_drop.yaml"));
  const std::unique_ptr<ciid::sim::Simulator> sim = ciid::sim::make_simulator(scene);
  const int nj = scene.model->nv - scene.model->joint_v_offset();
  const Eigen::VectorXd tau = Eigen::VectorXd::Zero(nj);
  // Fall (zero torque) until the feet carry load.
  int steps = 0;
  double fz = 0.0;
  for (; steps < 2000 && fz < 10.0; ++steps) {
    sim->set_torque(tau);
    ASSERT_NE(sim->step(), ciid::sim::StepStatus::kFailed);
    fz = 0.0;
    const double h = sim->settings().dt / sim->settings().substeps;
    for (int i = 0; i < sim->num_contacts(); ++i) fz += (sim->contact(i).frame * (sim->impulse(i) / h)).z();
  }
  ASSERT_GE(fz, 10.0) << "no load on the feet after " << steps << " steps";
  ASSERT_GT(sim->num_contacts(), 0);

  ciid::sim::DdsFrontend f(*scene.model, frontend(ns, true));
  tr::Participant p(peer(ns));
  tr::SubscriberOptions<msg::RobotState> so;
  so.limits.joints = static_cast<std::uint32_t>(nj);
  tr::Subscriber<msg::RobotState> state(p, so);
  tr::Subscriber<msg::BaseStateStamped> base(p);
  f.set_contacts(*sim);
  msg::RobotState rs{};
  msg::BaseStateStamped bs{};
  ASSERT_TRUE(publish_until(f, *sim, tau, state, 5, rs));
  ASSERT_TRUE(publish_until(f, *sim, tau, base, 5, bs));

  const int n = std::min(sim->num_contacts(), static_cast<int>(msg::MAX_CONTACTS));
  ASSERT_EQ(bs.n_measured_contacts(), static_cast<std::uint32_t>(n));
  ASSERT_EQ(rs.n_measured_contacts(), bs.n_measured_contacts());
  const double h = sim->settings().dt / sim->settings().substeps;
  double sum_z = 0.0;
  for (int i = 0; i < n; ++i) {
    const auto c = static_cast<std::size_t>(i);
    const Eigen::Vector3d fw = sim->contact(i).frame * (sim->impulse(i) / h);
    for (std::size_t k = 0; k < 3; ++k) {
      EXPECT_EQ(bs.measured_force()[c][k], rs.measured_force()[c][k]) << "contact " << i << " axis " << k;
      EXPECT_EQ(bs.measured_force()[c][k], fw[static_cast<Eigen::Index>(k)]);
    }
    EXPECT_EQ(bs.measured_gap()[c], sim->contact(i).gap);
    EXPECT_EQ(bs.measured_gap()[c], rs.measured_gap()[c]);
    sum_z += bs.measured_force()[c][2];
  }
  EXPECT_NEAR(sum_z, fz, 1e-9 * std::max(1.0, fz));
  // The base too: the simulator's floating-base pose.
  for (std::size_t k = 0; k < 3; ++k)
    EXPECT_EQ(bs.base().position()[k], sim->q()(static_cast<Eigen::Index>(k)));
  EXPECT_EQ(tr::validate(bs, tr::Limits{}), tr::Reject::none);
}

TEST(FrontendBaseContacts, FixedBaseWithJointsOnCanSendsTheBaseStateAsTheIdentity) {
  const std::string ns = "simfixed" + std::to_string(getpid());
  const ciid::sim::Scene scene = ciid::sim::load_scene(ciid::test::config_path("scenes/panda_rest.yaml"));
  ASSERT_FALSE(scene.model->floating_base);
  const std::unique_ptr<ciid::sim::Simulator> sim = ciid::sim::make_simulator(scene);
  const Eigen::VectorXd tau = Eigen::VectorXd::Zero(scene.model->nv);
  ciid::sim::DdsFrontend f(*scene.model, frontend(ns, false));
  tr::Participant p(peer(ns));
  tr::Subscriber<msg::BaseStateStamped> base(p);
  f.set_contacts(*sim);
  msg::BaseStateStamped bs{};
  ASSERT_TRUE(publish_until(f, *sim, tau, base, 3, bs)) << "no base state from a fixed-base robot on CAN";
  EXPECT_EQ(bs.base().orientation()[3], 1.0);
  EXPECT_EQ(bs.base().position()[2], 0.0);
  EXPECT_EQ(bs.n_measured_contacts(), static_cast<std::uint32_t>(sim->num_contacts()));
  EXPECT_EQ(tr::validate(bs, tr::Limits{}), tr::Reject::none);
}
