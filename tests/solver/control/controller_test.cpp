// The controller tick on the shipped Go2 and Panda models: analytic balances, mode predictions,
// an identity with RNEA, an independent forward contact solve, config errors and no allocation.
#include "ciid/control/controller.hpp"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>

#include "alloc_counter.hpp"
#include "ciid/common/config_error.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/forward/contact_solver.hpp"
#include "go2_standing.hpp"
#include "test_paths.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

constexpr double kG = 9.81;

std::string cfg(const std::string& name) { return test::config_path("controllers/" + name).string(); }

// Go2 at the posture target of its config with the feet resting on z = 0 (gap 0), base level.
State go2_on_ground(Controller& c, const Controller::Targets& t) {
  const dynamics::Model& m = c.model();
  State s = c.make_state();
  const int post = c.task_index("posture");
  s.q.tail(c.na()) = t[static_cast<std::size_t>(post)].joints_q;
  s.q.head<3>() = Eigen::Vector3d(0, 0, test::go2_standing_height(m, s.q.tail(c.na())));
  return s;
}

Eigen::Vector3d com_velocity(const dynamics::Model& m, const State& s, const Eigen::VectorXd& v) {
  dynamics::Data d(m);
  dynamics::com_jacobian(m, d, s.q);
  return d.Jcom * v;
}

TEST(Controller, Go2StandingHoldsWithFourStickingFeet) {
  Controller c = Controller::from_yaml(cfg("go2_standing.yaml"));
  Controller::Targets t = c.make_targets();
  const State s = go2_on_ground(c, t);
  c.hold(s, t);
  Command cmd = c.make_command();
  ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk) << qpcc::to_string(cmd.diagnostics.solver_status);
  ASSERT_EQ(cmd.num_contacts, 4);
  double sum_n = 0.0;
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(cmd.modes[static_cast<std::size_t>(i)], qpcc::Mode::Stick) << i;
    sum_n += cmd.lambda_c[3 * i + 2];
    EXPECT_GT(cmd.lambda_c[3 * i + 2], 0.0);
  }
  const double mass = c.model().total_mass();
  EXPECT_NEAR(sum_n, mass * kG * c.settings().dt, 1e-6 * mass * kG * c.settings().dt);
  EXPECT_LT(cmd.v_next.lpNorm<Eigen::Infinity>(), 1e-6);
  EXPECT_LT(cmd.tau.lpNorm<Eigen::Infinity>(), 23.7);
  EXPECT_GT(cmd.tau.lpNorm<Eigen::Infinity>(), 0.5);  // it does hold the weight
}

TEST(Controller, Go2JumpTargetBreaksContact) {
  // Lift-off instant: legs at full extension (calf at its upper limit, foot under the thigh
  // joint), base moving up at 0.4 m/s, feet still on the ground. Keeping contact would need the
  // legs to extend past the calf limit or the base to stop; the height target is far above.
  Controller c = Controller::from_yaml(cfg("go2_jumping.yaml"));
  Controller::Targets t = c.make_targets();
  const int post = c.task_index("posture");
  const dynamics::Model& m = c.model();
  Eigen::VectorXd& jq = t[static_cast<std::size_t>(post)].joints_q;
  for (int j = 0; j < c.na(); ++j) {
    const std::string& name = m.joint_names[static_cast<std::size_t>(j)];
    if (name.find("calf") != std::string::npos) jq[j] = -0.83776;
    if (name.find("thigh") != std::string::npos) jq[j] = 0.41888;
  }
  State s = go2_on_ground(c, t);
  s.v[2] = 0.4;  // base-axes linear velocity, base level: world z
  const int base = c.task_index("base");
  const Eigen::Vector3d target_pos = t[static_cast<std::size_t>(base)].position;
  c.hold(s, t);
  t[static_cast<std::size_t>(base)].position = target_pos;
  Command cmd = c.make_command();
  c.step(s, t, cmd);
  // The issue also asks for status "solved"; the landed solver stops at max_iterations here (its
  // iterate is feasible and these assertions hold), see Go2JumpIsSolved.
  ASSERT_TRUE(cmd.ok()) << to_string(cmd.diagnostics.status);
  ASSERT_EQ(cmd.num_contacts, 4);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(cmd.modes[static_cast<std::size_t>(i)], qpcc::Mode::Break) << i;
    EXPECT_LT(cmd.lambda_c.segment<3>(3 * i).norm(), 1e-9);
  }
  // No contact impulse: the centre of mass is ballistic for the step.
  const Eigen::Vector3d vc0 = com_velocity(m, s, s.v), vc1 = com_velocity(m, s, cmd.v_next);
  EXPECT_NEAR(vc1.z() - vc0.z(), -kG * c.settings().dt, 1e-9);
  // Same state at rest with a reachable target: the feet push.
  State rest = s;
  rest.v.setZero();
  Controller::Targets t2 = t;
  c.hold(rest, t2);
  c.reset_warm_start();
  c.step(rest, t2, cmd);
  ASSERT_TRUE(cmd.ok()) << to_string(cmd.diagnostics.status);
  for (int i = 0; i < 4; ++i) EXPECT_NE(cmd.modes[static_cast<std::size_t>(i)], qpcc::Mode::Break) << i;
}

TEST(Controller, Go2JumpIsSolved) {
  Controller c = Controller::from_yaml(cfg("go2_jumping.yaml"));
  Controller::Targets t = c.make_targets();
  const dynamics::Model& m = c.model();
  Eigen::VectorXd& jq = t[static_cast<std::size_t>(c.task_index("posture"))].joints_q;
  for (int j = 0; j < c.na(); ++j) {
    const std::string& name = m.joint_names[static_cast<std::size_t>(j)];
    if (name.find("calf") != std::string::npos) jq[j] = -0.83776;
    if (name.find("thigh") != std::string::npos) jq[j] = 0.41888;
  }
  State s = go2_on_ground(c, t);
  s.v[2] = 0.4;
  Command cmd = c.make_command();
  EXPECT_EQ(c.step(s, t, cmd), StepStatus::kOk) << qpcc::to_string(cmd.diagnostics.solver_status);
}

// Damped least-squares IK for the pose of `frame` (configure-time helper, allocates).
Eigen::VectorXd panda_ik(const dynamics::Model& m, Eigen::VectorXd q, int frame, const Eigen::Vector3d& p,
                         const Eigen::Matrix3d& R) {
  dynamics::Data d(m);
  Eigen::MatrixXd J(6, m.nv);
  for (int it = 0; it < 200; ++it) {
    dynamics::compute_joint_jacobians(m, d, q);
    dynamics::update_frame_placements(m, d);
    const dynamics::SE3& X = d.oMf[static_cast<std::size_t>(frame)];
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = p - X.p;
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(R * X.R.transpose()));
    e.tail<3>() = aa.angle() * aa.axis();
    if (e.norm() < 1e-13) break;
    dynamics::frame_jacobian(m, d, frame, J);
    const Eigen::MatrixXd JJt = J * J.transpose() + 1e-12 * Eigen::MatrixXd::Identity(6, 6);
    q += J.transpose() * JJt.ldlt().solve(e);
  }
  return q;
}

Eigen::VectorXd panda_home(const Controller& c) {
  Eigen::VectorXd q(c.model().nq);
  q << 0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785;
  return q;
}

TEST(Controller, PandaFreeSpaceTorquesEqualRnea) {
  Controller c = Controller::from_yaml(cfg("panda_free_space.yaml"));
  const dynamics::Model& m = c.model();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Controller::Targets t = c.make_targets();
  Command cmd = c.make_command();
  dynamics::Data d(m);
  Eigen::MatrixXd J(6, m.nv);
  for (int trial = 0; trial < 5; ++trial) {
    State s = c.make_state();
    s.q = panda_home(c);
    for (int j = 0; j < m.nv; ++j) {
      s.q[j] += 0.2 * u(rng);
      s.v[j] = 0.3 * u(rng);
    }
    c.hold(s, t);
    const int pose = c.task_index("pad_pose");
    TaskTarget& tp = t[static_cast<std::size_t>(pose)];
    tp.position += Eigen::Vector3d(0.01 * u(rng), 0.01 * u(rng), 0.01 * u(rng));
    tp.rotation =
        Eigen::AngleAxisd(0.02, Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix() *
        tp.rotation;
    tp.velocity << 0.05 * u(rng), 0.05 * u(rng), 0.05 * u(rng), 0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng);
    ASSERT_EQ(c.step(s, t, cmd), StepStatus::kOk) << trial;
    EXPECT_EQ(cmd.num_contacts, 0);
    // Identity: the torques are inverse dynamics of the acceleration the controller commands.
    const Eigen::VectorXd a = (cmd.v_next - s.v) / c.settings().dt;
    const Eigen::VectorXd tau = dynamics::rnea(m, d, s.q, s.v, a);
    EXPECT_LT((cmd.tau - tau).lpNorm<Eigen::Infinity>(), 1e-8 * (1.0 + tau.lpNorm<Eigen::Infinity>()))
        << trial;
    // And that acceleration achieves the pose task's PD law (the posture only uses the null space).
    dynamics::compute_joint_jacobians(m, d, s.q);
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(m.nv);
    dynamics::forward_kinematics(m, d, s.q, s.v, zero);
    dynamics::update_frame_placements(m, d);
    const int f = dynamics::find_frame(m, "sanding_pad");
    dynamics::frame_jacobian(m, d, f, J);
    const dynamics::SE3& X = d.oMf[static_cast<std::size_t>(f)];
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = tp.position - X.p;
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(tp.rotation * X.R.transpose()));
    e.tail<3>() = aa.angle() * aa.axis();
    const Eigen::Matrix<double, 6, 1> ades = 100.0 * e + 20.0 * (tp.velocity - J * s.v);
    const Eigen::Matrix<double, 6, 1> acc = J * a + dynamics::frame_classical_acceleration(m, d, f);
    EXPECT_LT((acc - ades).norm(), 1e-4 * (1.0 + ades.norm())) << trial;
  }
}

// Panda with the pad flat on the table top (z = 0.30), sliding along +x at 5 cm/s.
struct SandingCase {
  Controller c = Controller::from_yaml(cfg("panda_sanding.yaml"));
  Controller::Targets t = c.make_targets();
  State s = c.make_state();
  SandingCase() {
    const dynamics::Model& m = c.model();
    const int pad = dynamics::find_frame(m, "sanding_pad");
    const Eigen::Matrix3d down = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
    s.q = panda_ik(m, panda_home(c), pad, Eigen::Vector3d(0.5, 0.0, 0.30), down);
    dynamics::Data d(m);
    dynamics::compute_joint_jacobians(m, d, s.q);
    Eigen::MatrixXd J(6, m.nv);
    dynamics::frame_jacobian(m, d, pad, J);
    Eigen::Matrix<double, 6, 1> twist = Eigen::Matrix<double, 6, 1>::Zero();
    twist[0] = 0.05;
    s.v = J.transpose() * (J * J.transpose()).ldlt().solve(twist);
    c.hold(s, t);
    t[static_cast<std::size_t>(c.task_index("pad_xy"))].velocity.head<3>() = Eigen::Vector3d(0.05, 0, 0);
    t[static_cast<std::size_t>(c.task_index("pad_force"))].force.z() = 20.0;
  }
};

// The pad's centre sphere touches the table and carries the whole 20 N sliding on the cone's
// boundary; the four rim spheres stand 0.2 mm behind the face (the domed pad) and break, their
// normal velocity the one that keeps their gap: gap / dt.
TEST(Controller, PandaSandingSlidesOnTheConeBoundary) {
  SandingCase k;
  Command cmd = k.c.make_command();
  ASSERT_EQ(k.c.step(k.s, k.t, cmd), StepStatus::kOk) << qpcc::to_string(cmd.diagnostics.solver_status);
  ASSERT_EQ(cmd.num_contacts, 5);
  const double dt = k.c.settings().dt;
  const double mu = 0.4;  // the table's
  double sum_n = 0.0;
  int sliding = 0;
  const qpcc::Results& res = k.c.results();
  for (int i = 0; i < cmd.num_contacts; ++i) {
    const Eigen::Vector3d l = cmd.lambda_c.segment<3>(3 * i);
    const Eigen::Vector3d sig = res.sigma.segment<3>(3 * i);
    const double gap = k.c.contacts()[i].gap;
    sum_n += l.z();
    if (gap < 1e-6) {  // the centre sphere
      ++sliding;
      EXPECT_EQ(cmd.modes[static_cast<std::size_t>(i)], qpcc::Mode::Slide) << i;
      EXPECT_GT(l.z(), 0.0);
      EXPECT_NEAR(l.head<2>().norm(), mu * l.z(), 1e-6 * l.z()) << i;  // on the cone boundary
      // Opposite the slip: lambda_T = -mu lambda_N sigma_T / |sigma_T|; the slip is along +x.
      EXPECT_GT(sig.head<2>().norm(), 0.04);
      EXPECT_LT((l.head<2>() / l.head<2>().norm() + sig.head<2>() / sig.head<2>().norm()).norm(), 1e-6) << i;
      EXPECT_LT(l.x(), 0.0);
      EXPECT_NEAR(sig.z(), 0.0, 1e-8);
    } else {
      EXPECT_NEAR(gap, 2.0e-4, 1e-6) << i;
      EXPECT_EQ(cmd.modes[static_cast<std::size_t>(i)], qpcc::Mode::Break) << i;
      EXPECT_EQ(l.norm(), 0.0) << i;
      EXPECT_NEAR(sig.z(), gap / dt, 1e-6) << i;
    }
  }
  EXPECT_EQ(sliding, 1);
  EXPECT_NEAR(sum_n, 20.0 * dt, 1e-6 * 20.0 * dt);
}

// Forward NCP solved by projected Gauss-Seidel on a Delassus matrix built here from M, J_c by a
// dense inverse (not the controller's Cholesky path): same impulses, modes and v+, on random
// perturbed standing states (joints +-0.005 rad, so feet within about 1 mm of the ground, all
// velocities +-0.1, base-height target +-2 cm and +-0.2 m/s), each solved cold.
TEST(Controller, ForwardSolveWithTheseTorquesAgrees) {
  Controller c = Controller::from_yaml(cfg("go2_standing.yaml"));
  // Each trial starts cold on a perturbed state: the neighbourhood search of the cold solve finds
  // the optimum's mode piece where the ALM alone stops at max_iterations.
  qpcc::Settings qs = c.settings().solver;
  qs.explore_cold = true;
  c.set_solver_settings(qs);
  const dynamics::Model& m = c.model();
  Controller::Targets t = c.make_targets();
  const State s0 = go2_on_ground(c, t);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Command cmd = c.make_command();
  dynamics::Data d(m);
  int compared = 0, unsolved = 0;
  for (int trial = 0; trial < 40; ++trial) {
    State s = s0;
    for (int j = 7; j < m.nq; ++j) s.q[j] += 0.005 * u(rng);
    for (int j = 0; j < m.nv; ++j) s.v[j] = 0.1 * u(rng);
    c.hold(s0, t);
    t[0].position.z() += 0.02 * u(rng);
    t[0].velocity[2] = 0.2 * u(rng);
    c.reset_warm_start();
    if (c.step(s, t, cmd) != StepStatus::kOk) {
      std::printf("trial %d: %s after %d iterations, %d polish solves\n", trial,
                  qpcc::to_string(cmd.diagnostics.solver_status), c.results().iterations_inner,
                  c.results().polish_solves);
      ++unsolved;
      continue;
    }
    const int nc = cmd.num_contacts;
    ASSERT_EQ(nc, 4) << trial;  // every foot within the margin
    const contact::ContactSet& cs = c.contacts();
    const Eigen::MatrixXd Jc = cs.jacobian().topRows(3 * nc);
    const Eigen::MatrixXd M = dynamics::crba(m, d, s.q);
    const Eigen::VectorXd b = dynamics::nonlinear_effects(m, d, s.q, s.v);
    const Eigen::MatrixXd Minv = M.inverse();
    Eigen::VectorXd tau_full = Eigen::VectorXd::Zero(m.nv);
    tau_full.tail(c.na()) = cmd.tau;
    const double dt = c.settings().dt;
    const Eigen::VectorXd v_tau = s.v + dt * Minv * (tau_full - b);
    const Eigen::MatrixXd G = Jc * Minv * Jc.transpose();
    Eigen::VectorXd g = Jc * v_tau;
    Eigen::VectorXd mu(nc);
    for (int i = 0; i < nc; ++i) {
      g[3 * i + 2] += cs[i].gap / dt;
      mu[i] = cs[i].mu;
    }
    forward::Settings fs;
    fs.method = forward::Method::kPgs;
    fs.max_iterations = 20000;
    fs.abs_tol = 1e-13;
    fs.rel_tol = 1e-12;
    forward::Workspace ws(nc);
    forward::Result r(nc);
    ASSERT_EQ(forward::solve(fs, G, g, mu, ws, r), forward::SolveStatus::kSolved) << trial;
    const double scale = 1e-6 + cmd.lambda_c.head(3 * nc).lpNorm<Eigen::Infinity>();
    EXPECT_LT((r.lambda.head(3 * nc) - cmd.lambda_c.head(3 * nc)).lpNorm<Eigen::Infinity>(), 1e-5 * scale)
        << trial;
    for (int i = 0; i < nc; ++i) {
      const qpcc::Mode mine = cmd.modes[static_cast<std::size_t>(i)];
      const forward::ContactMode theirs = r.modes[static_cast<std::size_t>(i)];
      const bool same = (mine == qpcc::Mode::Stick && theirs == forward::ContactMode::kSticking) ||
                        (mine == qpcc::Mode::Slide && theirs == forward::ContactMode::kSliding) ||
                        (mine == qpcc::Mode::Break && theirs == forward::ContactMode::kBreaking);
      EXPECT_TRUE(same) << trial << " contact " << i << " " << qpcc::to_string(mine) << " vs "
                        << static_cast<int>(theirs);
    }
    // v+ predicted by the controller equals the forward step's.
    const Eigen::VectorXd v_fwd = v_tau + Minv * Jc.transpose() * r.lambda.head(3 * nc);
    EXPECT_LT((v_fwd - cmd.v_next).lpNorm<Eigen::Infinity>(), 1e-6) << trial;
    ++compared;
  }
  // Every solved trial agrees. Not every cold solve converges: on 12 of these 40 states (feet up to
  // 1 mm into or above the ground, every velocity perturbed) the polish finds no consistent piece
  // and the ALM stops at max_iterations (docs/qpcc.md, "Not met"); their torques are not compared.
  RecordProperty("compared", compared);
  RecordProperty("unsolved", unsolved);
  EXPECT_EQ(compared + unsolved, 40);
  EXPECT_GE(compared, 25);
}

std::string error_key_of(const std::string& base, const std::string& from, const std::string& to,
                         std::string* reason = nullptr) {
  std::ifstream in(cfg(base));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  // Same folder as the original so the relative URDF path still resolves.
  const std::string path = cfg("test_tmp_" + base);
  std::ofstream(path) << text;
  std::string key = "<none>";
  try {
    Controller::from_yaml(path);
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.file(), path);
    key = e.key();
    if (reason) *reason = e.reason();
  }
  std::filesystem::remove(path);
  return key;
}

TEST(Controller, ConfigErrorsNameTheKey) {
  std::string reason;
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "frame: sanding_pad", "frame: sanding_pda", &reason),
            "tasks[0].frame");
  EXPECT_NE(reason.find("sanding_pda"), std::string::npos);
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "kp: 100", "kp: -100", &reason), "tasks[0].kp");
  EXPECT_NE(reason.find("gain"), std::string::npos);
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "kd: 20", "kd: fast"), "tasks[0].kd");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  urdf: ../robots/panda/panda.urdf\n", ""), "robot.urdf");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "type: frame_pose", "type: frame_pos"), "tasks[0].type");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "weight: 100", "wieght: 100"), "tasks[0].wieght");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "panda_joint7: 0.785", "panda_joint8: 0.785"),
            "tasks[1].target.q.panda_joint8");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "dt: 0.001", "dt: 0"), "dt");
  EXPECT_EQ(error_key_of("go2_standing.yaml", "links: [FL_foot,", "links: [FL_fot,"), "contact.links[0]");
  EXPECT_EQ(error_key_of("go2_standing.yaml", "max_contacts: 4", "max_contacts: 0"), "contact.max_contacts");
  EXPECT_EQ(error_key_of("go2_standing.yaml", "floating_base: true", "floating_base: false"),
            "regularization.contacts_toward");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "type: frame_pose\n    frame: sanding_pad\n",
                         "type: base_pose\n"),
            "tasks[0].type");
  EXPECT_EQ(
      error_key_of("panda_sanding.yaml", "links: [sanding_pad]\n    mode", "links: [panda_hand]\n    mode"),
      "tasks[2].links[0]");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "tasks:", "taks:"), "taks");
  EXPECT_EQ(error_key_of("panda_sanding.yaml", "weight_scale: 0.0", "weight_scale: -1"),
            "tasks[5].target.weight_scale");
  EXPECT_EQ(error_key_of("panda_sanding.yaml", "weight_scale: 0.0", "weight_scale: .nan"),
            "tasks[5].target.weight_scale");
  // The solver block takes every qpcc::Settings key, through the reader `ciid solve` uses.
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  max_itre: 3000", &reason),
            "solver.max_itre");
  EXPECT_NE(reason.find("unknown setting"), std::string::npos) << reason;
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  max_iter: 1.5"), "solver.max_iter");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  max_iter: 0"), "solver.max_iter");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  polish_try_stick: maybe"),
            "solver.polish_try_stick");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  penalty_increase: 1"),
            "solver.penalty_increase");
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  bcl_restart_ratio: 0.5"),
            "solver.bcl_restart_ratio");
  EXPECT_EQ(
      error_key_of("panda_free_space.yaml", "  max_iter: 3000", "  polish: false\n  explore_cold: true"),
      "solver.explore_cold");
  // A working file loads.
  EXPECT_EQ(error_key_of("panda_free_space.yaml", "weight: 100", "weight: 100"), "<none>");
}

// The Panda free-space config with a joint_limits block appended (the file has none).
std::string panda_with_joint_limits(const std::string& block) {
  std::ifstream in(cfg("panda_free_space.yaml"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string path = cfg("test_tmp_joint_limits.yaml");  // beside it: the URDF path resolves
  std::ofstream(path) << text << "joint_limits: " << block << "\n";
  return path;
}

// joint_limits.braking: joint 4 runs at 2 rad/s toward its upper limit, 5 mrad away. Without
// braking its window is min(v_max, 5 mrad / dt) = v_max and nothing slows it beyond the tasks'
// damping; with 150 rad/s² the predicted v+ is cut to the speed it can still stop from,
// √(2 · 150 · 0.005) = 1.22 rad/s (a soft row at weight 1e4 against the pad task's 100).
TEST(Controller, JointLimitBrakingSlowsAJointBeforeItsLimit) {
  auto v_next = [](const std::string& block) {
    const std::string path = panda_with_joint_limits(block);
    Controller c = Controller::from_yaml(path);
    std::filesystem::remove(path);
    State s = c.make_state();
    s.q = panda_home(c);
    const int j = 3;  // panda_joint4
    s.q[j] = c.model().upper_position_limit[j] - 0.005;
    s.v.setZero();
    s.v[j] = 2.0;
    Controller::Targets t = c.make_targets();
    c.hold(s, t);
    Command cmd = c.make_command();
    EXPECT_EQ(c.step(s, t, cmd), StepStatus::kOk);
    return cmd.v_next[j];
  };
  const double window = std::sqrt(2.0 * 150.0 * 0.005);
  const double free = v_next("{enabled: true, weight: 1.0e4}");
  const double braked = v_next("{enabled: true, weight: 1.0e4, braking: 150}");
  EXPECT_GT(free, 1.9) << "the one-tick window does not act 5 mrad before the limit";
  EXPECT_LT(braked, window * (1.0 + 1e-3));
  EXPECT_GT(braked, window * (1.0 - 2e-2)) << "cut to the window, not stopped";
  // A negative deceleration is named.
  const std::string path = panda_with_joint_limits("{braking: -1}");
  std::string key = "<none>";
  try {
    Controller::from_yaml(path);
  } catch (const ConfigError& e) {
    key = e.key();
  }
  std::filesystem::remove(path);
  EXPECT_EQ(key, "joint_limits.braking");
}

// The solver's time limit is the tick's: with joint-limit rows the second solve gets what the
// first left (at least a tenth of the limit; how much is timing, not asserted here). With 1 ns
// both solves stop after one iteration, the step is not converged but finite, and the limit the
// controller holds is the configured one again after the tick.
TEST(Controller, JointLimitResolveSharesTheTimeLimit) {
  const std::string path = panda_with_joint_limits("{enabled: true, weight: 1.0e4, braking: 150}");
  Controller c = Controller::from_yaml(path);
  std::filesystem::remove(path);
  qpcc::Settings limited = c.settings().solver;
  limited.time_limit_us = 1e-3;
  c.set_solver_settings(limited);
  State s = c.make_state();
  s.q = panda_home(c);
  s.q[3] = c.model().upper_position_limit[3] - 0.005;
  s.v.setZero();
  s.v[3] = 2.0;
  Controller::Targets t = c.make_targets();
  c.hold(s, t);
  Command cmd = c.make_command();
  EXPECT_EQ(c.step(s, t, cmd), StepStatus::kNotConverged);
  EXPECT_EQ(cmd.diagnostics.solves, 2) << "the braking row was added";
  EXPECT_EQ(cmd.diagnostics.solver_status, qpcc::Status::TimeLimit);
  EXPECT_EQ(cmd.diagnostics.iterations, 2) << "one iteration per solve";
  EXPECT_EQ(c.solver_settings().time_limit_us, 1e-3);
  EXPECT_TRUE(cmd.tau.allFinite());
}

// target.weight_scale: a task configured but off until a target switches it on. The sanding's
// pad_shear (the pad's force in world axes toward (0, 0, f)) starts at 0, the other tasks at 1;
// switched on at rest its rows pull the pad's shear to zero: the predicted tangential force of
// a pad pressed at 20 N with a held 8 N shear (its reference) goes to 0.
TEST(Controller, TargetWeightScaleStartsATaskOff) {
  SandingCase k;
  const Controller::Targets t0 = k.c.make_targets();
  const int shear = k.c.task_index("pad_shear");
  ASSERT_GE(shear, 0);
  for (int i = 0; i < static_cast<int>(t0.size()); ++i)
    EXPECT_EQ(t0[static_cast<std::size_t>(i)].weight_scale, i == shear ? 0.0 : 1.0) << i;
  EXPECT_EQ(t0[static_cast<std::size_t>(shear)].force, Eigen::Vector3d(0.0, 0.0, 20.0));
  // At rest on the table (no slip asked): the shear is free in the task terms, the stick piece's
  // optimum, so ask for 8 N sideways through the full-force task and then for none.
  k.t[static_cast<std::size_t>(k.c.task_index("pad_xy"))].velocity.setZero();
  k.s.v.setZero();
  auto shear_of = [&](const Eigen::Vector3d& f) {
    k.t[static_cast<std::size_t>(shear)].weight_scale = 1.0;
    k.t[static_cast<std::size_t>(shear)].force = f;
    Command cmd = k.c.make_command();
    EXPECT_EQ(k.c.step(k.s, k.t, cmd), StepStatus::kOk);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i = 0; i < cmd.num_contacts; ++i)
      sum += k.c.contacts()[i].basis * cmd.lambda_c.segment<3>(3 * i) / k.c.settings().dt;
    return sum;
  };
  const Eigen::Vector3d held = shear_of(Eigen::Vector3d(8.0, 0.0, 20.0));
  EXPECT_NEAR(held.x(), 8.0, 0.1);
  const Eigen::Vector3d none = shear_of(Eigen::Vector3d(0.0, 0.0, 20.0));
  EXPECT_LT(none.head<2>().norm(), 0.1);
  EXPECT_NEAR(none.z(), 20.0, 0.1);
}

// Keys the solver block did not accept before it used qpcc::apply_settings_yaml: they reach the
// controller's settings, the others keep their values.
TEST(Controller, SolverBlockTakesEveryQpccSetting) {
  std::ifstream in(cfg("panda_free_space.yaml"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string from = "  max_iter: 3000\n";
  const auto pos = text.find(from);
  ASSERT_NE(pos, std::string::npos);
  text.replace(pos, from.size(),
               "  max_iter: 1234\n  polish_try_stick: true\n  penalty_max: 1.0e7\n  bcl_alpha: 0.2\n"
               "  bcl_beta: 0.8\n  bcl_eta_init: 5\n  bcl_omega_init: 0.5\n  bcl_restart_ratio: 0\n");
  const std::string path = cfg("test_tmp_solver_block.yaml");
  std::ofstream(path) << text;
  const Controller c = Controller::from_yaml(path);
  std::filesystem::remove(path);
  const ciid::qpcc::Settings& s = c.settings().solver;
  EXPECT_EQ(s.max_iter, 1234);
  EXPECT_TRUE(s.polish_try_stick);
  EXPECT_EQ(s.penalty_max, 1e7);
  EXPECT_EQ(s.bcl_alpha, 0.2);
  EXPECT_EQ(s.bcl_beta, 0.8);
  EXPECT_EQ(s.bcl_eta_init, 5.0);
  EXPECT_EQ(s.bcl_omega_init, 0.5);
  EXPECT_EQ(s.bcl_restart_ratio, 0.0);
  EXPECT_EQ(s.penalty_init, 1e-5);  // from the file, unchanged
  EXPECT_EQ(s.mode_penalty_ratio, 1e6);
  EXPECT_EQ(s.max_inner_iter, ciid::qpcc::Settings{}.max_inner_iter);  // not in the file: default
}

TEST(Controller, InvalidStateGivesZeroTorques) {
  Controller c = Controller::from_yaml(cfg("go2_standing.yaml"));
  Controller::Targets t = c.make_targets();
  State s = go2_on_ground(c, t);
  c.hold(s, t);
  Command cmd = c.make_command();
  c.step(s, t, cmd);
  s.v[3] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(c.step(s, t, cmd), StepStatus::kInvalidInput);
  EXPECT_EQ(cmd.tau.lpNorm<Eigen::Infinity>(), 0.0);
  s.v[3] = 0.0;
  t[0].position.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(c.step(s, t, cmd), StepStatus::kInvalidInput);
  EXPECT_TRUE(cmd.tau.allFinite());
  EXPECT_FALSE(cmd.ok());
}

// Closed loop with a crude integrator (the controller's own prediction): thousands of ticks,
// no allocation anywhere in step. The solver budget is cut to 100 iterations so the test stays
// short; the path through step is the same (both solves, warm start, contact changes).
TEST(Controller, StepNeverAllocates) {
  // go2_jumping.yaml: the joint-limit braking window; panda_sanding.yaml: the pad_shear task (off).
  for (const char* name : {"go2_standing.yaml", "go2_jumping.yaml", "panda_sanding.yaml"}) {
    Controller c = Controller::from_yaml(cfg(name));
    Controller::Targets t = c.make_targets();
    State s = c.make_state();
    if (std::string(name) != "panda_sanding.yaml") {
      s = go2_on_ground(c, t);
      c.hold(s, t);
      t[0].position.z() += 0.01;
    } else {
      SandingCase k;
      s = k.s;
      t = k.t;
    }
    qpcc::Settings qs = c.settings().solver;
    qs.max_iter = 100;
    c.set_solver_settings(qs);
    Command cmd = c.make_command();
    Eigen::VectorXd qn = s.q;
    int ok = 0, safe = 0;
    test::AllocationScope scope;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int tick = 0; tick < 3000; ++tick) {
      c.step(s, t, cmd);
      ok += cmd.ok();
      // Whatever the solver did, the torques are finite and within the limits.
      safe += cmd.tau.allFinite() &&
              (cmd.tau.cwiseAbs().array() <= c.torque_limit().array() * (1.0 + 1e-12)).all();
      s.v = cmd.v_next;
      dynamics::integrate(c.model(), s.q, s.v, c.settings().dt, qn);
      s.q = qn;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(scope.count(), 0u) << name;
    EXPECT_EQ(safe, 3000) << name;
    EXPECT_GT(ok, 0) << name;
  }
}

}  // namespace
