// The QPCC solve: known single-contact answers, robot-shaped problems (Panda with one contact, Go2
// with four feet, built synthetically with the real structure), warm start, bad input, and no
// allocation across 10,000 solves.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "alloc_counter.hpp"
#include "ciid/qpcc/projection.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "qpcc_test_utils.hpp"

namespace {

using namespace ciid::qpcc;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::VectorXd;

constexpr double kDt = 1e-3, kG = 9.81;

// A point mass m on the plane z = 0 (σ = v⁺ = v_free + λ/m), task: reach v_des (weight 1).
Problem block_problem(double m, const Vector3d& v_free, const Vector3d& v_des, double mu) {
  Problem p(Dims{0, 1, 3});
  p.B = MatrixXd::Identity(3, 3) / m;
  p.b = v_free - v_des;
  p.D = MatrixXd::Identity(3, 3) / m;
  p.g = v_free;
  p.mu[0] = mu;
  return p;
}

// Tight tolerances for the analytic cases, so the comparison tests the answer, not the tolerance.
Settings tight() {
  Settings s;
  s.eps_abs = 1e-13;
  s.eps_rel = 1e-11;
  return s;
}

Results solve_once(const Problem& p, Settings s = {}) {
  Workspace w;
  Results r;
  init(p, w, r);
  solve(p, s, w, r);
  return r;
}

TEST(QpccSolve, BlockThatMustStick) {
  const double m = 2.0;
  // Slow drift with gravity: friction needed 0.1 × the normal impulse, μ = 0.5: it sticks and stops.
  const Vector3d vf(0.1 * kG * kDt, 0, -kG * kDt);
  const Results r = solve_once(block_problem(m, vf, Vector3d::Zero(), 0.5), tight());
  ASSERT_EQ(r.status, Status::Solved);
  EXPECT_EQ(r.modes[0], Mode::Stick);
  EXPECT_NEAR(r.lambda_c[0], -m * vf.x(), 1e-8 * m * kG * kDt);
  EXPECT_NEAR(r.lambda_c[1], 0, 1e-8 * m * kG * kDt);
  EXPECT_NEAR(r.lambda_c[2], m * kG * kDt, 1e-8 * m * kG * kDt);
  EXPECT_LE(r.sigma.norm(), 1e-7 * kG * kDt);
  EXPECT_LE(r.objective, 1e-12);
}

TEST(QpccSolve, BlockThatMustSlideWithKnownDirectionAndSpeed) {
  const double m = 3.0, mu = 0.4;
  const Vector3d vf(0.6, -0.8, -kG * kDt);  // 1 m/s along (0.6, −0.8)
  const Results r = solve_once(block_problem(m, vf, Vector3d::Zero(), mu), tight());
  ASSERT_EQ(r.status, Status::Solved);
  EXPECT_EQ(r.modes[0], Mode::Slide);
  const double lam_n = m * kG * kDt, speed = 1.0 - mu * kG * kDt;  // friction decelerates by μ g Δt
  EXPECT_NEAR(r.lambda_c[2], lam_n, 1e-7 * lam_n);
  EXPECT_NEAR(r.lambda_c[0], -mu * lam_n * 0.6, 1e-7 * lam_n);
  EXPECT_NEAR(r.lambda_c[1], mu * lam_n * 0.8, 1e-7 * lam_n);
  EXPECT_NEAR(r.sigma[0], 0.6 * speed, 1e-7);
  EXPECT_NEAR(r.sigma[1], -0.8 * speed, 1e-7);
  EXPECT_NEAR(r.sigma[2], 0, 1e-7);
  EXPECT_NEAR(r.objective, 0.5 * speed * speed, 1e-7);
}

TEST(QpccSolve, BlockThatMustLiftOff) {
  // Moving away from the surface and asked to keep doing so: no contact impulse.
  const Vector3d vf(0.3, 0.1, 0.5);
  const Results r = solve_once(block_problem(1.0, vf, vf, 0.8), tight());
  ASSERT_EQ(r.status, Status::Solved);
  EXPECT_EQ(r.modes[0], Mode::Break);
  EXPECT_EQ(r.lambda_c.norm(), 0.0);
  EXPECT_TRUE(r.sigma.isApprox(vf, 1e-9));
  EXPECT_LE(r.objective, 1e-14);
}

// Go2-shaped: floating base (6) + 12 joints, four feet under the body, 12 actuators, tasks on every
// velocity (base still, joints still). Standing is achievable exactly: the feet stick and carry the
// whole weight, Σ λ_N = m g Δt (vertical momentum balance).
struct Go2Like {
  Problem p;
  double mass = 0;
};

Go2Like go2_like(std::mt19937& rng) {
  std::normal_distribution<double> N(0, 1);
  const int nv = 18, nc = 4, na = 12;
  const double m_base = 6.9, m_leg = 2.3;  // ≈ 16 kg total
  MatrixXd M = MatrixXd::Zero(nv, nv);
  M.topLeftCorner(3, 3) = (m_base + 4 * m_leg) * MatrixXd::Identity(3, 3);
  M.block(3, 3, 3, 3) = Eigen::Vector3d(0.107, 0.098, 0.024).asDiagonal();
  MatrixXd L = MatrixXd::Zero(12, 12);
  for (int i = 0; i < 12; ++i)
    for (int j = 0; j <= i; ++j) L(i, j) = 0.02 * N(rng);
  M.bottomRightCorner(12, 12) = L * L.transpose() + 0.05 * MatrixXd::Identity(12, 12);
  for (int i = 0; i < 12; ++i) M(i % 3, 6 + i) = M(6 + i, i % 3) = 0.05 * N(rng);  // base/leg coupling
  MatrixXd Jc = MatrixXd::Zero(3 * nc, nv);
  const double hx[4] = {0.19, 0.19, -0.19, -0.19}, hy[4] = {0.05, -0.05, 0.05, -0.05};
  for (int f = 0; f < nc; ++f) {
    const Eigen::Vector3d r(hx[f], hy[f] + (hy[f] > 0 ? 0.08 : -0.08), -0.3);  // foot relative to base
    Eigen::Matrix3d rx;
    rx << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
    Jc.block(3 * f, 0, 3, 3).setIdentity();
    Jc.block(3 * f, 3, 3, 3) = -rx;
    // Leg Jacobian (hip ab/ad, hip, knee) of a 0.21 + 0.21 m leg: full rank, realistic magnitudes.
    Eigen::Matrix3d Jl;
    Jl << 0, -0.3, -0.15, 0.3, 0, 0, 0.05, 0.1, 0.1;
    Jc.block(3 * f, 6 + 3 * f, 3, 3) = Jl + 0.01 * Eigen::Matrix3d::Random();
  }
  MatrixXd Ja = MatrixXd::Zero(na, nv);
  Ja.rightCols(12).setIdentity();
  const MatrixXd Minv = M.inverse();
  VectorXd h = VectorXd::Zero(nv);
  h[2] = (m_base + 4 * m_leg) * kG;  // gravity on the base's vertical coordinate
  const VectorXd vfree = -Minv * h * kDt;
  Go2Like out{Problem(Dims{na, nc, nv}), m_base + 4 * m_leg};
  Problem& p = out.p;
  p.A = Minv * Ja.transpose();
  p.B = Minv * Jc.transpose();
  p.b = vfree;
  p.C = Jc * Minv * Ja.transpose();
  p.D = Jc * Minv * Jc.transpose();
  p.g = Jc * vfree;
  p.mu.setConstant(0.8);
  p.lambda_a_min.setConstant(-23.7 * kDt);  // Go2 joint torque limit 23.7 N·m
  p.lambda_a_max.setConstant(23.7 * kDt);
  p.Wa.setConstant(1e-6);
  return out;
}

TEST(QpccSolve, Go2LikeStandingSticksAndCarriesTheWeight) {
  std::mt19937 rng(3);
  const Go2Like g = go2_like(rng);
  const Results r = solve_once(g.p);
  ASSERT_EQ(r.status, Status::Solved) << "iterations " << r.iterations_inner;
  double sum_n = 0;
  for (int f = 0; f < 4; ++f) {
    EXPECT_EQ(r.modes[static_cast<std::size_t>(f)], Mode::Stick) << "foot " << f;
    sum_n += r.lambda_c[3 * f + 2];
  }
  EXPECT_NEAR(sum_n, g.mass * kG * kDt, 1e-4 * g.mass * kG * kDt);
  EXPECT_LE(r.sigma.lpNorm<Eigen::Infinity>(), 1e-6);
  EXPECT_LE(r.complementarity, 1e-8);
}

// Panda-shaped: 7 joints, one end-effector contact on a table, torque limits 87/12 N·m; sanding task:
// move the tool along +x at 5 cm/s (a velocity the arm can reach only by sliding) while pressing
// with a target normal impulse of 10 N × Δt (Wc, λ̄c).
Problem panda_like(std::mt19937& rng) {
  std::normal_distribution<double> N(0, 1);
  const int nv = 7;
  MatrixXd L(nv, nv);
  for (int i = 0; i < nv; ++i)
    for (int j = 0; j < nv; ++j) L(i, j) = 0.2 * N(rng);
  const MatrixXd M =
      L * L.transpose() + Eigen::VectorXd::LinSpaced(nv, 2.0, 0.1).asDiagonal().toDenseMatrix();
  MatrixXd Jc(3, nv);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < nv; ++j) Jc(i, j) = 0.3 * N(rng);
  const MatrixXd Minv = M.inverse();
  Problem p(Dims{7, 1, 3});
  // Task: tool velocity (3 rows) = Jc v⁺ tracks (0.05, 0, 0).
  p.A = Jc * Minv;
  p.B = Jc * Minv * Jc.transpose();
  // The tool already slides at the target speed (the tracking steady state): keeping it needs small
  // torques, pressing needs the normal impulse.
  const VectorXd vfree = Jc.completeOrthogonalDecomposition().pseudoInverse() * Eigen::Vector3d(0.05, 0, 0);
  p.b = Jc * vfree - Eigen::Vector3d(0.05, 0, 0);
  p.C = p.A;
  p.D = p.B;
  p.g = Jc * vfree;
  p.mu[0] = 0.3;
  const double lim[7] = {87, 87, 87, 87, 12, 12, 12};
  for (int i = 0; i < 7; ++i) p.lambda_a_min[i] = -lim[i] * kDt, p.lambda_a_max[i] = lim[i] * kDt;
  p.Wa.setConstant(1e-4);
  p.Wc.setConstant(10.0);
  p.lambda_c_ref = Eigen::Vector3d(0, 0, 10 * kDt);
  return p;
}

TEST(QpccSolve, PandaLikeSandingSlidesAlongTheTask) {
  std::mt19937 rng(5);
  const Problem p = panda_like(rng);
  const Results r = solve_once(p);
  ASSERT_EQ(r.status, Status::Solved) << "iterations " << r.iterations_inner;
  EXPECT_EQ(r.modes[0], Mode::Slide);
  // Sliding roughly along +x (the task direction; the arm's inertia bends it a little), friction
  // exactly opposing the sliding velocity on the cone's boundary (maximum dissipation).
  EXPECT_GT(r.sigma[0], 0.0);
  EXPECT_LT(std::abs(r.sigma[1]), 0.2 * r.sigma[0]);
  EXPECT_NEAR(r.sigma[2], 0, 1e-7);
  const double st = std::hypot(r.sigma[0], r.sigma[1]);
  EXPECT_NEAR(r.lambda_c[0], -0.3 * r.lambda_c[2] * r.sigma[0] / st, 1e-6 * r.lambda_c[2]);
  EXPECT_NEAR(r.lambda_c[1], -0.3 * r.lambda_c[2] * r.sigma[1] / st, 1e-6 * r.lambda_c[2]);
  EXPECT_NEAR(r.lambda_c[2], 10 * kDt, 0.5 * 10 * kDt);
  EXPECT_LE(r.complementarity, 1e-7);
  // Independent check: the torque limits are inactive here, so the global optimum of the problem
  // without them (exhaustive mode enumeration) is the answer.
  Problem unboxed = p;
  unboxed.lambda_a_min.setConstant(-std::numeric_limits<double>::infinity());
  unboxed.lambda_a_max.setConstant(std::numeric_limits<double>::infinity());
  Eigen::VectorXd xg;
  const double opt = test::GlobalEnumerator(unboxed).solve(&xg);
  ASSERT_TRUE(
      ((xg.head(7).array() > p.lambda_a_min.array()) && (xg.head(7).array() < p.lambda_a_max.array())).all());
  EXPECT_NEAR(r.objective, opt, 1e-6 * std::abs(opt));
}

// Tick k of a slowly varying sequence around base: targets and drift, as from one 1 kHz tick to
// the next.
void set_tick(Problem& p, const Problem& base, int k) {
  p.b = base.b * (1 + 0.05 * std::sin(0.01 * k));
  p.g = base.g + 0.01 * std::sin(0.02 * k) * VectorXd::Ones(p.g.size());
}

void warm_start_needs_markedly_fewer_iterations(bool polish) {
  std::mt19937 rng(8);
  Problem base = test::random_problem(rng, 3, 2, 4, true);
  Problem p = base;
  Workspace warm_w, cold_w;
  Results warm_r, cold_r;
  init(p, warm_w, warm_r);
  init(p, cold_w, cold_r);
  Settings warm_s, cold_s;
  warm_s.polish = cold_s.polish = polish;
  cold_s.warm_start = false;
  long warm_it = 0, cold_it = 0;
  int warm_solved = 0, cold_solved = 0;
  for (int k = 0; k < 200; ++k) {
    set_tick(p, base, k);
    warm_solved += solve(p, warm_s, warm_w, warm_r) == Status::Solved;
    cold_solved += solve(p, cold_s, cold_w, cold_r) == Status::Solved;
    warm_it += warm_r.iterations_inner;
    cold_it += cold_r.iterations_inner;
    if (warm_r.status == Status::Solved && cold_r.status == Status::Solved) {
      EXPECT_NEAR(warm_r.objective, cold_r.objective, 1e-5 * (1 + std::abs(cold_r.objective))) << k;
    }
  }
  std::printf("warm %ld iterations (%d solved), cold %ld (%d solved)\n", warm_it, warm_solved, cold_it,
              cold_solved);
  EXPECT_LT(2 * warm_it, cold_it);
  EXPECT_GE(warm_solved, cold_solved);
}

TEST(QpccSolve, WarmStartNeedsMarkedlyFewerIterations) { warm_start_needs_markedly_fewer_iterations(true); }
TEST(QpccSolve, WarmStartNeedsMarkedlyFewerAlmIterations) {
  warm_start_needs_markedly_fewer_iterations(false);
}

// No contacts: a box-constrained least squares, min ½‖λa + b‖² with λa ≤ 2: the clamp of −b.
TEST(QpccSolve, NoContactsIsABoxedLeastSquares) {
  Problem p(Dims{2, 0, 2});
  p.A.setIdentity();
  p.b << -1, -3;
  p.lambda_a_max.setConstant(2);
  const Results r = solve_once(p, tight());
  ASSERT_EQ(r.status, Status::Solved);
  EXPECT_NEAR(r.lambda_a[0], 1.0, 1e-9);
  EXPECT_EQ(r.lambda_a[1], 2.0);
  EXPECT_NEAR(r.objective, 0.5, 1e-9);
}

TEST(QpccSolve, BadInputGivesAStatusNeverNaN) {
  std::mt19937 rng(9);
  const Problem good = test::random_problem(rng, 2, 1, 3, true);
  Workspace w;
  Results r;
  init(good, w, r);
  Settings s;
  const auto expect_clean = [&](Status want) {
    Problem bad = good;
    (void)bad;
    EXPECT_EQ(r.status, want);
    EXPECT_TRUE(r.lambda_a.allFinite() && r.lambda_c.allFinite() && r.sigma.allFinite());
    EXPECT_TRUE(std::isfinite(r.objective));
  };
  Problem bad = good;
  bad.A(0, 0) = std::numeric_limits<double>::quiet_NaN();
  solve(bad, s, w, r);
  expect_clean(Status::InvalidInput);
  bad = good;
  bad.D(1, 1) = std::numeric_limits<double>::infinity();
  solve(bad, s, w, r);
  expect_clean(Status::InvalidInput);
  bad = good;
  bad.mu[0] = -0.1;
  solve(bad, s, w, r);
  expect_clean(Status::InvalidInput);
  bad = good;
  bad.lambda_a_min[0] = 1, bad.lambda_a_max[0] = 0;
  solve(bad, s, w, r);
  expect_clean(Status::InvalidInput);
  bad = good;
  bad.Wc[0] = -1;
  solve(bad, s, w, r);
  expect_clean(Status::InvalidInput);
  // A problem of other sizes than the workspace's.
  const Problem other(Dims{3, 1, 3});
  solve(other, s, w, r);
  expect_clean(Status::InvalidInput);
  Settings bad_s;
  bad_s.penalty_increase = 1.0;
  solve(good, bad_s, w, r);
  expect_clean(Status::InvalidInput);
  // After all that, the good problem still solves (nothing was left in a bad state).
  EXPECT_EQ(solve(good, s, w, r), Status::Solved);
}

TEST(QpccSolve, IllConditionedInputStaysFinite) {
  std::mt19937 rng(10);
  for (double scale : {1e-150, 1e-12, 1e12, 1e150}) {
    Problem p = test::random_problem(rng, 2, 2, 3, false);
    p.D *= scale;
    p.C *= scale;
    p.B(0, 0) *= 1e8;
    Workspace w;
    Results r;
    init(p, w, r);
    Settings s;
    s.max_iter = 300;
    const Status st = solve(p, s, w, r);
    EXPECT_NE(st, Status::InvalidInput);
    EXPECT_TRUE(r.lambda_a.allFinite() && r.lambda_c.allFinite() && r.sigma.allFinite()) << scale;
    EXPECT_TRUE(std::isfinite(r.objective) && std::isfinite(r.primal_residual) &&
                std::isfinite(r.dual_residual));
    // The returned impulses are exactly in their sets whatever the status.
    for (int i = 0; i < 2; ++i) {
      const Vector3d l = r.lambda_c.segment<3>(3 * i);
      EXPECT_LE(std::hypot(l.x(), l.y()), p.mu[i] * l.z() * (1 + 1e-15) + 1e-300);
    }
  }
  // A semidefinite problem with nothing to track (A, B, W all zero) and a zero Delassus matrix.
  Problem z(Dims{2, 1, 0});
  z.mu[0] = 0.5;
  const Results r = solve_once(z);
  EXPECT_TRUE(r.status == Status::Solved || r.status == Status::MaxIterations);
  EXPECT_TRUE(r.lambda_c.allFinite());
}

// A slip that should stop: one actuator a pushes a block along t1 (σ = (a + λ_t1, λ_t2, λ_N − 1),
// D = I), the task is the slip speed ½(σ_t1 − v)², Wa = Wc = 0.01, μ = 0.5. At v = 1 the block
// slides. At v = 0.01 sliding is still a consistent piece (a ≈ 0.505 > μ, slip ≈ 0.005, a local
// optimum) but sticking with a = 0, λ = (0, 0, 1) is cheaper: ½v² + ½Wc = 0.00505 against
// ≈ 0.0075. A warm polish from the sliding tick with the slide → stick check must find the stick
// (and does not without it, the default, which shows the check is what finds it).
TEST(QpccSolve, WarmPolishStopsASlipThatShouldStop) {
  Problem p(Dims{1, 1, 1});
  p.A << 1;
  p.B << 1, 0, 0;
  p.C << 1, 0, 0;
  p.D.setIdentity();
  p.g << 0, 0, -1;
  p.mu << 0.5;
  p.Wa << 0.01;
  p.Wc.setConstant(0.01);
  for (const bool check : {true, false}) {
    SCOPED_TRACE(check);
    Workspace w;
    Results r;
    init(p, w, r);
    Settings s = tight();
    s.polish_try_stick = check;
    p.b << -1;  // v = 1
    ASSERT_EQ(solve(p, s, w, r), Status::Solved);
    ASSERT_EQ(r.modes[0], Mode::Slide);
    p.b << -0.01;  // v = 0.01
    ASSERT_EQ(solve(p, s, w, r), Status::Solved);
    EXPECT_TRUE(r.polished);
    if (check) {
      EXPECT_EQ(r.modes[0], Mode::Stick);
      EXPECT_NEAR(r.objective, 0.00505, 1e-10);
      EXPECT_NEAR(r.lambda_a[0], 0, 1e-9);
      EXPECT_NEAR((r.lambda_c - Vector3d(0, 0, 1)).norm(), 0, 1e-9);
      EXPECT_LE(r.sigma.norm(), 1e-9);
    } else {
      EXPECT_EQ(r.modes[0], Mode::Slide);
      EXPECT_GT(r.objective, 0.007);
    }
  }
}

// The converse (polish_try_slide): a unit mass resting on the plane (gravity's impulse 1 along
// −n, μ = 0.5) with two actuators pushing it tangentially; the task asks a tangential velocity
// v_des. The actuators cost little, so once v_des is large enough sliding wins: speed
// s = (|v| − Wa μ)/(1 + Wa) along v_des, objective ½(s − |v|)² + ½Wa((s + μ)² ) + ½Wc(μ² + 1),
// against ½|v|² + ½Wc for sticking. A warm start from rest sticks with λ_T = 0, inside the
// cone, and the polish's own corrections never leave that piece (nothing of it is violated):
// with the check the pad of franka_sanding slides on the one-tick-old CAN state (docs/qpcc.md).
TEST(QpccSolve, WarmPolishStartsASlipThatShouldStart) {
  Problem p(Dims{2, 1, 2});
  p.A.setIdentity();
  p.B << 1, 0, 0, 0, 1, 0;
  p.C << 1, 0, 0, 1, 0, 0;
  p.D.setIdentity();
  p.g << 0, 0, -1;
  const double mu = 0.5, wa = 0.01, wc = 0.01;
  p.mu << mu;
  p.Wa.setConstant(wa);
  p.Wc.setConstant(wc);
  const Eigen::Vector2d v_des(0.06, 0.08);  // |v| = 0.1, along (0.6, 0.8)
  const double v = v_des.norm();
  const double s_opt = (v - wa * mu) / (1 + wa);
  const double f_slide =
      0.5 * (s_opt - v) * (s_opt - v) + 0.5 * wa * (s_opt + mu) * (s_opt + mu) + 0.5 * wc * (mu * mu + 1);
  const double f_stick = 0.5 * v * v + 0.5 * wc;
  ASSERT_LT(f_slide, f_stick - 1e-3) << "the case needs sliding to win clearly";
  for (const bool check : {true, false}) {
    SCOPED_TRACE(check);
    Workspace w;
    Results r;
    init(p, w, r);
    Settings s = tight();
    s.polish_try_slide = check;
    p.b.setZero();  // at rest: sticking, no tangential force
    ASSERT_EQ(solve(p, s, w, r), Status::Solved);
    ASSERT_EQ(r.modes[0], Mode::Stick);
    EXPECT_LE(r.lambda_c.head<2>().norm(), 1e-9);
    p.b = -v_des;
    ASSERT_EQ(solve(p, s, w, r), Status::Solved);
    EXPECT_TRUE(r.polished);
    if (check) {
      EXPECT_EQ(r.modes[0], Mode::Slide);
      EXPECT_NEAR(r.objective, f_slide, 1e-10);
      EXPECT_NEAR((r.sigma.head<2>() - s_opt * v_des / v).norm(), 0, 1e-9);
      EXPECT_NEAR((r.lambda_c - Vector3d(-mu * 0.6, -mu * 0.8, 1)).norm(), 0, 1e-9);
    } else {
      EXPECT_EQ(r.modes[0], Mode::Stick);
      EXPECT_NEAR(r.objective, f_stick, 1e-10);
    }
    // Slowing down below the crossover: the pull is still there but sticking is cheaper, so the
    // check (tried) keeps stick. At |v| = 0.01: stick 0.00505, slide 0.00754.
    p.b = -0.1 * v_des;
    ASSERT_EQ(solve(p, s, w, r), Status::Solved);
    if (check) {
      p.b.setZero();
      ASSERT_EQ(solve(p, s, w, r), Status::Solved);  // back to rest
      p.b = -0.1 * v_des;
      ASSERT_EQ(solve(p, s, w, r), Status::Solved);
      EXPECT_EQ(r.modes[0], Mode::Stick);
      EXPECT_NEAR(r.objective, 0.5 * 0.01 * 0.01 + 0.5 * wc, 1e-10);
    }
  }
}

void no_allocation_across_10000_solves(bool polish) {
  std::mt19937 rng(12);
  const Problem base = test::random_problem(rng, 12, 4, 18, true);
  Solver solver(base.dims());
  solver.settings.polish = polish;
  solver.settings.explore_cold = polish;
  solver.settings.polish_try_slide = polish;
  solver.problem = base;  // same sizes: no reallocation from here on
  const VectorXd b0 = base.b, g0 = base.g;
  solver.reset_warm_start();
  solver.solve();  // first solve outside the counted region is not needed, but shows the steady state
  int solved = 0;
  ciid::test::AllocationScope scope;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int k = 0; k < 10000; ++k) {
    // The controller's tick: refill the numbers in place, solve warm.
    solver.problem.b = b0 * (1 + 1e-3 * std::sin(1e-3 * k));
    solver.problem.g = g0;
    solver.problem.g[2] += 1e-4 * std::cos(1e-3 * k);
    if (polish && k % 1000 == 0) solver.reset_warm_start();  // cold: the neighbourhood search too
    solved += solver.solve() == Status::Solved;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(scope.count(), 0u);
  EXPECT_GT(solved, 0);
}

TEST(QpccSolve, NoAllocationAcross10000Solves) { no_allocation_across_10000_solves(false); }
TEST(QpccSolve, NoAllocationAcross10000PolishedSolves) { no_allocation_across_10000_solves(true); }

// The kept angle Hessian and its secant updates (polish_reuse_hessian) run on warm ticks with
// several contacts sliding: 4 rigid feet with 16 points, three of them sliding.
TEST(QpccSolve, NoAllocationWithTheKeptAngleHessian) {
  std::mt19937 rng(1234);
  const Problem base = test::patch_problem(rng, 16);
  long solves[2] = {0, 0};
  for (const bool reuse : {false, true}) {
    Solver solver(base.dims());
    solver.problem = base;
    solver.settings.polish_reuse_hessian = reuse;
    const auto tick = [&](int k) {
      solver.problem.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
      solver.problem.g = base.g;
      solver.problem.g.array() += 0.005 * std::sin(0.02 * k);
      return solver.solve() == Status::Solved;
    };
    for (int k = 0; k < 5; ++k) tick(k);  // the cold start
    ciid::test::AllocationScope scope;
    Eigen::internal::set_is_malloc_allowed(false);
    int solved = 0;
    for (int k = 5; k < 2005; ++k) {
      solved += tick(k);
      solves[reuse] += solver.results.polish_solves;
    }
    Eigen::internal::set_is_malloc_allowed(true);
    EXPECT_EQ(scope.count(), 0u) << "reuse " << reuse;
    EXPECT_GE(solved, 1990) << "reuse " << reuse;
  }
  // The kept Hessian's path did run: far fewer solves than with the differences every step.
  EXPECT_LT(static_cast<double>(solves[1]), 0.7 * static_cast<double>(solves[0]));
}

// Polish on: the same sequence as above, warm, reaches the same optima as the ALM alone (where
// both solve), needs no ALM iteration on most ticks, and every result is NCP-feasible.
TEST(QpccSolve, PolishedWarmStartMatchesTheAlmAndSkipsItsIterations) {
  std::mt19937 rng(8);
  Problem base = test::random_problem(rng, 3, 2, 4, true);
  Problem p = base;
  Workspace pw, aw;
  Results pr, ar;
  init(p, pw, pr);
  init(p, aw, ar);
  Settings ps, as;
  as.polish = false;  // the ALM alone
  int polished = 0, zero_iter = 0, compared = 0;
  for (int k = 0; k < 200; ++k) {
    set_tick(p, base, k);
    ASSERT_EQ(solve(p, ps, pw, pr), Status::Solved) << k;
    polished += pr.polished;
    zero_iter += pr.iterations_inner == 0;
    EXPECT_LE(pr.complementarity, 1e-9 * (1 + pr.lambda_c.lpNorm<Eigen::Infinity>())) << k;
    EXPECT_LE(pr.primal_residual, 1e-8) << k;
    EXPECT_LE(pr.dual_residual, 1e-5) << k;
    if (solve(p, as, aw, ar) == Status::Solved) {
      ++compared;
      EXPECT_NEAR(pr.objective, ar.objective, 1e-6 * (1 + std::abs(ar.objective))) << k;
    }
  }
  std::printf("polished %d/200, no ALM iteration on %d, compared with the ALM on %d\n", polished, zero_iter,
              compared);
  EXPECT_GE(polished, 190);
  EXPECT_GE(zero_iter, 150);
  EXPECT_GE(compared, 150);
}

// Sixteen unstructured contacts (the bench's "random nc=16" sequence, na = 12, m = 18): 48
// contact rows on 15 velocities. The optimum slides about ten contacts, i.e. 20 velocity rows on a
// velocity space of rank 15, so a piece at fixed sliding angles is empty except at the angles
// the velocities dictate: the polish must let the directions follow the velocities. Before it
// did, no tick was solved (the ALM stops at max_iter with its dual residual creeping). Seeds 2,
// 6 and 8 of the same generator were solved on no tick until session 6 (the ALM settled with
// breaking contacts penetrating, docs/qpcc.md; seeds 3, 4, 5 and 10 are still not solved on
// every tick). Asserted after the first ticks (cold and the
// first warm ones may still stop at max_iter): solved, NCP-feasible, the directions stationary,
// never worse than the ALM alone where that is NCP-feasible, and no allocation.
TEST(QpccSolve, SixteenUnstructuredContactsAreSolvedWarm) {
  for (const unsigned seed : {1234u, 1u, 2u, 6u, 8u}) {
    std::mt19937 rng(seed);
    const Problem base = test::random_problem(rng, 12, 16, 18, true);
    Solver solver(base.dims()), alm(base.dims());
    solver.problem = base;
    alm.problem = base;
    alm.settings.polish = false;
    constexpr int kTicks = 40, kFirst = 10;
    int solved = 0, compared = 0;
    std::size_t allocations = 0;
    for (int k = 0; k < kTicks; ++k) {
      // The bench's sequence (bench/qpcc/bench_qpcc.cpp, make_sequence).
      solver.problem.b = base.b * (1 + 0.02 * std::sin(0.01 * k));
      solver.problem.g = base.g;
      solver.problem.g.array() += 0.005 * std::sin(0.02 * k);
      alm.problem.b = solver.problem.b;
      alm.problem.g = solver.problem.g;
      alm.solve();
      Status st;
      if (k >= kFirst) {
        ciid::test::AllocationScope scope;
        Eigen::internal::set_is_malloc_allowed(false);
        st = solver.solve();
        Eigen::internal::set_is_malloc_allowed(true);
        allocations += scope.count();
      } else {
        st = solver.solve();
      }
      if (k < kFirst) continue;
      const Results& r = solver.results;
      EXPECT_EQ(st, Status::Solved) << "seed " << seed << " tick " << k;
      if (st != Status::Solved) continue;
      ++solved;
      const double scale = 1 + r.lambda_c.lpNorm<Eigen::Infinity>() * (1 + r.sigma.lpNorm<Eigen::Infinity>());
      EXPECT_LE(r.complementarity, 1e-6 * scale) << "seed " << seed << " tick " << k;
      int sliding = 0;
      for (const Mode m : r.modes) sliding += m == Mode::Slide;
      // Seed 1234 is the degenerate case (≥ 8 sliding: ≥ 16 velocity rows on rank 15); the
      // others slide at least 4 contacts.
      EXPECT_GE(sliding, seed == 1234u ? 8 : 4) << "seed " << seed << " tick " << k;
      // Independent check of the objective at the returned impulses.
      VectorXd x(12 + 48);
      x << r.lambda_a, r.lambda_c;
      EXPECT_NEAR(r.objective, test::objective(solver.problem, x), 1e-9 * (1 + std::abs(r.objective)));
      // Off the NCP set by ε the objective can lie below the optimum by about |multiplier|·ε
      // (multipliers ~10 here): only nearly exact ALM points are a fair comparison.
      if (alm.results.complementarity <= 1e-7 * (1 + alm.results.lambda_c.lpNorm<Eigen::Infinity>())) {
        ++compared;
        EXPECT_LE(r.objective, alm.results.objective + 1e-6 * (1 + std::abs(alm.results.objective)))
            << "seed " << seed << " tick " << k;
      }
    }
    std::printf("seed %u: %d/%d solved after tick %d, %d compared with a feasible ALM point\n", seed, solved,
                kTicks - kFirst, kFirst, compared);
    EXPECT_EQ(allocations, 0u);
    // The ALM alone gets NCP-feasible on seeds 1234 and 1 only (on the others it stops at
    // max_iter off the NCP set: the polish's piece is then the only solution found).
    if (seed == 1234u || seed == 1u) {
      EXPECT_GE(compared, 1) << "seed " << seed;
    }
  }
}

}  // namespace
