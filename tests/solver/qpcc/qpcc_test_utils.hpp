#pragma once
// Test helpers for the QPCC solver: random problems with a realistic structure and an independent
// global optimum by exhaustive enumeration of contact modes.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "ciid/qpcc/qpcc.hpp"

namespace ciid::qpcc::test {

using Eigen::Index;

// An r × c matrix of draws from N (passed in, so that callers keep one stream of draws).
inline Eigen::MatrixXd gaussian_matrix(std::mt19937& rng, std::normal_distribution<double>& N, Index r,
                                       Index c) {
  Eigen::MatrixXd X(r, c);
  for (Index i = 0; i < r; ++i)
    for (Index j = 0; j < c; ++j) X(i, j) = N(rng);
  return X;
}

// A well-conditioned SPD stand-in for M⁻¹: L Lᵀ with L = I + G/√nv.
inline Eigen::MatrixXd random_inverse_mass(std::mt19937& rng, std::normal_distribution<double>& N, Index nv) {
  const Eigen::MatrixXd L =
      gaussian_matrix(rng, N, nv, nv) / std::sqrt(double(nv)) + Eigen::MatrixXd::Identity(nv, nv);
  return L * L.transpose();
}

// A random problem: D = J Jᵀ (a Delassus-like PSD matrix), C = J M⁻¹ Jaᵀ-like, tasks through a
// random Jacobian, positive regularization so each mode's subproblem is strictly convex.
inline Problem random_problem(std::mt19937& rng, Index na, Index nc, Index m, bool box) {
  std::normal_distribution<double> N(0, 1);
  std::uniform_real_distribution<double> U(0, 1);
  Problem p(Dims{na, nc, m});
  const Index ns = 3 * nc, nv = na + 3;
  const auto randm = [&](Index r, Index c) { return gaussian_matrix(rng, N, r, c); };
  // Generalized velocities nv; M⁻¹ = L Lᵀ; Jc (ns × nv), Ja (na × nv), task J (m × nv).
  const Eigen::MatrixXd Minv = random_inverse_mass(rng, N, nv);
  const Eigen::MatrixXd Jc = randm(ns, nv), Ja = randm(na, nv), Jt = randm(m, nv);
  p.A = Jt * Minv * Ja.transpose();
  p.B = Jt * Minv * Jc.transpose();
  p.C = Jc * Minv * Ja.transpose();
  p.D = Jc * Minv * Jc.transpose();
  const Eigen::VectorXd vfree = randm(nv, 1);
  for (Index i = 0; i < m; ++i) p.b[i] = (Jt * vfree)(i) + N(rng);
  p.g = Jc * vfree;
  for (Index i = 0; i < nc; ++i) {
    p.mu[i] = 0.2 + U(rng);
    p.g[3 * i + 2] += 0.5 * N(rng);
  }
  p.Wa.setConstant(1e-2 + 0.1 * U(rng));
  p.Wc.setConstant(1e-2 + 0.1 * U(rng));
  for (Index i = 0; i < na; ++i) p.lambda_a_ref[i] = 0.1 * N(rng);
  if (box) {
    for (Index i = 0; i < na; ++i) {
      p.lambda_a_min[i] = -0.2 - U(rng);
      p.lambda_a_max[i] = 0.2 + U(rng);
    }
  }
  return p;
}

// A quadruped-shaped problem with nc contact points spread over four feet (na = 12 leg joints,
// nv = 18, m = 18 task rows: base pose and joint posture). Points on one foot move with that rigid
// foot (v_p = v_o + ω × p), so their rows are redundant but consistent, as on a real robot's
// contact patch; the velocities g = J_c v_free are consistent too, plus a clearance on the fourth
// foot (it tends to lift). Used to measure how the solve grows with the number of contacts.
inline Problem patch_problem(std::mt19937& rng, Index nc) {
  std::normal_distribution<double> N(0, 1);
  const Index na = 12, nv = 18, m = 18, ns = 3 * nc;
  Problem p(Dims{na, nc, m});
  const auto randm = [&](Index r, Index c) { return gaussian_matrix(rng, N, r, c); };
  const Eigen::MatrixXd Minv = random_inverse_mass(rng, N, nv);
  Eigen::MatrixXd Ja = Eigen::MatrixXd::Zero(na, nv);
  Ja.rightCols(na).setIdentity();
  // 6D Jacobian of each foot: the base and its own three joints.
  Eigen::MatrixXd Jfoot[4];
  for (int f = 0; f < 4; ++f) {
    Jfoot[f] = Eigen::MatrixXd::Zero(6, nv);
    Jfoot[f].leftCols(6) = Eigen::MatrixXd::Identity(6, 6) + 0.3 * randm(6, 6);
    Jfoot[f].middleCols(6 + 3 * f, 3) = randm(6, 3);
  }
  Eigen::MatrixXd Jc(ns, nv);
  for (Index i = 0; i < nc; ++i) {
    const int f = static_cast<int>(i % 4);
    const Eigen::Vector3d r = 0.02 * Eigen::Vector3d(N(rng), N(rng), 0);
    Eigen::Matrix3d rx;
    rx << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
    Jc.middleRows(3 * i, 3) = Jfoot[f].topRows(3) - rx * Jfoot[f].bottomRows(3);
  }
  const Eigen::MatrixXd Jt = randm(m, nv);
  p.A = Jt * Minv * Ja.transpose();
  p.B = Jt * Minv * Jc.transpose();
  p.C = Jc * Minv * Ja.transpose();
  p.D = Jc * Minv * Jc.transpose();
  const Eigen::VectorXd vfree = randm(nv, 1);
  p.b = Jt * vfree + randm(m, 1);
  p.g = Jc * vfree;
  for (Index i = 0; i < nc; ++i) {
    p.mu[i] = 0.6;
    if (i % 4 == 3) p.g[3 * i + 2] += 0.5;
  }
  p.Wa.setConstant(1e-2);
  p.Wc.setConstant(1e-2);
  p.lambda_a_min.setConstant(-2);
  p.lambda_a_max.setConstant(2);
  return p;
}

// A 7-joint arm (random inverse mass, end-effector Jacobian I + 0.3·N(0,1)) pressing one rigid pad
// on a table with nc points on a circle of radius 3 cm, and sliding it: task rows for the pad's
// twist (toward 5 cm/s along x and a spin about z), the pads' total normal impulse (toward 20 N
// over a 1 ms tick) and the posture; λc regularized (Wc) toward an equal share of the load. The
// points move with one rigid body (v_p = v + ω × p), so with all of them sliding their directions
// are nearly equal and tied together.
inline Problem pad_problem(std::mt19937& rng, Index nc, double spin, double wc) {
  std::normal_distribution<double> N(0, 1);
  const Index na = 7, nv = 7, m = 6 + 1 + 7, ns = 3 * nc;
  const double dt = 1e-3, load = 20 * dt;
  Problem p(Dims{na, nc, m});
  const auto randm = [&](Index r, Index c) { return gaussian_matrix(rng, N, r, c); };
  const Eigen::MatrixXd Minv = random_inverse_mass(rng, N, nv);
  const Eigen::MatrixXd Jee = Eigen::MatrixXd::Identity(6, nv) + 0.3 * randm(6, nv);
  Eigen::MatrixXd Jc(ns, nv);
  for (Index i = 0; i < nc; ++i) {
    const double a = 2 * M_PI * static_cast<double>(i) / static_cast<double>(nc);
    const Eigen::Vector3d r(0.03 * std::cos(a), 0.03 * std::sin(a), 0);
    Eigen::Matrix3d rx;
    rx << 0, -r.z(), r.y(), r.z(), 0, -r.x(), -r.y(), r.x(), 0;
    Jc.middleRows(3 * i, 3) = Jee.topRows(3) - rx * Jee.bottomRows(3);
  }
  Eigen::MatrixXd Jt = Eigen::MatrixXd::Zero(m, nv);
  Jt.topRows(6) = Jee;
  Jt.bottomRows(7) = 0.1 * Eigen::MatrixXd::Identity(7, 7);
  p.A = Jt * Minv;
  p.B = Jt * Minv * Jc.transpose();
  // Row 6: the normal load, 0.5 (Σ λ_N − load) (velocity units, like the twist rows).
  p.B.row(6).setZero();
  for (Index i = 0; i < nc; ++i) p.B(6, 3 * i + 2) = 0.5;
  p.C = Jc * Minv;
  p.D = Jc * Minv * Jc.transpose();
  const Eigen::VectorXd vfree = 0.01 * randm(nv, 1);
  Eigen::VectorXd target = Eigen::VectorXd::Zero(m);
  target.head(6) << 0.05, 0, 0, 0, 0, spin;
  p.b = Jt * vfree - target;
  p.b[6] = -0.5 * load;
  p.g = Jc * vfree;
  for (Index i = 0; i < nc; ++i) {
    p.g[3 * i + 2] -= 0.001;  // pressed in a little
    p.lambda_c_ref[3 * i + 2] = load / static_cast<double>(nc);
  }
  p.mu.setConstant(0.4);
  p.Wa.setConstant(1e-4);
  p.Wc.setConstant(wc);
  p.lambda_a_min.setConstant(-1);
  p.lambda_a_max.setConstant(1);
  return p;
}

inline double objective(const Problem& p, const Eigen::VectorXd& x) {
  const Index na = p.dims().na;
  const Eigen::VectorXd r = p.A * x.head(na) + p.B * x.tail(x.size() - na) + p.b;
  return 0.5 * r.squaredNorm() + 0.5 * (p.Wa.array() * (x.head(na) - p.lambda_a_ref).array().square()).sum() +
         0.5 * (p.Wc.array() * (x.tail(x.size() - na) - p.lambda_c_ref).array().square()).sum();
}

// Global optimum by exhaustive enumeration: per contact break / stick (λ interior) / slide with a
// direction angle; per actuator free / at lower / at upper bound; per mode inequality active or
// not. Each combination is an equality-constrained strictly convex QP solved by its KKT system;
// the best primal-feasible one over all combinations is the global optimum. Sliding angles are
// searched on a grid and refined locally (golden section, coordinate-wise).
class GlobalEnumerator {
 public:
  explicit GlobalEnumerator(const Problem& p) : p_(p), d_(p.dims()) {
    const Index na = d_.na, ns = 3 * d_.nc;
    n_ = na + ns;
    Eigen::MatrixXd E(d_.m, n_), G(ns, n_);
    E << p.A, p.B;
    G << p.C, p.D;
    G_ = G;
    H_ = E.transpose() * E;
    H_.diagonal().head(na) += p.Wa;
    H_.diagonal().tail(ns) += p.Wc;
    h_ = -E.transpose() * p.b;
    h_.head(na) += p.Wa.cwiseProduct(p.lambda_a_ref);
    h_.tail(ns) += p.Wc.cwiseProduct(p.lambda_c_ref);
    c0_ = 0.5 * p.b.squaredNorm() + 0.5 * (p.Wa.array() * p.lambda_a_ref.array().square()).sum() +
          0.5 * (p.Wc.array() * p.lambda_c_ref.array().square()).sum();
  }

  // Returns the global optimum value; best_x receives the minimizer.
  double solve(Eigen::VectorXd* best_x = nullptr, int grid = 36) {
    const int nc = static_cast<int>(d_.nc);
    std::vector<int> modes(static_cast<std::size_t>(nc), 0);
    double best = std::numeric_limits<double>::infinity();
    int total = 1;
    for (int i = 0; i < nc; ++i) total *= 3;
    for (int code = 0; code < total; ++code) {
      int c = code;
      std::vector<int> sliding;
      for (int i = 0; i < nc; ++i) {
        modes[static_cast<std::size_t>(i)] = c % 3;
        c /= 3;
        if (modes[static_cast<std::size_t>(i)] == 2) sliding.push_back(i);
      }
      std::vector<double> ang(static_cast<std::size_t>(nc), 0.0);
      const auto eval = [&](const std::vector<double>& a, Eigen::VectorXd* xo) {
        return value(modes, a, xo);
      };
      if (sliding.empty()) {
        Eigen::VectorXd xo;
        const double v = eval(ang, &xo);
        if (v < best) best = v, best_x_ = xo;
        continue;
      }
      // Grid over the sliding angles (1 or 2 of them).
      std::vector<std::pair<double, std::vector<double>>> pts;
      const int k = static_cast<int>(sliding.size());
      const int cells = k == 1 ? grid * 4 : grid;
      const int count = k == 1 ? cells : cells * cells;
      for (int gidx = 0; gidx < count; ++gidx) {
        std::vector<double> a = ang;
        a[static_cast<std::size_t>(sliding[0])] = 2 * M_PI * (gidx % cells) / cells;
        if (k == 2) a[static_cast<std::size_t>(sliding[1])] = 2 * M_PI * (gidx / cells) / cells;
        pts.emplace_back(eval(a, nullptr), a);
      }
      std::sort(pts.begin(), pts.end(), [](const auto& l, const auto& r) { return l.first < r.first; });
      for (int t = 0; t < std::min<int>(k == 1 ? 4 : 12, static_cast<int>(pts.size())); ++t) {
        if (!std::isfinite(pts[static_cast<std::size_t>(t)].first)) break;
        std::vector<double> a = pts[static_cast<std::size_t>(t)].second;
        double h = 2 * M_PI / cells;
        for (int sweep = 0; sweep < (k == 1 ? 1 : 10); ++sweep) {
          for (int j : sliding) {
            const double a0 = a[static_cast<std::size_t>(j)];
            a[static_cast<std::size_t>(j)] = golden(
                [&](double th) {
                  std::vector<double> b = a;
                  b[static_cast<std::size_t>(j)] = th;
                  return eval(b, nullptr);
                },
                a0 - h, a0 + h);
          }
          h *= 0.5;
        }
        Eigen::VectorXd xo;
        const double v = eval(a, &xo);
        if (v < best) best = v, best_x_ = xo;
      }
    }
    if (best_x) *best_x = best_x_;
    return best;
  }

 private:
  template <class F>
  static double golden(const F& f, double lo, double hi) {
    const double r = (std::sqrt(5.0) - 1) / 2;
    double a = lo, b = hi, c = b - r * (b - a), d = a + r * (b - a), fc = f(c), fd = f(d);
    for (int i = 0; i < 60; ++i) {
      if (fc < fd) {
        b = d, d = c, fd = fc, c = b - r * (b - a), fc = f(c);
      } else {
        a = c, c = d, fc = fd, d = a + r * (b - a), fd = f(d);
      }
    }
    return fc < fd ? c : d;
  }

  // Min over the active sets of one mode combination with fixed sliding angles.
  double value(const std::vector<int>& modes, const std::vector<double>& ang, Eigen::VectorXd* xo) const {
    const Index na = d_.na, nc = d_.nc;
    // Rows: equality rows always; inequality rows (≥) optional.
    std::vector<Eigen::RowVectorXd> eq_r, in_r;
    std::vector<double> eq_b, in_b;
    const auto lam_row = [&](Index comp) {
      Eigen::RowVectorXd r = Eigen::RowVectorXd::Zero(n_);
      r[comp] = 1;
      return r;
    };
    for (Index i = 0; i < nc; ++i) {
      const Index k = na + 3 * i;
      const int md = modes[static_cast<std::size_t>(i)];
      if (md == 0) {  // break: λ = 0, σ_N ≥ 0
        for (int j = 0; j < 3; ++j) eq_r.push_back(lam_row(k + j)), eq_b.push_back(0);
        in_r.push_back(G_.row(3 * i + 2)), in_b.push_back(-p_.g[3 * i + 2]);
      } else if (md == 1) {  // stick: σ = 0
        for (int j = 0; j < 3; ++j) eq_r.push_back(G_.row(3 * i + j)), eq_b.push_back(-p_.g[3 * i + j]);
      } else {  // slide along d: λ_T = −μ λ_N d, λ_N ≥ 0, σ_N = 0, d⊥·σ_T = 0, d·σ_T ≥ 0
        const double c = std::cos(ang[static_cast<std::size_t>(i)]),
                     s = std::sin(ang[static_cast<std::size_t>(i)]);
        const double mu = p_.mu[i];
        Eigen::RowVectorXd r = lam_row(k);
        r[k + 2] = mu * c;
        eq_r.push_back(r), eq_b.push_back(0);
        r = lam_row(k + 1);
        r[k + 2] = mu * s;
        eq_r.push_back(r), eq_b.push_back(0);
        in_r.push_back(lam_row(k + 2)), in_b.push_back(0);
        eq_r.push_back(G_.row(3 * i + 2)), eq_b.push_back(-p_.g[3 * i + 2]);
        eq_r.push_back(-s * G_.row(3 * i) + c * G_.row(3 * i + 1)),
            eq_b.push_back(s * p_.g[3 * i] - c * p_.g[3 * i + 1]);
        in_r.push_back(c * G_.row(3 * i) + s * G_.row(3 * i + 1)),
            in_b.push_back(-(c * p_.g[3 * i] + s * p_.g[3 * i + 1]));
      }
    }
    std::vector<Index> boxed;
    for (Index i = 0; i < na; ++i)
      if (std::isfinite(p_.lambda_a_min[i]) || std::isfinite(p_.lambda_a_max[i])) boxed.push_back(i);
    int box_combos = 1;
    for (std::size_t i = 0; i < boxed.size(); ++i) box_combos *= 3;
    const int nin = static_cast<int>(in_r.size());
    double best = std::numeric_limits<double>::infinity();
    for (int bc = 0; bc < box_combos; ++bc) {
      for (int mask = 0; mask < (1 << nin); ++mask) {
        std::vector<Eigen::RowVectorXd> R = eq_r;
        std::vector<double> bv = eq_b;
        int code = bc;
        for (Index i : boxed) {
          const int st = code % 3;
          code /= 3;
          if (st == 1) R.push_back(lam_row(i)), bv.push_back(p_.lambda_a_min[i]);
          if (st == 2) R.push_back(lam_row(i)), bv.push_back(p_.lambda_a_max[i]);
        }
        for (int j = 0; j < nin; ++j)
          if (mask & (1 << j))
            R.push_back(in_r[static_cast<std::size_t>(j)]), bv.push_back(in_b[static_cast<std::size_t>(j)]);
        const Index ne = static_cast<Index>(R.size());
        if (ne > n_) continue;
        Eigen::MatrixXd KKT = Eigen::MatrixXd::Zero(n_ + ne, n_ + ne);
        Eigen::VectorXd rhs(n_ + ne);
        KKT.topLeftCorner(n_, n_) = H_;
        rhs.head(n_) = h_;
        for (Index j = 0; j < ne; ++j) {
          KKT.block(n_ + j, 0, 1, n_) = R[static_cast<std::size_t>(j)];
          KKT.block(0, n_ + j, n_, 1) = R[static_cast<std::size_t>(j)].transpose();
          rhs[n_ + j] = bv[static_cast<std::size_t>(j)];
        }
        const Eigen::PartialPivLU<Eigen::MatrixXd> lu(KKT);
        const Eigen::VectorXd sol = lu.solve(rhs);
        const Eigen::VectorXd x = sol.head(n_);
        if (!x.allFinite() || (KKT * sol - rhs).norm() > 1e-9 * (1 + rhs.norm())) continue;
        const double tol = 1e-10 * (1 + x.norm());
        bool ok = true;
        for (int j = 0; j < nin && ok; ++j)
          ok = in_r[static_cast<std::size_t>(j)].dot(x) >= in_b[static_cast<std::size_t>(j)] - tol;
        for (Index i = 0; i < na && ok; ++i)
          ok = x[i] >= p_.lambda_a_min[i] - tol && x[i] <= p_.lambda_a_max[i] + tol;
        for (Index i = 0; i < nc && ok; ++i) {
          if (modes[static_cast<std::size_t>(i)] != 1) continue;
          const Eigen::Vector3d l = x.segment<3>(na + 3 * i);
          ok = std::hypot(l.x(), l.y()) <= p_.mu[i] * l.z() + tol;
        }
        if (!ok) continue;
        const double v = 0.5 * x.dot(H_ * x) - h_.dot(x) + c0_;
        if (v < best) {
          best = v;
          if (xo) *xo = x;
        }
      }
    }
    return best;
  }

  const Problem& p_;
  Dims d_;
  Index n_ = 0;
  Eigen::MatrixXd H_, G_;
  Eigen::VectorXd h_;
  double c0_ = 0;
  Eigen::VectorXd best_x_;
};

}  // namespace ciid::qpcc::test
