// Forward NCP solver: analytic single-contact cases, cone projection identities, random
// multi-contact problems where ADMM and PGS must agree, faults, and no allocation in solve().
#include "ciid/forward/contact_solver.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdio>
#include <random>

#include "alloc_counter.hpp"

namespace {

using ciid::forward::ContactMode;
using ciid::forward::Method;
using ciid::forward::Result;
using ciid::forward::Settings;
using ciid::forward::SolveStatus;
using ciid::forward::Workspace;

constexpr double kG = 9.81;
constexpr double kDt = 1e-3;

Settings settings_for(Method m) {
  Settings s;
  s.method = m;
  s.max_iterations = 5000;
  s.abs_tol = 1e-12;
  s.rel_tol = 1e-12;
  return s;
}

class BothMethods : public ::testing::TestWithParam<Method> {};

// Point mass m on the plane z = 0, contact frame = world frame: G = I/m, g = v_free + γ.
struct PointOnPlane {
  double m = 2.0;
  double mu = 0.5;
  Eigen::MatrixXd G = Eigen::Matrix3d::Identity() / 2.0;
  Eigen::VectorXd mus = Eigen::VectorXd::Constant(1, 0.5);
  Eigen::VectorXd drift(const Eigen::Vector3d& v, double gap) const {
    Eigen::Vector3d vf = v + Eigen::Vector3d(0, 0, -kG * kDt);
    vf.z() += gap / kDt;
    return vf;
  }
};

TEST_P(BothMethods, PointAtRestCarriesItsWeight) {
  PointOnPlane p;
  Workspace ws(4);
  Result r(4);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, p.drift({0, 0, 0}, 0.0), p.mus, ws, r),
            SolveStatus::kSolved);
  EXPECT_NEAR(r.lambda(2), p.m * kG * kDt, 1e-11);
  EXPECT_NEAR(r.lambda.head<2>().norm(), 0.0, 1e-11);
  EXPECT_NEAR(r.sigma.head<3>().norm(), 0.0, 1e-11);
  EXPECT_EQ(r.modes[0], ContactMode::kSticking);
}

TEST_P(BothMethods, PointSlidingFeelsCoulombFrictionOpposingSlip) {
  PointOnPlane p;
  // Slip 1 m/s along (3,4)/5: far above what friction can stop in one step (μ g Δt = 4.9 mm/s).
  const Eigen::Vector3d v(0.6, 0.8, 0.0);
  Workspace ws(1);
  Result r(1);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, p.drift(v, 0.0), p.mus, ws, r), SolveStatus::kSolved);
  const double ln = p.m * kG * kDt;
  EXPECT_NEAR(r.lambda(2), ln, 1e-11);
  EXPECT_NEAR(r.lambda(0), -p.mu * ln * 0.6, 1e-11);
  EXPECT_NEAR(r.lambda(1), -p.mu * ln * 0.8, 1e-11);
  // Post-impact slip: v_T − μ g Δt along the same direction.
  EXPECT_NEAR(r.sigma(0), 0.6 * (1.0 - p.mu * kG * kDt), 1e-11);
  EXPECT_NEAR(r.sigma(1), 0.8 * (1.0 - p.mu * kG * kDt), 1e-11);
  EXPECT_NEAR(r.sigma(2), 0.0, 1e-11);
  EXPECT_EQ(r.modes[0], ContactMode::kSliding);
}

TEST_P(BothMethods, SlowSlipIsStoppedWithinOneStep) {
  PointOnPlane p;
  const Eigen::Vector3d v(0.002, -0.001, 0.0);  // |v_T| < μ g Δt
  Workspace ws(1);
  Result r(1);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, p.drift(v, 0.0), p.mus, ws, r), SolveStatus::kSolved);
  EXPECT_NEAR(r.lambda(0), -p.m * 0.002, 1e-11);
  EXPECT_NEAR(r.lambda(1), p.m * 0.001, 1e-11);
  EXPECT_NEAR(r.lambda(2), p.m * kG * kDt, 1e-11);
  EXPECT_NEAR(r.sigma.head<3>().norm(), 0.0, 1e-11);
  EXPECT_EQ(r.modes[0], ContactMode::kSticking);
}

TEST_P(BothMethods, LiftOffGivesNoImpulse) {
  PointOnPlane p;
  Workspace ws(1);
  Result r(1);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, p.drift({0.3, 0, 0.5}, 0.0), p.mus, ws, r),
            SolveStatus::kSolved);
  EXPECT_EQ(r.lambda.head<3>().norm(), 0.0);
  EXPECT_NEAR(r.sigma(2), 0.5 - kG * kDt, 1e-15);
  EXPECT_EQ(r.modes[0], ContactMode::kBreaking);
}

TEST_P(BothMethods, ApproachingThroughAGapStopsExactlyAtTheSurface) {
  PointOnPlane p;
  // Falls at 1 m/s, 0.4 mm above the plane: γ lets it travel the gap, then stops it (inelastic).
  Workspace ws(1);
  Result r(1);
  const Eigen::VectorXd g = p.drift({0, 0, -1.0}, 4e-4);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, g, p.mus, ws, r), SolveStatus::kSolved);
  EXPECT_NEAR(r.lambda(2), p.m * (1.0 + kG * kDt - 0.4), 1e-11);
  EXPECT_NEAR(r.sigma(2), 0.0, 1e-11);
  // Far above: no impulse, the gap absorbs the step's motion.
  const Eigen::VectorXd g2 = p.drift({0, 0, -1.0}, 2e-3);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, g2, p.mus, ws, r), SolveStatus::kSolved);
  EXPECT_EQ(r.lambda(2), 0.0);
}

TEST_P(BothMethods, FrictionlessContactHasNoTangentialImpulse) {
  PointOnPlane p;
  p.mus(0) = 0.0;
  Workspace ws(1);
  Result r(1);
  ASSERT_EQ(solve(settings_for(GetParam()), p.G, p.drift({1.0, 0, 0}, 0.0), p.mus, ws, r),
            SolveStatus::kSolved);
  EXPECT_NEAR(r.lambda(2), p.m * kG * kDt, 1e-11);
  EXPECT_EQ(r.lambda.head<2>().norm(), 0.0);
}

// Random contact problem: nc contacts on a random system with nv = 3nc + extra DoF; G = J M⁻¹ Jᵀ.
struct RandomProblem {
  Eigen::MatrixXd G;
  Eigen::VectorXd g, mu;
};

RandomProblem random_problem(std::mt19937& rng, int nc, int extra) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), umu(0.1, 1.0), uw(0.5, 2.0);
  const int nv = 3 * nc + extra;
  Eigen::MatrixXd A(nv, nv), J(3 * nc, nv);
  for (int i = 0; i < nv; ++i)
    for (int j = 0; j < nv; ++j) A(i, j) = u(rng);
  for (int i = 0; i < 3 * nc; ++i)
    for (int j = 0; j < nv; ++j) J(i, j) = u(rng);
  const Eigen::MatrixXd M = A * A.transpose() + nv * Eigen::MatrixXd::Identity(nv, nv);
  RandomProblem p;
  p.G = J * M.llt().solve(J.transpose());
  p.G = 0.5 * (p.G + p.G.transpose());
  p.g.resize(3 * nc);
  p.mu.resize(nc);
  for (int i = 0; i < nc; ++i) {
    p.mu(i) = umu(rng);
    // Mostly pressing contacts (all modes then show up), some separating ones.
    p.g.segment<3>(3 * i) << u(rng), u(rng), u(rng) - 0.6;
  }
  return p;
}

void expect_solves_ncp(const RandomProblem& p, const Result& r, double tol) {
  const int nc = static_cast<int>(p.mu.size());
  for (int i = 0; i < nc; ++i) {
    const Eigen::Vector3d l = r.lambda.segment<3>(3 * i);
    EXPECT_LE(l.head<2>().norm(), p.mu(i) * l.z() + 1e-14);  // in the cone
    EXPECT_GE(l.z(), 0.0);
  }
  const Eigen::VectorXd sigma = p.G * r.lambda.head(3 * nc) + p.g;
  EXPECT_LE((sigma - r.sigma.head(3 * nc)).lpNorm<Eigen::Infinity>(), 1e-11);
  for (int i = 0; i < nc; ++i) {
    const Eigen::Vector3d l = r.lambda.segment<3>(3 * i), s = sigma.segment<3>(3 * i);
    EXPECT_GE(s.z(), -tol);                     // no penetration velocity
    EXPECT_NEAR(l.z() * s.z(), 0.0, 10 * tol);  // Signorini
    if (l.z() > 1e-8 && l.head<2>().norm() < p.mu(i) * l.z() * (1 - 1e-6)) {
      EXPECT_LE(s.head<2>().norm(), 1e-7);  // strictly inside: sticks
    }
    if (s.head<2>().norm() > 1e-6 && l.z() > 1e-8) {  // slips: on the boundary, opposing
      EXPECT_NEAR(l.head<2>().norm(), p.mu(i) * l.z(), 1e-8);
      EXPECT_NEAR(l.head<2>().normalized().dot(s.head<2>().normalized()), -1.0, 1e-6);
    }
  }
}

TEST(ContactSolver, AdmmAndPgsAgreeOnRandomMultiContactProblems) {
  std::mt19937 rng(12345);
  Workspace ws(8);
  Result ra(8), rp(8);
  const Settings sa = settings_for(Method::kAdmm), sp = settings_for(Method::kPgs);
  int modes_seen[3] = {0, 0, 0};
  double worst = 0.0;
  int iters_admm = 0, iters_pgs = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const int nc = 1 + trial % 6;
    const RandomProblem p = random_problem(rng, nc, 6);
    ASSERT_EQ(solve(sa, p.G, p.g, p.mu, ws, ra), SolveStatus::kSolved) << "trial " << trial;
    ASSERT_EQ(solve(sp, p.G, p.g, p.mu, ws, rp), SolveStatus::kSolved) << "trial " << trial;
    EXPECT_LE(ra.residual, 1e-11);
    EXPECT_LE(rp.residual, 1e-11);
    expect_solves_ncp(p, ra, 1e-10);
    expect_solves_ncp(p, rp, 1e-10);
    const double scale = std::max(1.0, ra.lambda.head(3 * nc).lpNorm<Eigen::Infinity>());
    const double diff = (ra.lambda.head(3 * nc) - rp.lambda.head(3 * nc)).lpNorm<Eigen::Infinity>() / scale;
    worst = std::max(worst, diff);
    iters_admm = std::max(iters_admm, ra.iterations);
    iters_pgs = std::max(iters_pgs, rp.iterations);
    EXPECT_LE(diff, 1e-8) << "trial " << trial;
    for (int i = 0; i < nc; ++i) ++modes_seen[static_cast<int>(ra.modes[static_cast<std::size_t>(i)])];
  }
  // The sample must exercise every contact mode, or agreement would prove little.
  EXPECT_GT(modes_seen[0], 20);
  EXPECT_GT(modes_seen[1], 20);
  EXPECT_GT(modes_seen[2], 20);
  RecordProperty("worst_relative_difference", std::to_string(worst));
  std::printf("worst diff %.3g, max iterations admm %d pgs %d\n", worst, iters_admm, iters_pgs);
}

// Four coplanar corner contacts of a box (12 rows, 6 DoF): G is singular, λ is not unique, but
// the resulting velocity is. Both methods must stop the box and carry exactly its weight.
TEST_P(BothMethods, RedundantContactsOfARestingBox) {
  const double m = 3.0, a = 0.2, b = 0.1, c = 0.05;  // half extents
  Eigen::Matrix<double, 6, 6> Minv = Eigen::Matrix<double, 6, 6>::Zero();
  Minv.topLeftCorner<3, 3>() = Eigen::Matrix3d::Identity() / m;
  const Eigen::Vector3d I(m * (b * b + c * c) / 3, m * (a * a + c * c) / 3, m * (a * a + b * b) / 3);
  Minv.bottomRightCorner<3, 3>() = I.cwiseInverse().asDiagonal();
  Eigen::MatrixXd J(12, 6);
  int k = 0;
  for (double sx : {-1.0, 1.0})
    for (double sy : {-1.0, 1.0}) {
      const Eigen::Vector3d r(sx * a, sy * b, -c);
      Eigen::Matrix3d rx;
      rx << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
      J.block<3, 3>(3 * k, 0) = Eigen::Matrix3d::Identity();
      J.block<3, 3>(3 * k, 3) = -rx;  // v_point = v + ω × r (ω in world = body axes here)
      ++k;
    }
  const Eigen::MatrixXd G = J * Minv * J.transpose();
  Eigen::Matrix<double, 6, 1> vfree;
  vfree << 0.001, 0, -kG * kDt, 0, 0, 0.002;
  const Eigen::VectorXd g = J * vfree;
  const Eigen::VectorXd mu = Eigen::VectorXd::Constant(4, 0.8);
  Workspace ws(4);
  Result r(4);
  ASSERT_EQ(solve(settings_for(GetParam()), G, g, mu, ws, r), SolveStatus::kSolved);
  const Eigen::Matrix<double, 6, 1> vplus = vfree + Minv * J.transpose() * r.lambda;
  EXPECT_LE(vplus.norm(), 1e-9);
  double fn = 0;
  for (int i = 0; i < 4; ++i) fn += r.lambda(3 * i + 2);
  EXPECT_NEAR(fn, m * kG * kDt, 1e-9);
}

TEST_P(BothMethods, WarmStartFromTheSolutionNeedsNoIteration) {
  std::mt19937 rng(7);
  const RandomProblem p = random_problem(rng, 4, 3);
  Workspace ws(4);
  Result r(4);
  Settings s = settings_for(GetParam());
  ASSERT_EQ(solve(s, p.G, p.g, p.mu, ws, r), SolveStatus::kSolved);
  EXPECT_GT(r.iterations, 0);
  s.warm_start = true;
  s.abs_tol = 1e-10;  // the cold solve reached 1e-12
  ASSERT_EQ(solve(s, p.G, p.g, p.mu, ws, r), SolveStatus::kSolved);
  EXPECT_EQ(r.iterations, 0);
}

TEST_P(BothMethods, IterationLimitIsReportedAndIterateStaysInTheCone) {
  std::mt19937 rng(99);
  const RandomProblem p = random_problem(rng, 6, 0);
  Workspace ws(6);
  Result r(6);
  Settings s = settings_for(GetParam());
  s.max_iterations = 2;
  EXPECT_EQ(solve(s, p.G, p.g, p.mu, ws, r), SolveStatus::kMaxIterations);
  EXPECT_EQ(r.iterations, 2);
  for (int i = 0; i < 6; ++i)
    EXPECT_LE(r.lambda.segment<2>(3 * i).norm(), p.mu(i) * r.lambda(3 * i + 2) * (1 + 1e-12) + 1e-15);
}

TEST(ContactSolver, RejectsBadInputWithAStatus) {
  PointOnPlane p;
  Workspace ws(1);
  Result r(1);
  const Settings s;
  Eigen::VectorXd g = p.drift({0, 0, 0}, 0.0);
  g(1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(solve(s, p.G, g, p.mus, ws, r), SolveStatus::kInvalidInput);
  EXPECT_EQ(r.lambda.norm(), 0.0);
  Eigen::VectorXd neg_mu = Eigen::VectorXd::Constant(1, -0.1);
  EXPECT_EQ(solve(s, p.G, p.drift({0, 0, 0}, 0.0), neg_mu, ws, r), SolveStatus::kInvalidInput);
  EXPECT_EQ(solve(s, p.G, Eigen::VectorXd::Zero(2), p.mus, ws, r), SolveStatus::kInvalidInput);
  // Two contacts into a one-contact workspace.
  EXPECT_EQ(
      solve(s, Eigen::MatrixXd::Identity(6, 6), Eigen::VectorXd::Zero(6), Eigen::VectorXd::Ones(2), ws, r),
      SolveStatus::kTooManyContacts);
  // An indefinite "Delassus" matrix cannot be factorized by ADMM.
  Eigen::MatrixXd bad = -Eigen::MatrixXd::Identity(3, 3);
  EXPECT_EQ(solve(s, bad, p.drift({0, 0, 0}, 0.0), p.mus, ws, r), SolveStatus::kNumericalFailure);
  EXPECT_EQ(r.lambda.norm(), 0.0);
  // Relaxation outside (0, 2) would diverge: refused up front.
  Settings bad_relax;
  bad_relax.admm_relaxation = 2.5;
  EXPECT_EQ(solve(bad_relax, p.G, p.drift({0, 0, 0}, 0.0), p.mus, ws, r), SolveStatus::kInvalidInput);
  // No contact at all is a solved, empty problem.
  EXPECT_EQ(solve(s, Eigen::MatrixXd(0, 0), Eigen::VectorXd(0), Eigen::VectorXd(0), ws, r),
            SolveStatus::kSolved);
}

TEST(ContactSolver, ConeProjectionIsTheEuclideanProjection) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0), umu(0.0, 1.5);
  for (int k = 0; k < 2000; ++k) {
    const Eigen::Vector3d v(u(rng), u(rng), u(rng));
    const double mu = umu(rng);
    const Eigen::Vector3d p = ciid::forward::project_cone(v, mu);
    EXPECT_LE(p.head<2>().norm(), mu * p.z() + 1e-14);  // p ∈ K
    const Eigen::Vector3d d = v - p;                    // v − p ∈ polar cone, ⊥ p
    EXPECT_NEAR(d.dot(p), 0.0, 1e-11);
    EXPECT_LE(mu * d.head<2>().norm(), -d.z() + 1e-12);
    // And no sampled cone point is closer.
    for (int j = 0; j < 5; ++j) {
      Eigen::Vector3d q(u(rng), u(rng), std::abs(u(rng)));
      q = ciid::forward::project_cone(q, mu);
      EXPECT_GE((v - q).norm(), d.norm() - 1e-12);
    }
  }
}

// μ = 0 (a frictionless contact, or the simulator's joint end stops): K_0 is the ray n >= 0, so a
// purely normal vector pointing away from it projects to zero, not to itself.
TEST(ContactSolver, FrictionlessConeIsTheNormalRay) {
  using ciid::forward::project_cone;
  EXPECT_EQ(project_cone({0.0, 0.0, -2.0}, 0.0), Eigen::Vector3d::Zero());
  EXPECT_EQ(project_cone({0.0, 0.0, 2.0}, 0.0), Eigen::Vector3d(0.0, 0.0, 2.0));
  EXPECT_EQ(project_cone({1.0, -1.0, 2.0}, 0.0), Eigen::Vector3d(0.0, 0.0, 2.0));
  EXPECT_EQ(project_cone({1.0, -1.0, -2.0}, 0.0), Eigen::Vector3d::Zero());
}

// A frictionless contact row without tangential directions (G's tangential rows zero), the form
// of an end stop: an open gap that the free motion does not close needs no impulse; one that it
// would overshoot gets exactly the impulse that lands on it.
TEST_P(BothMethods, FrictionlessRowWithoutTangentsIsASignoriniCondition) {
  Workspace ws(1);
  Result r(1);
  const Settings s = settings_for(GetParam());
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(3, 3);
  G(2, 2) = 1.0 / 0.26;
  const Eigen::VectorXd mu = Eigen::VectorXd::Zero(1);
  // g_N = −2 (approaching) + 22 (gap / h): the step stays short of the stop.
  ASSERT_EQ(solve(s, G, Eigen::Vector3d(0, 0, 20.0), mu, ws, r), SolveStatus::kSolved);
  EXPECT_EQ(r.lambda.head<3>(), Eigen::Vector3d::Zero());
  // g_N = −2 with no gap left: the impulse stops the joint, λ = 2 · 0.26.
  ASSERT_EQ(solve(s, G, Eigen::Vector3d(0, 0, -2.0), mu, ws, r), SolveStatus::kSolved);
  EXPECT_NEAR(r.lambda(2), 0.52, 1e-9);
  EXPECT_EQ(r.lambda.head<2>(), Eigen::Vector2d::Zero());
}

TEST_P(BothMethods, SolveDoesNotAllocate) {
  std::mt19937 rng(5);
  std::vector<RandomProblem> problems;
  for (int nc = 1; nc <= 6; ++nc) problems.push_back(random_problem(rng, nc, 4));
  Workspace ws(6);
  Result r(6);
  Settings s = settings_for(GetParam());
  int solved = 0;
  {
    ciid::test::AllocationScope scope;
    Eigen::internal::set_is_malloc_allowed(false);
    for (int rep = 0; rep < 3; ++rep)
      for (const auto& p : problems) {
        s.warm_start = rep > 0;
        solved += solve(s, p.G, p.g, p.mu, ws, r) == SolveStatus::kSolved;
      }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(scope.count(), 0u);
  }
  EXPECT_EQ(solved, 18);
}

INSTANTIATE_TEST_SUITE_P(Methods, BothMethods, ::testing::Values(Method::kAdmm, Method::kPgs),
                         [](const ::testing::TestParamInfo<Method>& p) {
                           return std::string(ciid::forward::to_string(p.param));
                         });

}  // namespace
