// Identities between the dynamics algorithms and finite differences of kinematics and energy, on
// every robot of model_cases.hpp, at random states.
#include <Eigen/Eigenvalues>

#include "alloc_counter.hpp"
#include "model_cases.hpp"

namespace ciid::test {
namespace {

using namespace ciid::dynamics;

class Dynamics : public testing::TestWithParam<ModelCase> {};

constexpr int kStates = 5;

// Relative-to-scale error: |a − b|∞ / max(1, |b|∞).
double rel_err(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

// Rotation vector of R (log map).
Vector3d log3(const Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

TEST_P(Dynamics, MassMatrixSymmetricPositiveDefiniteAndMatchesRneaColumns) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(1);
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng);
    const Eigen::MatrixXd M = crba(model, data, q);
    EXPECT_LT(rel_err(M, M.transpose()), 1e-14);
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(M);
    EXPECT_GT(eig.eigenvalues().minCoeff(), 1e-9 * eig.eigenvalues().maxCoeff()) << "state " << s;
    // M e_k = RNEA(q, 0, e_k) − g(q): two independent algorithms.
    const Eigen::VectorXd g = generalized_gravity(model, data, q);
    Eigen::MatrixXd Mr(model.nv, model.nv);
    for (int k = 0; k < model.nv; ++k) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(model.nv);
      e[k] = 1.0;
      Mr.col(k) = rnea(model, data, q, Eigen::VectorXd::Zero(model.nv), e) - g;
    }
    EXPECT_LT(rel_err(M, Mr), 1e-12) << "state " << s;
  }
}

TEST_P(Dynamics, RneaEqualsMassTimesAccelerationPlusBias) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(2);
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng);
    const Eigen::VectorXd v = random_vector(model.nv, rng, 2.0), a = random_vector(model.nv, rng, 5.0);
    const Eigen::VectorXd tau = rnea(model, data, q, v, a);
    const Eigen::MatrixXd M = crba(model, data, q);
    const Eigen::VectorXd b = nonlinear_effects(model, data, q, v);
    EXPECT_LT(rel_err(M * a + b, tau), 1e-10) << "state " << s;
    // And b is not just gravity: velocity terms are present and quadratic in v.
    const Eigen::VectorXd g = generalized_gravity(model, data, q);
    const Eigen::VectorXd b2 = nonlinear_effects(model, data, q, 2.0 * v);
    EXPECT_LT(rel_err(b2 - g, 4.0 * (b - g)), 1e-10);
    EXPECT_GT((b - g).norm(), 1e-3);
  }
}

TEST_P(Dynamics, FrameJacobiansMatchFiniteDifferencesOfPlacements) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(3);
  Matrix6Xd J(6, model.nv);
  const double eps = 1e-6;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  for (int s = 0; s < 3; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng);
    const Eigen::VectorXd v = random_vector(model.nv, rng);
    integrate(model, q, v, eps, qp);
    integrate(model, q, v, -eps, qm);
    forward_kinematics(model, data, q, v);
    compute_joint_jacobians(model, data, q);
    for (FrameIndex f = 0; f < model.nframes(); ++f) {
      frame_jacobian(model, data, f, J);
      const Vector6d Jv = J * v;
      // velocity from the recursive pass agrees exactly with J v
      EXPECT_LT((frame_velocity(model, data, f) - Jv).norm(), 1e-12 * std::max(1.0, Jv.norm()));
      Data dp(model), dm(model);
      forward_kinematics(model, dp, qp);
      forward_kinematics(model, dm, qm);
      const SE3 Mp = frame_placement(model, dp, f), Mm = frame_placement(model, dm, f);
      Vector6d fd;
      fd.head<3>() = (Mp.p - Mm.p) / (2 * eps);
      fd.tail<3>() = log3(Mp.R * Mm.R.transpose()) / (2 * eps);
      EXPECT_LT((fd - Jv).norm(), 1e-6 * std::max(1.0, Jv.norm())) << model.frames[std::size_t(f)].name;
    }
  }
}

TEST_P(Dynamics, ClassicalAccelerationIsJaPlusDriftAndDriftMatchesFiniteDifferences) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model), dp(model), dm(model);
  std::mt19937 rng(4);
  Matrix6Xd J(6, model.nv), Jp(6, model.nv), Jm(6, model.nv);
  const double eps = 1e-6;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);
  for (int s = 0; s < 3; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng);
    const Eigen::VectorXd v = random_vector(model.nv, rng), a = random_vector(model.nv, rng);
    // q(t) = q ⊕ t v has constant v, so d/dt (J v) = J̇ v.
    integrate(model, q, v, eps, qp);
    integrate(model, q, v, -eps, qm);
    compute_joint_jacobians(model, dp, qp);
    compute_joint_jacobians(model, dm, qm);
    compute_joint_jacobians(model, data, q);
    for (FrameIndex f = 0; f < model.nframes(); ++f) {
      frame_jacobian(model, dp, f, Jp);
      frame_jacobian(model, dm, f, Jm);
      frame_jacobian(model, data, f, J);
      const Vector6d fd = (Jp * v - Jm * v) / (2 * eps);
      forward_kinematics(model, data, q, v, zero);
      const Vector6d drift = frame_classical_acceleration(model, data, f);
      EXPECT_LT((drift - fd).norm(), 1e-6 * std::max(1.0, fd.norm())) << model.frames[std::size_t(f)].name;
      forward_kinematics(model, data, q, v, a);
      const Vector6d acc = frame_classical_acceleration(model, data, f);
      EXPECT_LT((acc - (J * a + drift)).norm(), 1e-12 * std::max(1.0, acc.norm()));
    }
  }
}

TEST_P(Dynamics, PointJacobianAndAccelerationOfAnOffsetPoint) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model), dp(model), dm(model);
  std::mt19937 rng(5);
  const double eps = 1e-6;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  Matrix6Xd J(6, model.nv);
  const BodyIndex body = model.nbodies() - 1;
  const Vector3d r(0.03, -0.02, 0.05);  // body-frame offset, like a contact point on a sphere
  const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(model.nv, rng);
  integrate(model, q, v, eps, qp);
  integrate(model, q, v, -eps, qm);
  compute_joint_jacobians(model, data, q);
  forward_kinematics(model, data, q, v, Eigen::VectorXd::Zero(model.nv));
  forward_kinematics(model, dp, qp, v);
  forward_kinematics(model, dm, qm, v);
  const Vector3d p = data.oMb[std::size_t(body)].act(r);
  point_jacobian(model, data, body, p, J);
  const Vector3d fdv = (dp.oMb[std::size_t(body)].act(r) - dm.oMb[std::size_t(body)].act(r)) / (2 * eps);
  EXPECT_LT((J.topRows<3>() * v - fdv).norm(), 1e-6 * std::max(1.0, fdv.norm()));
  EXPECT_LT((point_velocity(model, data, body, p) - J * v).norm(), 1e-12 * std::max(1.0, fdv.norm()));
  const Vector3d fda = (point_velocity(model, dp, body, dp.oMb[std::size_t(body)].act(r)).head<3>() -
                        point_velocity(model, dm, body, dm.oMb[std::size_t(body)].act(r)).head<3>()) /
                       (2 * eps);
  EXPECT_LT((point_classical_acceleration(model, data, body, p).head<3>() - fda).norm(),
            1e-6 * std::max(1.0, fda.norm()));
}

TEST_P(Dynamics, MassMatrixDerivativeMinusTwiceCoriolisIsSkew) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(6);
  const double eps = 1e-6;
  const int n = model.nv;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  for (int s = 0; s < 3; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(n, rng);
    integrate(model, q, v, eps, qp);
    integrate(model, q, v, -eps, qm);
    const Eigen::MatrixXd Mp = crba(model, data, qp);
    const Eigen::MatrixXd Mdot = (Mp - crba(model, data, qm)) / (2 * eps);
    const Eigen::VectorXd g = generalized_gravity(model, data, q);
    auto c = [&](const Eigen::VectorXd& w) -> Eigen::VectorXd {
      return nonlinear_effects(model, data, q, w) - g;
    };
    // Power balance: d/dt (½ vᵀ M v) = vᵀ M a + vᵀ (b − g) for any a, so vᵀ Ṁ v = 2 vᵀ (b − g).
    const double lhs = v.dot(Mdot * v), rhs = 2.0 * v.dot(c(v));
    EXPECT_NEAR(lhs, rhs, 1e-6 * std::max(1.0, std::abs(rhs)));
    if (!model.floating_base) {
      // With true coordinates, C(v) w = (c(v+w) − c(v−w))/4 is the Christoffel matrix and Ṁ − 2C is
      // skew for every pair. (Base body-axes velocities are quasi-velocities: only the power
      // balance above holds for them.)
      Eigen::MatrixXd C(n, n);
      for (int k = 0; k < n; ++k) {
        Eigen::VectorXd e = Eigen::VectorXd::Zero(n);
        e[k] = 1.0;
        C.col(k) = (c(v + e) - c(v - e)) / 4.0;
      }
      const Eigen::MatrixXd S = Mdot - 2.0 * C;
      EXPECT_LT((S + S.transpose()).cwiseAbs().maxCoeff(), 1e-6 * std::max(1.0, Mdot.cwiseAbs().maxCoeff()));
    }
  }
}

TEST_P(Dynamics, GravityTorquesAreTheGradientOfPotentialEnergy) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(7);
  const double eps = 1e-6;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  for (int s = 0; s < 3; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng);
    const Eigen::VectorXd g = generalized_gravity(model, data, q);
    Eigen::VectorXd fd(model.nv);
    for (int k = 0; k < model.nv; ++k) {
      Eigen::VectorXd e = Eigen::VectorXd::Zero(model.nv);
      e[k] = 1.0;
      integrate(model, q, e, eps, qp);
      integrate(model, q, e, -eps, qm);
      fd[k] = (potential_energy(model, data, qp) - potential_energy(model, data, qm)) / (2 * eps);
    }
    EXPECT_LT(rel_err(fd, g), 1e-7);
    EXPECT_GT(g.norm(), 0.1);
  }
}

TEST_P(Dynamics, KineticEnergyIsHalfVMvAndComJacobianMatchesFiniteDifferences) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(8);
  const double eps = 1e-6;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(model.nv, rng);
  const Eigen::MatrixXd M = crba(model, data, q);
  EXPECT_NEAR(kinetic_energy(model, data, q, v), 0.5 * v.dot(M * v), 1e-12 * v.dot(M * v));
  EXPECT_NEAR(data.mass, model.total_mass(), 0.0);
  const Matrix3Xd Jc = com_jacobian(model, data, q);
  const Vector3d c0 = data.com;
  EXPECT_LT((center_of_mass(model, data, q) - c0).norm(), 1e-14);
  integrate(model, q, v, eps, qp);
  integrate(model, q, v, -eps, qm);
  const Vector3d cp = center_of_mass(model, data, qp);
  const Vector3d fd = (cp - center_of_mass(model, data, qm)) / (2 * eps);
  EXPECT_LT((Jc * v - fd).norm(), 1e-6 * std::max(1.0, fd.norm()));
  // Potential energy is −m g·c.
  EXPECT_NEAR(potential_energy(model, data, q), -data.mass * model.gravity.dot(c0), 1e-10 * data.mass);
}

TEST_P(Dynamics, CentroidalAngularMomentumIsTheSumOverBodiesAndItsDriftMatchesFiniteDifferences) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model), dp(model), dm(model);
  std::mt19937 rng(12);
  const double eps = 1e-6;
  Eigen::VectorXd qp(model.nq), qm(model.nq);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model.nv);
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(model.nv, rng, 2.0);
    const Matrix3Xd Ag = centroidal_angular_momentum_matrix(model, data, q);
    EXPECT_LT((data.com - center_of_mass(model, dp, q)).norm(), 1e-14);
    compute_joint_jacobians(model, dm, q);  // the overload on kinematics already computed
    EXPECT_EQ(centroidal_angular_momentum_matrix(model, dm), Ag);
    // Σ_b m_b (c_b − c) × ċ_b + R_b I_b R_bᵀ ω_b, from each body's own velocity.
    forward_kinematics(model, dp, q, v);
    Vector3d L = Vector3d::Zero();
    for (BodyIndex b = 1; b < model.nbodies(); ++b) {
      const Inertia& I = model.bodies[std::size_t(b)].inertia;
      const SE3& X = dp.oMb[std::size_t(b)];
      const Vector3d c = X.act(I.com);
      const Vector6d vc = point_velocity(model, dp, b, c);
      L += I.mass * (c - data.com).cross(vc.head<3>()) + X.R * I.I_com * X.R.transpose() * vc.tail<3>();
    }
    EXPECT_LT((Ag * v - L).norm(), 1e-12 * std::max(1.0, L.norm())) << "state " << s;
    // q(t) = q ⊕ t v has constant v: d/dt (Ag v) is the drift.
    integrate(model, q, v, eps, qp);
    integrate(model, q, v, -eps, qm);
    const Vector3d fd = (centroidal_angular_momentum_matrix(model, dp, qp) * v -
                         centroidal_angular_momentum_matrix(model, dm, qm) * v) /
                        (2 * eps);
    forward_kinematics(model, data, q, v, zero);
    const Vector3d drift = centroidal_angular_momentum_drift(model, data);
    EXPECT_LT((drift - fd).norm(), 1e-6 * std::max(1.0, fd.norm())) << "state " << s;
  }
}

TEST_P(Dynamics, CentroidalAngularMomentumIsConservedInFreeFlight) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  if (!model.floating_base) GTEST_SKIP() << "a fixed base takes reaction torques";
  // Unactuated and in flight, only gravity acts: it has no moment about the centre of mass, so
  // dL/dt = Ag v̇ + Ȧg v = 0 for the forward dynamics' v̇ = −M⁻¹ b(q, v).
  Data data(model);
  std::mt19937 rng(13);
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(model.nv, rng, 2.0);
    const Eigen::MatrixXd M = crba(model, data, q);
    const Eigen::VectorXd vdot = M.ldlt().solve(-nonlinear_effects(model, data, q, v));
    const Matrix3Xd Ag = centroidal_angular_momentum_matrix(model, data, q);
    forward_kinematics(model, data, q, v, Eigen::VectorXd::Zero(model.nv));
    const Vector3d Ldot = Ag * vdot + centroidal_angular_momentum_drift(model, data);
    const Vector3d L = Ag * v;
    EXPECT_LT(Ldot.norm(), 1e-9 * std::max(1.0, (Ag * vdot).norm())) << "state " << s << " |L| " << L.norm();
  }
}

TEST_P(Dynamics, IntegrateAndDifferenceAreInverse) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  std::mt19937 rng(9);
  Eigen::VectorXd q1(model.nq), dv(model.nv);
  for (int s = 0; s < kStates; ++s) {
    const Eigen::VectorXd q0 = random_configuration(model, rng), v = random_vector(model.nv, rng, 2.0);
    integrate(model, q0, v, 0.7, q1);
    difference(model, q0, q1, dv);
    EXPECT_LT((dv - 0.7 * v).norm(), 1e-12);
    if (model.floating_base) {
      EXPECT_NEAR(q1.segment<4>(3).norm(), 1.0, 1e-14);
    }
  }
}

TEST_P(Dynamics, AlgorithmsDoNotAllocate) {
  CIID_LOAD_CASE_OR_SKIP(GetParam(), model);
  Data data(model);
  std::mt19937 rng(10);
  const Eigen::VectorXd q = random_configuration(model, rng), v = random_vector(model.nv, rng),
                        a = random_vector(model.nv, rng);
  Eigen::VectorXd q2(model.nq), dv(model.nv);
  Matrix6Xd J(6, model.nv);
  double sink = 0.0;
  {
    Eigen::internal::set_is_malloc_allowed(false);
    AllocationScope scope;
    forward_kinematics(model, data, q);
    forward_kinematics(model, data, q, v);
    forward_kinematics(model, data, q, v, a);
    update_frame_placements(model, data);
    for (FrameIndex f = 0; f < model.nframes(); ++f) {
      sink += frame_velocity(model, data, f).sum() + frame_classical_acceleration(model, data, f).sum();
      sink += frame_placement(model, data, f).p.sum();
    }
    sink += point_velocity(model, data, 1, Vector3d::Zero()).sum();
    sink += point_classical_acceleration(model, data, 1, Vector3d::Zero()).sum();
    compute_joint_jacobians(model, data, q);
    for (FrameIndex f = 0; f < model.nframes(); ++f) frame_jacobian(model, data, f, J);
    point_jacobian(model, data, 1, Vector3d::Zero(), J);
    sink += rnea(model, data, q, v, a).sum();
    sink += nonlinear_effects(model, data, q, v).sum();
    sink += generalized_gravity(model, data, q).sum();
    sink += crba(model, data, q).sum();
    sink += center_of_mass(model, data, q).sum();
    sink += com_jacobian(model, data, q).sum();
    sink += centroidal_angular_momentum_matrix(model, data, q).sum();
    sink += centroidal_angular_momentum_matrix(model, data).sum();
    forward_kinematics(model, data, q, v, a);
    sink += centroidal_angular_momentum_drift(model, data).sum();
    sink += kinetic_energy(model, data, q, v) + potential_energy(model, data, q);
    integrate(model, q, v, 1e-3, q2);
    difference(model, q, q2, dv);
    normalize_configuration(model, q2);
    EXPECT_EQ(scope.count(), 0u);
    Eigen::internal::set_is_malloc_allowed(true);
  }
  EXPECT_TRUE(std::isfinite(sink));
}

INSTANTIATE_TEST_SUITE_P(Robots, Dynamics, testing::ValuesIn(model_cases()), case_name);

}  // namespace
}  // namespace ciid::test
