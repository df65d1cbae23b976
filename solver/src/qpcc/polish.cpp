// Polish of a QPCC mode guess (see polish.hpp and docs/qpcc.md, "Polish").
//
// Rows of the equality-constrained piece, R x = r, for x = (λa, λc), σ = G x + g:
//   actuator at a bound:  λa,i = bound
//   break:                λc = 0                                   (3 rows)
//   stick:                σ = 0                                    (3 rows of G)
//   slide along d = (cos θ, sin θ):
//                         λ_T + μ λ_N d = 0                        (2 rows)
//                         σ_N = 0,  d⊥·σ_T = 0 (only when μ > 0)   (2 rows of G)
// Inequalities of the piece, checked after the solve: λa within the box and the bound's multiplier
// pushing outward; stick λ ∈ K_μ; break σ_N ≥ 0; slide λ_N ≥ 0 and speed d·σ_T ≥ 0.
#include "polish.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>

#include "ciid/qpcc/projection.hpp"

namespace ciid::qpcc::detail {

namespace {

using Eigen::Index;

// Row penalties of the multiplier iteration, relative to the Hessian's scale: large enough that
// the iteration contracts by ~1e-7 per step, small enough to keep the factor well conditioned.
constexpr double kRowPenalty = 1e5;
// Proximal term (relative) that keeps the factor definite when the objective is flat in a
// direction the rows do not fix (e.g. redundant sticking contacts with Wc = 0).
constexpr double kProx = 1e-10;
constexpr int kMaxMultiplierIter = 30;
// A multiplier iteration whose row residual has not fallen below this ratio of the previous one
// from this iteration on has stalled (the rows are inconsistent).
constexpr int kStallCheckIter = 4;
constexpr double kStallRatio = 0.9;
constexpr double kAngleStep = 1e-5;  // finite-difference step of the angle Hessian (rad)
// An angle gradient this many times its tolerance is stationary once no Newton step decreases the
// objective: the envelope gradient is good to ~1e-7 relative only (the multiplier iteration).
constexpr double kAngleFloorFactor = 10;
constexpr double kObjectiveRounding = 1e-14;  // relative rounding of the objective's value
constexpr double kObjectiveNoise = 1e-12;     // relative noise of a piece's objective (its solve)

template <class V>
double inf_norm(const Eigen::MatrixBase<V>& v) {
  return v.size() > 0 ? v.cwiseAbs().maxCoeff() : 0.0;
}

std::size_t uz(Index i) { return static_cast<std::size_t>(i); }

bool bounded_below(double lo) { return lo > -1e30; }
bool bounded_above(double hi) { return hi < 1e30; }

// A polish attempt stops at its solve budget or at the solve's wall-clock deadline.
bool budget_spent(const Settings& st, const Workspace& w, int solves) noexcept {
  return solves >= st.polish_max_solves || past_deadline(w);
}

// Writes the active rows of the guess into w.R, w.rr and returns their count; records which rows
// are velocity rows (w.pgrow, w.pgn.size() untouched) and, for the others, the column each one
// eliminates (w.ppivot), with the elimination x = px0 + Z z (w.pzi, w.pzs, w.px0, w.pzprim).
// nz: free variables, ng: velocity rows.
Index build_rows(const Problem& p, Workspace& w, Index& nz, Index& ng) {
  const Index na = w.dims.na, nc = w.dims.nc;
  Index ne = 0;
  nz = 0;
  ng = 0;
  const auto unit = [&](Index col, double rhs) {
    w.R.row(ne).setZero();
    w.R(ne, col) = 1;
    w.rr[ne] = rhs;
    w.ppivot[uz(ne)] = col;
    ++ne;
  };
  const auto velocity_row = [&] {
    w.ppivot[uz(ne)] = -1;
    w.pgrow[uz(ng++)] = ne;
    ++ne;
  };
  const auto fixed = [&](Index col, double value) {
    w.pzi[uz(col)] = -1;
    w.pzs[col] = 0;
    w.px0[col] = value;
  };
  const auto free_var = [&](Index col) {
    w.pzi[uz(col)] = nz;
    w.pzs[col] = 1;
    w.px0[col] = 0;
    w.pzprim[uz(nz++)] = col;
  };
  for (Index i = 0; i < na; ++i) {
    if (w.pact[uz(i)] < 0) {
      unit(i, p.lambda_a_min[i]);
      fixed(i, p.lambda_a_min[i]);
    } else if (w.pact[uz(i)] > 0) {
      unit(i, p.lambda_a_max[i]);
      fixed(i, p.lambda_a_max[i]);
    } else {
      free_var(i);
    }
  }
  for (Index j = 0; j < nc; ++j) {
    const Index k = na + 3 * j, c3 = 3 * j;
    w.prow[uz(j)] = ne;
    switch (w.pmodes[uz(j)]) {
      case Mode::Break:
        for (Index c = 0; c < 3; ++c) {
          unit(k + c, 0);
          fixed(k + c, 0);
        }
        if (w.pcorner[uz(j)] != 0) {
          w.R.row(ne) = w.G.row(c3 + 2);
          w.rr[ne] = -p.g[c3 + 2];
          velocity_row();
        }
        break;
      case Mode::Stick:
        for (Index c = 0; c < 3; ++c) {
          free_var(k + c);
          w.R.row(ne) = w.G.row(c3 + c);
          w.rr[ne] = -p.g[c3 + c];
          velocity_row();
        }
        break;
      case Mode::Slide: {
        const double mu = p.mu[j], co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
        unit(k, 0);
        w.R(ne - 1, k + 2) = mu * co;
        unit(k + 1, 0);
        w.R(ne - 1, k + 2) = mu * si;
        // λ = λ_N (−μ d, 1): one free variable.
        free_var(k + 2);
        w.pzi[uz(k)] = w.pzi[uz(k + 1)] = w.pzi[uz(k + 2)];
        w.pzs[k] = -mu * co;
        w.pzs[k + 1] = -mu * si;
        w.px0[k] = w.px0[k + 1] = 0;
        w.R.row(ne) = w.G.row(c3 + 2);
        w.rr[ne] = -p.g[c3 + 2];
        velocity_row();
        if (w.pcorner[uz(j)] != 0) {
          // Held at zero speed: sticking with λ on the cone's boundary.
          for (Index c = 0; c < 2; ++c) {
            w.R.row(ne) = w.G.row(c3 + c);
            w.rr[ne] = -p.g[c3 + c];
            velocity_row();
          }
        } else if (mu > 0) {
          w.R.row(ne) = co * w.G.row(c3 + 1) - si * w.G.row(c3);
          w.rr[ne] = -(co * p.g[c3 + 1] - si * p.g[c3]);
          velocity_row();
        }
        break;
      }
    }
  }
  return ne;
}

Index build_rows(const Problem& p, Workspace& w) {
  Index nz = 0, ng = 0;
  return build_rows(p, w, nz, ng);
}

struct Tolerances {
  double base;    // scale of the Hessian's diagonal
  double rows;    // constraint rows met to this (absolute)
  double lambda;  // inequality slack on impulses
  double sigma;   // inequality slack on velocities
  double grad;    // stationarity (gradient units)
};

// min ½xᵀQ0x − q0ᵀx s.t. R x = rr: the rows that fix or tie variables are eliminated
// (x = px0 + Z z), the velocity rows A z = c are met by the method of multipliers on one factor of
// ZᵀQ0Z + ρAᵀA + εI (ρ large, so 2–3 solves; redundant but consistent rows, as on a rigid foot's
// contact patch, need no special care), starting at w.px_prev. Result in w.px, multipliers of all
// rows in w.nu (those of the eliminated rows from the stationarity ∇f + Rᵀν = 0 at their column).
// False when the rows cannot be met (inconsistent piece) or on failure.
bool solve_rows(Workspace& w, Index ne, Index nz, Index ng, const Tolerances& tol) {
  w.pfact_nz = w.pfact_ng = -1;
  // More rows than unknowns: only redundant rows could be met; a generic piece like that is empty.
  if (ng > nz) return false;
  const Index n = w.px.size();
  const double eps = kProx * tol.base;
  // The loops below run over the free entries of x (and the fixed ones) from a list, through raw
  // pointers, in the same order as over all of x: the same sums, without the per-entry branch and
  // the reloads through w (perf, bench "random nc = 8": these two loops were about half of this
  // function's time).
  const Index* zi_of = w.pzi.data();
  const double* zs = w.pzs.data();
  Index* fr = w.pfree.data();
  Index nf = 0;
  for (Index i = 0; i < n; ++i)
    if (zi_of[i] >= 0) fr[nf++] = i;
  for (Index i = 0, f = nf; i < n; ++i)
    if (zi_of[i] < 0) fr[f++] = i;
  // Velocity rows in z: a_r = R_r Z, c_r = rr_r − R_r px0.
  for (Index g = 0; g < ng; ++g) {
    const Index r = w.pgrow[uz(g)];
    auto a = w.pA.row(g).head(nz);
    a.setZero();
    double c = w.rr[r];
    const double* row = w.R.row(r).data();
    for (Index f = 0; f < nf; ++f) {
      const Index i = fr[f];
      const double v = row[i];
      if (v != 0) a[zi_of[i]] += zs[i] * v;
    }
    for (Index f = nf; f < n; ++f) {
      const Index i = fr[f];
      const double v = row[i];
      if (v != 0) c -= v * w.px0[i];
    }
    w.pc[g] = c;
    const double nrm = a.squaredNorm();
    if (!(nrm > 0)) {
      // A row no free variable moves: met already, or the piece is empty.
      if (std::abs(c) > tol.rows) return false;
      w.rho_r[g] = 0;
    } else {
      w.rho_r[g] = kRowPenalty * tol.base / nrm;
    }
  }
  // Zᵀ Q0 Z (each x entry maps to one z) and Zᵀ(q0 − Q0 px0).
  auto K = w.Kp.topLeftCorner(nz, nz);
  K.setZero();
  w.pgf = w.q0;
  for (Index j = 0; j < n; ++j)
    if (w.pzi[uz(j)] < 0 && w.px0[j] != 0) w.pgf.noalias() -= w.Q0.col(j) * w.px0[j];
  w.pzh.head(nz).setZero();
  for (Index j = 0; j < n; ++j) {
    const Index zj = zi_of[j];
    if (zj < 0) continue;
    const double sj = zs[j];
    w.pzh[zj] += sj * w.pgf[j];
    const double* q = w.Q0.col(j).data();
    double* k = &K(0, zj);
    for (Index f = 0; f < nf; ++f) {
      const Index i = fr[f];
      k[zi_of[i]] += zs[i] * sj * q[i];
    }
  }
  K.diagonal().array() += eps;
  if (ng > 0) {
    w.Rs.topLeftCorner(ng, nz) = w.rho_r.head(ng).cwiseSqrt().asDiagonal() * w.pA.topLeftCorner(ng, nz);
    K.noalias() += w.Rs.topLeftCorner(ng, nz).transpose() * w.Rs.topLeftCorner(ng, nz);
  }
  for (Index z = 0; z < nz; ++z) w.pzp[z] = w.px_prev[w.pzprim[uz(z)]];
  w.pgn.head(ng).setZero();
  bool done = nz == 0;
  if (nz > 0) {
    Eigen::Ref<Eigen::MatrixXd> kr = w.Kp.topLeftCorner(nz, nz);
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(kr);
    if (llt.info() != Eigen::Success) return false;
    double res_prev = 0;
    for (int it = 0; it < kMaxMultiplierIter && !done; ++it) {
      auto rhs = w.pzr.head(nz);
      rhs = w.pzh.head(nz) + eps * w.pzp.head(nz);
      if (ng > 0) {
        w.pres.head(ng) = w.rho_r.head(ng).cwiseProduct(w.pc.head(ng)) - w.pgn.head(ng);
        rhs.noalias() += w.pA.topLeftCorner(ng, nz).transpose() * w.pres.head(ng);
      }
      auto z = w.pz.head(nz);
      z = rhs;
      kr.triangularView<Eigen::Lower>().solveInPlace(z);
      kr.triangularView<Eigen::Lower>().transpose().solveInPlace(z);
      if (!z.allFinite()) return false;
      double res = 0;
      if (ng > 0) {
        w.pres.head(ng).noalias() = w.pA.topLeftCorner(ng, nz) * z;
        w.pres.head(ng) -= w.pc.head(ng);
        w.pgn.head(ng) += w.rho_r.head(ng).cwiseProduct(w.pres.head(ng));
        res = inf_norm(w.pres.head(ng));
      }
      const double drift = eps * inf_norm(z - w.pzp.head(nz));
      w.pzp.head(nz) = z;
      done = res <= tol.rows && drift <= tol.grad;
      // Rows the piece cannot meet (inconsistent: the residual stalls where a consistent piece's
      // falls ~1e-5 per step): stop instead of spending the remaining iterations.
      if (!done && it >= kStallCheckIter && res > tol.rows && res > kStallRatio * res_prev) return false;
      res_prev = res;
    }
  }
  if (!done) return false;
  for (Index i = 0; i < n; ++i) {
    const Index z = w.pzi[uz(i)];
    w.px[i] = z >= 0 ? w.pzs[i] * w.pz[z] : w.px0[i];
  }
  w.px_prev = w.px;
  // Multipliers: the velocity rows' from the iteration; an eliminated row's from ∇f + Rᵀν = 0 at
  // the column it eliminates (no other eliminated row touches that column).
  w.pgf.noalias() = w.Q0 * w.px;
  w.pgf -= w.q0;
  for (Index g = 0; g < ng; ++g) {
    const Index r = w.pgrow[uz(g)];
    w.nu[r] = w.pgn[g];
    w.pgf.noalias() += w.R.row(r).transpose() * w.pgn[g];
  }
  for (Index r = 0; r < ne; ++r) {
    const Index c = w.ppivot[uz(r)];
    if (c >= 0) w.nu[r] = -w.pgf[c];
  }
  w.pfact_nz = nz;
  w.pfact_ng = ng;
  return true;
}

// dV/dθ of sliding contact j (envelope theorem on L = f + νᵀ(R x − r)); w.ps must hold σ.
double angle_gradient(const Problem& p, const Workspace& w, Index j) {
  const Index k = w.dims.na + 3 * j, r = w.prow[uz(j)];
  const double mu = p.mu[j], co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
  const double friction = mu * w.px[k + 2] * (co * w.nu[r + 1] - si * w.nu[r]);
  if (w.pcorner[uz(j)] != 0) return friction;  // the σ_T = 0 rows do not turn with θ
  const double speed = co * w.ps[3 * j] + si * w.ps[3 * j + 1];
  return friction - w.nu[r + 3] * speed;
}

bool has_angle(const Problem& p, const Workspace& w, Index j) {
  return w.pmodes[uz(j)] == Mode::Slide && p.mu[j] > 0;
}

bool any_angle(const Problem& p, const Workspace& w) {
  for (Index j = 0; j < w.dims.nc; ++j)
    if (has_angle(p, w, j)) return true;
  return false;
}

// The tied actuator's signed distance past its bound, s (λa,i − bound): ≤ 0 inside the box.
double tied_value(const Problem& p, const Workspace& w) {
  const Index i = w.ptied;
  const double bound = w.ptied_sign < 0 ? p.lambda_a_min[i] : p.lambda_a_max[i];
  return w.ptied_sign * (w.px[i] - bound);
}

// Fills w.pgrad for every sliding contact (0 elsewhere); returns the largest magnitude.
double angle_gradients(const Problem& p, Workspace& w) {
  double m = 0;
  for (Index j = 0; j < w.dims.nc; ++j) {
    w.pgrad[j] = has_angle(p, w, j) ? angle_gradient(p, w, j) : 0.0;
    m = std::max(m, std::abs(w.pgrad[j]));
  }
  return m;
}

// One solve of the current guess: rows, multiplier iteration, σ.
bool evaluate(const Problem& p, Workspace& w, const Tolerances& tol, int& solves) {
  Index nz = 0, ng = 0;
  const Index ne = build_rows(p, w, nz, ng);
  ++solves;
  if (!solve_rows(w, ne, nz, ng, tol)) return false;
  w.ps = p.g;
  w.ps.noalias() += w.G * w.px;
  return true;
}

// ½ xᵀ Q0 x − q0ᵀ x; uses w.prhs as scratch (it is rebuilt by every solve), so x must not be it.
double objective_of(Workspace& w, const Eigen::VectorXd& x) {
  w.prhs.noalias() = w.Q0 * x;
  return 0.5 * x.dot(w.prhs) - w.q0.dot(x);
}

// Free-angle Newton. A piece whose sliding contacts have more velocity rows than the velocity
// space has rank (e.g. 8 sliding contacts of an unstructured contact set: 16 rows σ_N = 0,
// d⊥·σ_T = 0 on 15 velocities) is empty at generic fixed angles: only angles that the velocities
// dictate are consistent, so evaluate() fails and the Newton step on the angles (finite
// differences at fixed angles) cannot move. Here the angles are unknowns next to the free
// variables, u = (z, θ), x(u) = x0 + Z(θ) z (the friction law λ_T = −μ λ_N d(θ) kept exactly),
// and min f(x(u)) s.t. c(u) = R(θ) x(u) − r = 0 (the velocity rows) is solved by Newton's method
// on its KKT system (SQP with the exact Hessian of the Lagrangian: x(u) and the d⊥ rows are
// bilinear in (λ_N, d), so their second derivatives are closed form). Each step is the
// equality-constrained QP solved by the method of multipliers on one Cholesky factor, as in
// solve_rows (redundant but consistent rows need nothing special). The result is stationary in
// the angles by construction (dV/dθ = 0, checked by the caller). Starts at w.px_prev, w.ptheta;
// on success leaves the piece's solution in w.px, w.ps, w.nu as evaluate() does.
enum class FreeAngles { Converged, Changed, Failed };

// The free-angle warm start (Workspace::pfa_*) was left on the current guess's piece.
bool free_angle_warm_matches(const Workspace& w) noexcept {
  return w.pfa_count > 0 && w.pfa_tied == w.ptied && w.pfa_tied_sign == w.ptied_sign &&
         w.pfa_modes == w.pmodes && w.pfa_corner == w.pcorner && w.pfa_act == w.pact;
}

// Relative Levenberg–Marquardt shift of a warm call's first step: with the last multipliers the
// bare Hessian factors, but its full step overshot a slowly slipping contact past zero speed into
// a piece that failed (random nc = 16: 180 more ticks ran the augmented Lagrangian); the shift a
// cold call climbs to (1e-2) cost a step a tick more.
constexpr double kWarmFirstShift = 1e-3;

FreeAngles free_angle_newton(const Problem& p, const Settings& st, Workspace& w, const Tolerances& tol,
                             int& solves) {
  constexpr int kMaxNewton = 25;
  const Index na = w.dims.na, nc = w.dims.nc, n = w.px.size();
  w.pfact_nz = w.pfact_ng = -1;  // Kp, pA and rho_r become this Newton's
  Index nz = 0, ng = 0;
  Index ne = build_rows(p, w, nz, ng);
  Index nt = 0;
  for (Index j = 0; j < nc; ++j) w.pthidx[uz(j)] = has_angle(p, w, j) ? nz + nt++ : -1;
  const Index nu = nz + nt;
  if (nt == 0 || nu > n || ng == 0) return FreeAngles::Failed;
  auto u = w.pu.head(nu);
  for (Index z = 0; z < nz; ++z) u[z] = w.px_prev[w.pzprim[uz(z)]];
  for (Index j = 0; j < nc; ++j)
    if (w.pthidx[uz(j)] >= 0) u[w.pthidx[uz(j)]] = w.ptheta[j];
  auto nu_v = w.pnu.head(ng);
  nu_v.setZero();
  const double eps = kProx * tol.base;
  // The d⊥ row of an angled contact that is not held (−1 otherwise), as an index into the rows.
  const auto perp_row = [&](Index j) -> Index {
    return w.pcorner[uz(j)] == 0 ? w.prowg[uz(w.prow[uz(j)] + 3)] : -1;
  };
  // x(u), σ, row values and their Jacobian at u (rows rebuilt at the angles of u).
  const auto eval_at = [&](const auto& uu) {
    for (Index j = 0; j < nc; ++j)
      if (w.pthidx[uz(j)] >= 0) w.ptheta[j] = uu[w.pthidx[uz(j)]];
    ne = build_rows(p, w, nz, ng);
    for (Index r = 0; r < ne; ++r) w.prowg[uz(r)] = -1;
    for (Index g = 0; g < ng; ++g) w.prowg[uz(w.pgrow[uz(g)])] = g;
    for (Index i = 0; i < n; ++i) {
      const Index z = w.pzi[uz(i)];
      w.px[i] = z >= 0 ? w.pzs[i] * uu[z] : w.px0[i];
    }
    w.ps = p.g;
    w.ps.noalias() += w.G * w.px;
    double cmax = 0;
    for (Index g = 0; g < ng; ++g) {
      const Index r = w.pgrow[uz(g)];
      w.pcv[g] = w.R.row(r).dot(w.px) - w.rr[r];
      cmax = std::max(cmax, std::abs(w.pcv[g]));
    }
    return cmax;
  };
  const auto objective_u = [&] { return objective_of(w, w.px); };
  double cmax = eval_at(u);
  // Warm start from the last solves that converged on this piece: their multipliers (from zero,
  // the first step's Hessian lacks the rows' curvature and needed a shift of 1e-2 to factor), and
  // the last point moved on by the change between the last two of them when those were the two
  // solves before this one (a linear predictor: on a slowly varying problem the start is then
  // within Newton's quadratic range: random nc = 16, 3.5 -> 2.1 steps a tick on average, 1 on most). The
  // predictor is kept only when it meets the rows better than the last point.
  const bool warm = free_angle_warm_matches(w) && w.pfa_nz == nz && w.pfa_ng == ng;
  if (warm) {
    nu_v = w.pfa_nu.head(ng);
    if (w.pfa_count >= 2 && w.pfa_solve1 + 1 == w.solve_count && w.pfa_solve2 + 2 == w.solve_count) {
      auto up = w.pzp.head(nu);  // free until the first step
      for (Index i = 0; i < nu; ++i) {
        const double d = w.pfa_u1[i] - w.pfa_u2[i];
        up[i] = u[i] + (i < nz ? d : std::remainder(d, 2 * M_PI));  // (angles: the shorter way)
      }
      const double cmax_p = eval_at(up);
      if (cmax_p < cmax) {
        u = up;
        cmax = cmax_p;
      } else {
        cmax = eval_at(u);
      }
    }
  }
  // Kept at convergence for the next solve (the piece's name, its point, its multipliers).
  const auto keep_warm = [&] {
    if (warm && w.pfa_solve1 != w.solve_count) {
      w.pfa_u2.head(nu) = w.pfa_u1.head(nu);
      w.pfa_solve2 = w.pfa_solve1;
      w.pfa_count = 2;
    } else if (!warm) {
      w.pfa_count = 1;
      std::copy(w.pmodes.begin(), w.pmodes.end(), w.pfa_modes.begin());
      std::copy(w.pcorner.begin(), w.pcorner.end(), w.pfa_corner.begin());
      std::copy(w.pact.begin(), w.pact.end(), w.pfa_act.begin());
      w.pfa_tied = w.ptied;
      w.pfa_tied_sign = w.ptied_sign;
      w.pfa_nz = nz;
      w.pfa_ng = ng;
    }
    w.pfa_u1.head(nu) = u;
    w.pfa_solve1 = w.solve_count;
    w.pfa_nu.head(ng) = nu_v;
  };
  double lm = 0;
  for (int it = 0; it < kMaxNewton; ++it) {
    if (budget_spent(st, w, solves)) return FreeAngles::Failed;
    // J = ∂x/∂u.
    auto J = w.pJ.leftCols(nu);
    J.setZero();
    for (Index i = 0; i < n; ++i)
      if (w.pzi[uz(i)] >= 0) J(i, w.pzi[uz(i)]) = w.pzs[i];
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)];
      if (t < 0) continue;
      const Index k = na + 3 * j;
      const double mu = p.mu[j], ln = w.px[k + 2], co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
      J(k, t) = mu * ln * si;  // ∂(−μ λ_N d)/∂θ = −μ λ_N d⊥
      J(k + 1, t) = -mu * ln * co;
    }
    // out = rowᵀ J, using J's structure (one entry per row of x, two per angle column): the
    // products with J cost O(n) per row instead of O(n·nu).
    const auto times_j = [&](const auto& row, auto&& out) {
      out.setZero();
      for (Index i = 0; i < n; ++i)
        if (w.pzi[uz(i)] >= 0) out[w.pzi[uz(i)]] += row[i] * w.pzs[i];
      for (Index j = 0; j < nc; ++j) {
        const Index t = w.pthidx[uz(j)], k = na + 3 * j;
        if (t >= 0) out[t] += row[k] * J(k, t) + row[k + 1] * J(k + 1, t);
      }
    };
    // Row Jacobian (in pA) and the gradient of f in u.
    auto Jc = w.pA.topLeftCorner(ng, nu);
    for (Index g = 0; g < ng; ++g) times_j(w.R.row(w.pgrow[uz(g)]), Jc.row(g));
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)], g = t >= 0 ? perp_row(j) : -1;
      if (g < 0) continue;
      const double co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
      Jc(g, t) -= co * w.ps[3 * j] + si * w.ps[3 * j + 1];  // ∂d⊥/∂θ = −d: minus the speed
    }
    w.pgf.noalias() = w.Q0 * w.px;
    w.pgf -= w.q0;
    auto gu = w.pgu.head(nu);
    times_j(w.pgf, gu);
    // KKT residual with the current multipliers.
    w.pdu.head(nu) = gu;
    w.pdu.head(nu).noalias() += Jc.transpose() * nu_v;
    const double stat = inf_norm(w.pdu.head(nu));
    const double gtol = tol.grad * std::max(inf_norm(w.px), 1e-300);
    if (it > 0 && cmax <= tol.rows && stat <= gtol) {
      // Converged: the multipliers of all rows, as solve_rows leaves them.
      for (Index g = 0; g < ng; ++g) {
        const Index r = w.pgrow[uz(g)];
        w.nu[r] = nu_v[g];
        w.pgf.noalias() += w.R.row(r).transpose() * nu_v[g];
      }
      for (Index r = 0; r < ne; ++r) {
        const Index c = w.ppivot[uz(r)];
        if (c >= 0) w.nu[r] = -w.pgf[c];
      }
      w.px_prev = w.px;
      keep_warm();
      return FreeAngles::Converged;
    }
    // ∇x of the Lagrangian (velocity rows only: the eliminated ones hold identically in u).
    w.prhs = w.pgf;
    for (Index g = 0; g < ng; ++g) w.prhs.noalias() += w.R.row(w.pgrow[uz(g)]).transpose() * nu_v[g];
    // Hessian of the Lagrangian in u: Jᵀ Q0 J plus the curvature of x(u) and of the d⊥ rows.
    auto QJ = w.pQJ.leftCols(nu);
    QJ.setZero();
    for (Index i = 0; i < n; ++i)
      if (w.pzi[uz(i)] >= 0) QJ.col(w.pzi[uz(i)]) += w.pzs[i] * w.Q0.col(i);
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)], k = na + 3 * j;
      if (t >= 0) QJ.col(t) = J(k, t) * w.Q0.col(k) + J(k + 1, t) * w.Q0.col(k + 1);
    }
    auto H = w.pHu.topLeftCorner(nu, nu);
    H.setZero();
    for (Index i = 0; i < n; ++i)
      if (w.pzi[uz(i)] >= 0) H.row(w.pzi[uz(i)]) += w.pzs[i] * QJ.row(i);
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)], k = na + 3 * j;
      if (t >= 0) H.row(t) = J(k, t) * QJ.row(k) + J(k + 1, t) * QJ.row(k + 1);
    }
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)];
      if (t < 0) continue;
      const Index k = na + 3 * j, zn = w.pzi[uz(k + 2)];
      const double mu = p.mu[j], ln = w.px[k + 2], co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
      const double gd = co * w.prhs[k] + si * w.prhs[k + 1], gp = -si * w.prhs[k] + co * w.prhs[k + 1];
      H(t, t) += mu * ln * gd;  // ∂²(−μ λ_N d)/∂θ² = μ λ_N d
      H(t, zn) -= mu * gp;      // ∂²(−μ λ_N d)/∂θ∂λ_N = −μ d⊥
      H(zn, t) -= mu * gp;
      const Index g = perp_row(j);
      if (g < 0) continue;
      // d⊥(θ)·σ_T(x(u)): cross terms −ν dᵀ G_T J in row and column θ, and −ν d⊥·σ_T at (θ, θ).
      auto wv = w.pwv.head(nu);
      w.pgf = (co * w.G.row(3 * j) + si * w.G.row(3 * j + 1)).transpose();  // pgf is free here
      times_j(w.pgf, wv);
      const double nv = nu_v[g];
      H.row(t) -= nv * wv.transpose();
      H.col(t) -= nv * wv;
      H(t, t) -= nv * w.pcv[g];
    }
    // The step: min ½δᵀHδ + guᵀδ s.t. Jc δ + c = 0, by the method of multipliers on one factor of
    // H + Jcᵀ diag(ρ) Jc + εI (shifted when H is not positive definite on the rows' null space).
    for (Index g = 0; g < ng; ++g) {
      const double nrm = Jc.row(g).squaredNorm();
      w.rho_r[g] = nrm > 0 ? kRowPenalty * tol.base / nrm : 0;
    }
    auto Kr = w.Kp.topLeftCorner(nu, nu);
    // Levenberg–Marquardt shift: dropped after a full step (the next factor tries the bare
    // Hessian, climbing from there if it fails; lowering it tenfold a step instead kept the steps
    // short near the solution: random nc = 16, 7 -> 5 solves a tick, 114 -> 78 µs, the same optima),
    // raised after short steps or when the factor fails (H indefinite on the rows' null space). A cold
    // call's first step starts a tenth below the previous warm solve's first shift (w.plm): from zero it took
    // ~7 failed factorizations each tick to climb to the ~1e-2 relative a slowly varying piece needs.
    double shift = std::max(eps, it > 0 ? lm : warm ? kWarmFirstShift * tol.base : 0.1 * w.plm);
    // H + Jcᵀ diag(ρ) Jc once (in pHu, H's own storage: H is not needed again this step); each
    // attempt only adds its shift and factors.
    w.Rs.topLeftCorner(ng, nu) = w.rho_r.head(ng).cwiseSqrt().asDiagonal() * Jc;
    H.noalias() += w.Rs.topLeftCorner(ng, nu).transpose() * w.Rs.topLeftCorner(ng, nu);
    bool factored = false;
    // (Up to 12 factorizations: the deadline is read between them.)
    for (int attempt = 0; attempt < 12 && !factored && !past_deadline(w); ++attempt) {
      Kr = H;
      Kr.diagonal().array() += shift;
      Eigen::Ref<Eigen::MatrixXd> kref = w.Kp.topLeftCorner(nu, nu);
      Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(kref);
      factored = llt.info() == Eigen::Success;
      if (!factored) shift = std::max(10 * shift, 1e-8 * tol.base);
    }
    if (it == 0 && factored && !warm) w.plm = shift;
    lm = shift;
    ++solves;
    if (!factored) return FreeAngles::Failed;
    Eigen::Ref<Eigen::MatrixXd> kref = w.Kp.topLeftCorner(nu, nu);
    auto du = w.pdu.head(nu);
    auto qn = w.pgn.head(ng);
    auto res = w.pres.head(ng);
    // min ½δᵀHδ + with_grad·guᵀδ s.t. Jc δ + c = 0 (c = w.pcv), multipliers q from their start.
    const auto step_qp = [&](bool with_grad, auto&& d, auto&& q) {
      for (int mi = 0; mi < kMaxMultiplierIter; ++mi) {
        res = w.rho_r.head(ng).cwiseProduct(w.pcv.head(ng)) + q;
        if (with_grad) {
          d = -gu;
        } else {
          d.setZero();
        }
        d.noalias() -= Jc.transpose() * res;
        kref.triangularView<Eigen::Lower>().solveInPlace(d);
        kref.triangularView<Eigen::Lower>().transpose().solveInPlace(d);
        res = w.pcv.head(ng);
        res.noalias() += Jc * d;
        q += w.rho_r.head(ng).cwiseProduct(res);
        if (inf_norm(res) <= 0.01 * tol.rows + 1e-3 * inf_norm(w.pcv.head(ng))) break;
      }
    };
    qn = nu_v;
    step_qp(true, du, qn);
    if (!du.allFinite()) return FreeAngles::Failed;
    // At most a quarter turn per step; backtracking on the merit f + M‖c‖₁.
    double longest = 0;
    for (Index t = nz; t < nu; ++t) longest = std::max(longest, std::abs(du[t]));
    if (longest > 0.5) du *= 0.5 / longest, longest = 0.5;
    const double big_m = 2 * inf_norm(qn) + 1e-12;
    const double phi0 = objective_u() + big_m * w.pcv.head(ng).lpNorm<1>();
    auto u0 = w.pzp.head(nu);
    u0 = u;
    // The piece ends where a sliding contact stops (speed 0: held on the cone's boundary, then
    // possibly sticking) or lifts (λ_N = 0: breaking); the manifold is singular there (d is
    // undefined at zero speed), so a step that crosses is cut at the crossing and the contact's
    // mode changed, for the caller's active set to go on from.
    for (Index j = 0; j < nc; ++j) {
      const Index k = na + 3 * j;
      const double co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
      w.pgrad0[j] =
          w.pthidx[uz(j)] >= 0 && w.pcorner[uz(j)] == 0 ? co * w.ps[3 * j] + si * w.ps[3 * j + 1] : 0;
      w.pgrad[j] = w.pmodes[uz(j)] == Mode::Slide ? w.px[k + 2] : 0;
    }
    double tstep = 1;
    bool accepted = false;
    // u = u0 + t du, then second-order corrections back onto the rows (curved: the angles turn
    // the friction and the d⊥ rows), so that the merit does not reject a long step along the
    // piece. Returns the merit there.
    const auto trial = [&](double t) {
      u = u0 + t * du;
      cmax = eval_at(u);
      double phi = objective_u() + big_m * w.pcv.head(ng).lpNorm<1>();
      for (int soc = 0; soc < 3 && cmax > tol.rows && phi > phi0; ++soc) {
        auto dc = w.pwv.head(nu);
        auto qc = w.pc.head(ng);
        qc.setZero();
        step_qp(false, dc, qc);
        if (!dc.allFinite()) break;
        u += dc;
        cmax = eval_at(u);
        phi = objective_u() + big_m * w.pcv.head(ng).lpNorm<1>();
      }
      return phi;
    };
    const double phi_tol = 1e-12 * (1 + std::abs(phi0));
    for (int ls = 0; ls < 24; ++ls, tstep *= 0.5) {
      // Trials are not counted as solves, but with their corrections they cost several.
      if (past_deadline(w)) return FreeAngles::Failed;
      double phi = trial(tstep);
      double tcross = 2;
      Index jcross = -1;
      bool speed_cross = false;
      for (Index j = 0; j < nc; ++j) {
        const Index k = na + 3 * j;
        if (w.pgrad0[j] > 0) {
          const double sp = std::cos(w.ptheta[j]) * w.ps[3 * j] + std::sin(w.ptheta[j]) * w.ps[3 * j + 1];
          if (sp < 0) {
            const double tc = tstep * w.pgrad0[j] / (w.pgrad0[j] - sp);
            if (tc < tcross) tcross = tc, jcross = j, speed_cross = true;
          }
        }
        if (w.pgrad[j] > 0 && w.px[k + 2] < 0) {
          const double tc = tstep * w.pgrad[j] / (w.pgrad[j] - w.px[k + 2]);
          if (tc < tcross) tcross = tc, jcross = j, speed_cross = false;
        }
      }
      if (jcross >= 0) {
        // Cut at the crossing; taken only if the merit falls there too.
        phi = trial(tcross);
        if (phi > phi0 + phi_tol && cmax > tol.rows) {
          tstep = 2 * tcross;  // halved next
          continue;
        }
        if (speed_cross) {
          w.pcorner[uz(jcross)] = 1;
        } else {
          w.pmodes[uz(jcross)] = Mode::Break;
          w.pcorner[uz(jcross)] = 0;
        }
        w.px_prev = w.px;
        return FreeAngles::Changed;
      }
      if (phi <= phi0 + phi_tol || cmax <= tol.rows) {
        accepted = true;
        break;
      }
    }
    if (!accepted) return FreeAngles::Failed;
    lm = tstep >= 1 ? 0.0 : std::max(10 * lm, 1e-6 * tol.base);
    nu_v = qn;
  }
  return FreeAngles::Failed;
}

// Active-set corrections; returns how many were made. Primal ones (an inequality of the piece
// violated) always; dual ones (a held inequality whose multiplier has the wrong sign, so that
// releasing it lowers the objective) only when `dual`, i.e. once the angles are stationary: a
// multiplier at a non-stationary angle says nothing about the piece's optimum.
int correct_guess(const Problem& p, Workspace& w, const Tolerances& tol, bool dual, int& early_sticks) {
  const Index na = w.dims.na, nc = w.dims.nc;
  int changes = 0;
  for (Index j = 0; j < nc; ++j) {
    const Index k = na + 3 * j;
    const Eigen::Vector3d l = w.px.segment<3>(k), s = w.ps.segment<3>(3 * j);
    const double mu = p.mu[j];
    Mode& m = w.pmodes[uz(j)];
    signed char& corner = w.pcorner[uz(j)];
    const Index r = w.prow[uz(j)];
    switch (m) {
      case Mode::Stick:
        if (std::hypot(l.x(), l.y()) > mu * l.z() + tol.lambda) {
          // Outside the cone: slide, the friction force opposing the slip (along −λ_T).
          m = Mode::Slide, corner = 0, ++changes;
          w.ptheta[j] = std::atan2(-l.y(), -l.x());
        } else if (l.z() < -tol.lambda) {
          m = Mode::Break, corner = 0, ++changes;
        }
        break;
      case Mode::Break:
        if (corner == 0) {
          // Penetrating: hold it at σ_N = 0 first (the corner of break, stick and slide).
          if (s.z() < -tol.sigma) corner = 1, ++changes;
        } else if (dual && w.nu[r + 3] > tol.grad) {
          corner = 0, ++changes;  // σ_N ≥ 0 is not binding: a plain break
        } else if (dual) {
          // Does the objective fall when the contact starts pushing? The pieces next to the corner
          // are sliding along σ_T (λ = t(−μd, 1)) or, when σ_T = 0, sticking (λ anywhere in the
          // cone); along λ-direction u the objective changes by −ν·u (∇f = −ν on these rows).
          const Eigen::Vector3d nu = w.nu.segment<3>(r);
          const double st_norm = std::hypot(s.x(), s.y());
          if (st_norm > tol.sigma) {
            const double dx = s.x() / st_norm, dy = s.y() / st_norm;
            if (nu.z() - mu * (dx * nu.x() + dy * nu.y()) > tol.grad) {
              m = Mode::Slide, corner = 0, ++changes;
              w.ptheta[j] = std::atan2(dy, dx);
            }
          } else if (nu.z() + mu * std::hypot(nu.x(), nu.y()) > tol.grad) {
            m = Mode::Stick, corner = 0, ++changes;
          }
        }
        break;
      case Mode::Slide: {
        const double speed = std::cos(w.ptheta[j]) * s.x() + std::sin(w.ptheta[j]) * s.y();
        const double co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
        if (l.z() < -tol.lambda) {
          m = Mode::Break, corner = 0, ++changes;
        } else if (corner == 0) {
          // Moving backwards: hold it at zero speed, on the cone's boundary.
          if (mu > 0 && speed < -tol.sigma) corner = 1, ++changes;
        } else if (dual && co * w.nu[r + 3] + si * w.nu[r + 4] > tol.grad) {
          corner = 0, ++changes;  // speed ≥ 0 is not binding: a plain slide
        } else if ((dual || early_sticks > 0) && co * w.nu[r] + si * w.nu[r + 1] > tol.grad) {
          // The force wants inside the cone: sticking. At a non-stationary angle the multiplier
          // says little about the piece's optimum, but the switch usually pays (turning the angle
          // first costs solves); it is allowed a few times only, since it can cycle (stick
          // outside the cone -> slide -> held -> stick ...) without ever turning the angle.
          if (!dual) --early_sticks;
          m = Mode::Stick, corner = 0, ++changes;
        }
        break;
      }
    }
  }
  // A tie needs an angle to hold it.
  if (w.ptied >= 0 && !any_angle(p, w)) w.ptied = -1, ++changes;
  // The actuators only once the contacts are settled, and one bound at a time (the worst), as a
  // primal active-set method does: changing many at once from a point that is about to change
  // anyway sends the guess far from the solution.
  if (changes > 0) return changes;
  Index worst = -1;
  double worst_v = 0;
  signed char worst_a = 0;
  for (Index i = 0; i < na; ++i) {
    if (w.pact[uz(i)] != 0 || i == w.ptied) continue;
    const double lo = p.lambda_a_min[i], hi = p.lambda_a_max[i];
    const double below = bounded_below(lo) ? lo - w.px[i] : 0.0;
    const double above = bounded_above(hi) ? w.px[i] - hi : 0.0;
    if (below > tol.lambda && below > worst_v) worst = i, worst_v = below, worst_a = -1;
    if (above > tol.lambda && above > worst_v) worst = i, worst_v = above, worst_a = 1;
  }
  Index row = 0;
  for (Index i = 0; dual && worst < 0 && i < na; ++i) {
    const signed char a = w.pact[uz(i)];
    if (a == 0) continue;
    // ∇f + ν eᵢ = 0 at the bound: a lower bound holds only while ν ≤ 0 (the objective pushes down).
    const double nu = w.nu[row++];
    const double wrong = a < 0 ? nu : -nu;
    if (wrong > tol.grad && wrong > worst_v) worst = i, worst_v = wrong, worst_a = 0;
  }
  if (worst >= 0) {
    ++changes;
    // No room for another row (a sliding piece with most actuators at bounds): the bound is met
    // by turning the sliding angles instead, the optimum over the angles then lies on it.
    if (w.psearch && worst_a != 0 && w.ptied < 0 && build_rows(p, w) + 1 > na + 3 * nc && any_angle(p, w)) {
      w.ptied = worst;
      w.ptied_sign = worst_a;
    } else {
      w.pact[uz(worst)] = worst_a;
    }
  }
  return changes;
}

// Sensitivity bounds of the analytic Hessian's multiplier iteration: rows met to this fraction of
// their scale, and the iterate settled to this fraction of its size (else finite differences). The
// iterate settles in 2–3 steps to a rounding floor of ~1e-8 (the stiff row penalty's cancellation).
constexpr double kSensitivityRows = 1e-11;
constexpr double kSensitivityDrift = 1e-6;

// The Hessian of V(θ) = min f(x) s.t. R(θ) x = r(θ) over the sliding angles, at the solution the last
// solve_rows left (w.px, w.ps, w.nu, and its factor still in Kp). In the reduced variables
// (x = px0 + Z(θ) z, velocity rows c(z, θ) = R(θ) x − r(θ) with multipliers π, L = f + πᵀc):
//   d²V/dθ² = L_θθ + L_θz z_θ + c_θᵀ π_θ,   [ZᵀQ0Z  Aᵀ; A  0] (z_θ, π_θ) = −(L_zθ, c_θ),
// i.e. the piece's own equality QP with another gradient, solved by the same method of multipliers
// on the same factor: a few back-substitutions per angle instead of one re-solve each (the finite
// differences did that). The second derivatives are the free-angle Newton's (x and the d⊥ rows are
// bilinear in λ_N and d). Writes w.pH (identity rows for contacts without an angle) and, with a
// tied actuator, ∇θ of its value into w.pdh. False when there is no valid factor or the iteration
// does not settle (rows that turn inconsistent with the angle, a direction the objective does not
// bound): the caller then falls back to finite differences.
bool analytic_angle_hessian(const Problem& p, Workspace& w, const Tolerances& tol) {
  const Index nz = w.pfact_nz, ng = w.pfact_ng;
  if (nz < 0 || ng < 0) return false;
  const Index na = w.dims.na, nc = w.dims.nc, n = w.px.size();
  // Angles in columns 0..nt−1; each velocity row's index among the piece's velocity rows.
  Index nt = 0;
  for (Index j = 0; j < nc; ++j) w.pthidx[uz(j)] = has_angle(p, w, j) ? nt++ : -1;
  if (nt == 0) return false;
  for (auto& g : w.prowg) g = -1;
  for (Index g = 0; g < ng; ++g) w.prowg[uz(w.pgrow[uz(g)])] = g;
  const auto perp_row = [&](Index j) -> Index {
    return w.pcorner[uz(j)] == 0 ? w.prowg[uz(w.prow[uz(j)] + 3)] : -1;
  };
  // ℓ = ∇x L with the velocity rows (the eliminated rows hold identically in z and θ).
  Eigen::VectorXd& l = w.prhs;
  l.noalias() = w.Q0 * w.px;
  l -= w.q0;
  for (Index g = 0; g < ng; ++g) {
    const Index r = w.pgrow[uz(g)];
    l.noalias() += w.R.row(r).transpose() * w.nu[r];
  }
  // ∂x/∂θ of contact j: J_θ = −μ λ_N d⊥ on its two tangential entries.
  const auto jt = [&](Index j, int c) {
    const double mu_ln = p.mu[j] * w.px[w.dims.na + 3 * j + 2];
    return c == 0 ? mu_ln * std::sin(w.ptheta[j]) : -mu_ln * std::cos(w.ptheta[j]);
  };
  // d·G_T of contact j at entry i of x (∂d⊥/∂θ = −d).
  const auto dgt = [&](Index j, Index i) {
    return std::cos(w.ptheta[j]) * w.G(3 * j, i) + std::sin(w.ptheta[j]) * w.G(3 * j + 1, i);
  };
  auto Bz = w.psb.topLeftCorner(nz, nt);
  auto Cg = w.psc.topLeftCorner(ng, nt);
  auto Lt = w.pH.topLeftCorner(nt, nt);  // L_θθ, compacted (expanded to the contacts at the end)
  Bz.setZero();
  for (Index j = 0; j < nc; ++j) {
    const Index t = w.pthidx[uz(j)];
    if (t < 0) continue;
    const Index k = na + 3 * j, zn = w.pzi[uz(k + 2)];
    const double mu = p.mu[j], ln = w.px[k + 2], co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
    const double j0 = jt(j, 0), j1 = jt(j, 1);
    const Index gp = perp_row(j);
    const double pig = gp >= 0 ? w.nu[w.pgrow[uz(gp)]] : 0.0;
    // L_zθ = Zᵀ Q0 J_θ + ℓ·∂²x/∂z∂θ (λ_N column) − π⊥ Zᵀ(d·G_T)ᵀ.
    for (Index i = 0; i < n; ++i) {
      const Index zi = w.pzi[uz(i)];
      if (zi < 0) continue;
      double v = j0 * w.Q0(i, k) + j1 * w.Q0(i, k + 1);
      if (gp >= 0) v -= pig * dgt(j, i);
      Bz(zi, t) += w.pzs[i] * v;
    }
    Bz(zn, t) -= mu * (-si * l[k] + co * l[k + 1]);
    // c_θ = R J_θ, plus ∂(d⊥)/∂θ·σ_T = −speed on the contact's own d⊥ row.
    for (Index g = 0; g < ng; ++g) {
      const Index r = w.pgrow[uz(g)];
      Cg(g, t) = j0 * w.R(r, k) + j1 * w.R(r, k + 1);
    }
    if (gp >= 0) Cg(gp, t) -= co * w.ps[3 * j] + si * w.ps[3 * j + 1];
    // L_θθ: J_θᵀ Q0 J_θ', ℓ·∂²x/∂θ² = μ λ_N d·ℓ_T, and the d⊥ row's own curvature −π⊥ d⊥·σ_T.
    for (Index s = 0; s < nc; ++s) {
      const Index u = w.pthidx[uz(s)];
      if (u < 0) continue;
      const Index ks = na + 3 * s;
      const double s0 = jt(s, 0), s1 = jt(s, 1);
      Lt(t, u) = j0 * (s0 * w.Q0(k, ks) + s1 * w.Q0(k, ks + 1)) +
                 j1 * (s0 * w.Q0(k + 1, ks) + s1 * w.Q0(k + 1, ks + 1));
    }
    Lt(t, t) += mu * ln * (co * l[k] + si * l[k + 1]);
    if (gp >= 0) {
      const Index r = w.pgrow[uz(gp)];
      Lt(t, t) -= pig * (w.R.row(r).dot(w.px) - w.rr[r]);
    }
  }
  // The d⊥ rows' cross terms: −π⊥_s (d_s·G_T,s) J_θt in (s, t) and (t, s).
  for (Index s = 0; s < nc; ++s) {
    const Index u = w.pthidx[uz(s)], gp = u >= 0 ? perp_row(s) : -1;
    if (gp < 0) continue;
    const double pig = w.nu[w.pgrow[uz(gp)]];
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)];
      if (t < 0) continue;
      const Index k = na + 3 * j;
      const double v = pig * (dgt(s, k) * jt(j, 0) + dgt(s, k + 1) * jt(j, 1));
      Lt(u, t) -= v;
      Lt(t, u) -= v;
    }
  }
  // (z_θ, π_θ) by the method of multipliers on the piece's factor, from zero, with its proximal term.
  auto Zt = w.psz.topLeftCorner(nz, nt);
  auto Zp = w.psz_prev.topLeftCorner(nz, nt);
  auto Yt = w.psy.topLeftCorner(ng, nt);
  auto Res = w.psr.topLeftCorner(ng, nt);
  const auto A = w.pA.topLeftCorner(ng, nz);
  const auto rho = w.rho_r.head(ng);
  Eigen::Ref<Eigen::MatrixXd> kr = w.Kp.topLeftCorner(nz, nz);
  const double eps = kProx * tol.base;
  const double a_scale = ng > 0 ? A.cwiseAbs().maxCoeff() : 0.0;
  const double c_scale = ng > 0 ? Cg.cwiseAbs().maxCoeff() : 0.0;
  Zt.setZero();
  Yt.setZero();
  bool done = false;
  for (int it = 0; it < kMaxMultiplierIter && !done; ++it) {
    Zp = Zt;
    Zt = eps * Zp - Bz;
    if (ng > 0) {
      Res = rho.asDiagonal() * Cg + Yt;
      Zt.noalias() -= A.transpose() * Res;
    }
    kr.triangularView<Eigen::Lower>().solveInPlace(Zt);
    kr.triangularView<Eigen::Lower>().transpose().solveInPlace(Zt);
    const double z_size = Zt.cwiseAbs().maxCoeff();
    if (!std::isfinite(z_size)) return false;
    double res = 0;
    if (ng > 0) {
      Res = Cg;
      Res.noalias() += A * Zt;
      Yt += rho.asDiagonal() * Res;
      res = Res.cwiseAbs().maxCoeff();
    }
    const double drift = (Zt - Zp).cwiseAbs().maxCoeff();
    done = res <= kSensitivityRows * (c_scale + a_scale * z_size) && drift <= kSensitivityDrift * z_size;
  }
  if (!done) return false;
  // d²V/dθ² = L_θθ + L_zθᵀ z_θ + c_θᵀ π_θ, symmetrized.
  Lt.noalias() += Bz.transpose() * Zt;
  if (ng > 0) Lt.noalias() += Cg.transpose() * Yt;
  for (Index a = 0; a < nt; ++a)
    for (Index b = 0; b < a; ++b) Lt(a, b) = Lt(b, a) = 0.5 * (Lt(a, b) + Lt(b, a));
  if (!Lt.allFinite()) return false;
  if (w.ptied >= 0) {
    const Index zi = w.pzi[uz(w.ptied)];
    for (Index j = 0; j < nc; ++j) {
      const Index t = w.pthidx[uz(j)];
      w.pdh[j] = t >= 0 && zi >= 0 ? w.ptied_sign * w.pzs[w.ptied] * Zt(zi, t) : 0.0;
    }
  }
  // Expanded to the contacts in place, from the last one down: entry (a, b) reads (ta ≤ a, tb ≤ b),
  // not yet overwritten.
  for (Index a = nc - 1; a >= 0; --a) {
    const Index ta = w.pthidx[uz(a)];
    for (Index b = nc - 1; b >= 0; --b) {
      const Index tb = w.pthidx[uz(b)];
      w.pH(a, b) = ta >= 0 && tb >= 0 ? w.pH(ta, tb) : (a == b ? 1.0 : 0.0);
    }
  }
  return true;
}

// The same Hessian (and ∇θ of a tied actuator's value) by forward differences of the envelope
// gradient, one solve per sliding angle from w.px_save, w.pgrad0, w.ptheta0 (the base point).
bool fd_angle_hessian(const Problem& p, const Settings& st, Workspace& w, const Tolerances& tol,
                      int& solves) {
  const Index nc = w.dims.nc;
  const double h0 = w.ptied >= 0 ? tied_value(p, w) : 0.0;
  w.pH.setZero();
  w.pdh.setZero();
  for (Index a = 0; a < nc; ++a) {
    if (!has_angle(p, w, a)) {
      w.pH(a, a) = 1;
      continue;
    }
    if (budget_spent(st, w, solves)) return false;
    w.ptheta[a] = w.ptheta0[a] + kAngleStep;
    w.px_prev = w.px_save;
    if (!evaluate(p, w, tol, solves)) return false;  // (w.ptheta left as it is, as before)
    angle_gradients(p, w);
    for (Index b = 0; b < nc; ++b)
      if (has_angle(p, w, b)) w.pH(b, a) = (w.pgrad[b] - w.pgrad0[b]) / kAngleStep;
    if (w.ptied >= 0) w.pdh[a] = (tied_value(p, w) - h0) / kAngleStep;
    w.ptheta[a] = w.ptheta0[a];
  }
  for (Index a = 0; a < nc; ++a)
    for (Index b = 0; b < a; ++b) w.pH(a, b) = w.pH(b, a) = 0.5 * (w.pH(a, b) + w.pH(b, a));
  return true;
}

// The angle Hessian at the current solution (the base point saved in w.px_save, w.pgrad0,
// w.ptheta0): analytic on the piece's factor when `analytic`, else (or when that fails) by finite
// differences. Kp is free afterwards.
bool angle_hessian(const Problem& p, const Settings& st, Workspace& w, const Tolerances& tol, int& solves,
                   bool analytic) {
  const bool ok = (analytic && analytic_angle_hessian(p, w, tol)) || fd_angle_hessian(p, st, w, tol, solves);
  w.pfact_nz = w.pfact_ng = -1;
  return ok;
}

// With one sliding angle the differences cost one re-solve, which the kept Hessian's extra steps
// use up (franka_sanding, quantized readings: 1.3 angle steps a tick instead of 1), and its
// outcomes got worse there (13 of 60 variations within bounds instead of 29).
constexpr int kReuseMinAngles = 2;

int count_angles(const Problem& p, const Workspace& w) noexcept {
  int n = 0;
  for (Index j = 0; j < w.dims.nc; ++j) n += has_angle(p, w, j) ? 1 : 0;
  return n;
}

bool kept_hessian_matches(const Workspace& w) noexcept {
  return w.pH_keep_valid && w.pH_keep_modes == w.pmodes && w.pH_keep_corner == w.pcorner &&
         w.pH_keep_act == w.pact;
}

// BFGS update of the kept Hessian with the last step (from w.ptheta0 to w.ptheta, the gradient
// from w.pgrad0 to w.pgrad). False when the step shows no positive curvature along it.
bool secant_update(Workspace& w) noexcept {
  w.pqs = w.ptheta - w.ptheta0;
  w.pqy = w.pgrad - w.pgrad0;
  const double sy = w.pqs.dot(w.pqy);
  w.pqhs.noalias() = w.pH_keep * w.pqs;
  const double shs = w.pqs.dot(w.pqhs);
  if (!(sy > 1e-12 * w.pqs.norm() * w.pqy.norm()) || !(shs > 0)) return false;
  // Element by element: an outer product of expressions could evaluate them into temporaries.
  const Index nc = w.dims.nc;
  for (Index b = 0; b < nc; ++b)
    for (Index a = 0; a < nc; ++a) w.pH_keep(a, b) += w.pqy[a] * w.pqy[b] / sy - w.pqhs[a] * w.pqhs[b] / shs;
  return true;
}

void keep_hessian(Workspace& w) noexcept {
  w.pH_keep = w.pH;
  w.pH_keep_modes = w.pmodes;
  w.pH_keep_corner = w.pcorner;
  w.pH_keep_act = w.pact;
  w.pH_keep_valid = true;
}

// The Newton step on the angles from the base point (w.ptheta0, w.pgrad0, objective v0) with the
// Hessian in w.pH, and its backtracking line search. True with the accepted point evaluated.
bool newton_search(const Problem& p, const Settings& st, Workspace& w, const Tolerances& tol, int& solves,
                   double v0, int tries, bool check_flat) {
  const Index nc = w.dims.nc;
  // Newton when the Hessian is positive definite; otherwise (V is concave in some angle, common
  // on the cone's boundary) the steepest descent, scaled to the longest step allowed: a Newton step
  // shifted into definiteness would crawl (0.02 rad per solve) across a concave stretch.
  w.pgrad = -w.pgrad0;
  {
    Eigen::Ref<Eigen::MatrixXd> h = w.Kp.topLeftCorner(nc, nc);
    h = w.pH;
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(h);
    if (llt.info() == Eigen::Success) {
      h.triangularView<Eigen::Lower>().solveInPlace(w.pgrad);
      h.triangularView<Eigen::Lower>().transpose().solveInPlace(w.pgrad);
    } else {
      const double g = inf_norm(w.pgrad);
      if (!(g > 0)) return false;
      w.pgrad *= 0.5 / g;
    }
  }
  for (Index j = 0; j < nc; ++j)
    if (!has_angle(p, w, j)) w.pgrad[j] = 0;
  if (!w.pgrad.allFinite()) return false;
  const double longest = inf_norm(w.pgrad);
  if (longest > 0.5) w.pgrad *= 0.5 / longest;  // a quarter turn at most per step
  const double slope = w.pgrad0.dot(w.pgrad);
  // Newton's predicted decrease −slope/2 within the objective's noise (the pieces' solves are
  // good to ~1e-8, measured: a predicted 2e-14 relative decrease the line search could not show):
  // the point is stationary to working precision (the caller decides, by the gradient).
  w.pflat = check_flat && -0.5 * slope <= kObjectiveNoise * (1 + std::abs(v0));
  if (w.pflat) return false;
  double t = 1;
  for (int ls = 0; ls < tries; ++ls, t *= 0.5) {
    if (budget_spent(st, w, solves)) return false;
    w.ptheta = w.ptheta0 + t * w.pgrad;
    w.px_prev = w.px_save;
    if (!evaluate(p, w, tol, solves)) return false;
    if (objective_of(w, w.px) <= v0 + 1e-4 * t * slope + kObjectiveRounding * (1 + std::abs(v0))) return true;
  }
  return false;
}

// Newton step on the sliding angles from the current solution (w.px, w.nu, w.pgrad), with the
// analytic Hessian (finite differences when it fails) or the finite differences, and a
// backtracking line search on the objective. Leaves the accepted point evaluated. False when no
// decrease could be found or the solve budget ran out.
bool angle_newton_step(const Problem& p, const Settings& st, Workspace& w, const Tolerances& tol, int& solves,
                       bool analytic, bool near_floor) {
  // The kept finite-difference Hessian of this piece (polish_reuse_hessian): on the call's first
  // step as it is, on the next ones updated with the step just taken from it.
  bool reuse = st.polish_reuse_hessian && w.pH_warm && !analytic && !w.psearch &&
               w.pH_steps < st.polish_reuse_hessian_steps && count_angles(p, w) >= kReuseMinAngles &&
               kept_hessian_matches(w) && (w.pH_steps == 0 || (w.pH_quasi && secant_update(w)));
  w.pH_quasi = false;
  w.pflat = false;
  w.px_save = w.px;
  w.pgrad0 = w.pgrad;
  w.ptheta0 = w.ptheta;
  const double v0 = objective_of(w, w.px);
  if (reuse) {
    ++w.pH_steps;
    w.pH = w.pH_keep;
    // A kept Hessian whose full step does not decrease the objective is no longer this point's:
    // no backtracking on it.
    if (newton_search(p, st, w, tol, solves, v0, 1, true)) {
      w.pH_quasi = true;
      return true;
    }
    // Flat near the gradient's precision floor: the polish accepts the base point (w.pflat).
    if (w.pflat && near_floor) return false;
    w.pflat = false;  // else a fresh Hessian's step, which never reports flat
    // No decrease with it: this point's own Hessian, from the base point evaluated again.
    w.pH_keep_valid = false;
    if (budget_spent(st, w, solves)) return false;
    w.ptheta = w.ptheta0;
    w.px_prev = w.px_save;
    if (!evaluate(p, w, tol, solves)) return false;
    angle_gradients(p, w);
    w.px_save = w.px;
    w.pgrad0 = w.pgrad;
  }
  // Hessian over the sliding contacts (the others get an identity row).
  if (!angle_hessian(p, st, w, tol, solves, analytic)) return false;
  if (!analytic) keep_hessian(w);
  return newton_search(p, st, w, tol, solves, v0, 8, false);
}

enum class TieStep { Converged, Stepped, Failed };

// With an actuator bound tied to the angles: one SQP step on min V(θ) s.t. h(θ) = 0 (h the tied
// value), with the Hessian of V and ∇h as for the plain angle step, and a backtracking
// line search on V + M|h|. Converged: h ≈ 0 and ∇V + mult ∇h ≈ 0, the base point re-evaluated and
// mult (≥ 0 when the bound binds) returned. Expects w.pgrad = ∇V at the current solution.
TieStep tied_newton_step(const Problem& p, const Settings& st, Workspace& w, const Tolerances& tol,
                         double gtol, int& solves, double& mult, bool analytic) {
  const Index nc = w.dims.nc;
  w.px_save = w.px;
  w.pgrad0 = w.pgrad;
  w.ptheta0 = w.ptheta;
  const double v0 = objective_of(w, w.px), h0 = tied_value(p, w);
  if (!angle_hessian(p, st, w, tol, solves, analytic)) return TieStep::Failed;
  // u = H⁻¹∇V (in pgrad), v = H⁻¹∇h (in pv), H shifted until positive definite.
  double shift = 0;
  const double hscale = std::max(inf_norm(w.pH.diagonal()), 1e-300);
  for (int attempt = 0;; ++attempt) {
    if (attempt == 12) return TieStep::Failed;
    Eigen::Ref<Eigen::MatrixXd> h = w.Kp.topLeftCorner(nc, nc);
    h = w.pH;
    h.diagonal().array() += shift;
    Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(h);
    if (llt.info() == Eigen::Success) {
      w.pgrad = w.pgrad0;
      w.pv = w.pdh;
      h.triangularView<Eigen::Lower>().solveInPlace(w.pgrad);
      h.triangularView<Eigen::Lower>().transpose().solveInPlace(w.pgrad);
      h.triangularView<Eigen::Lower>().solveInPlace(w.pv);
      h.triangularView<Eigen::Lower>().transpose().solveInPlace(w.pv);
      break;
    }
    shift = shift == 0 ? 1e-6 * hscale : shift * 10;
  }
  const double avv = w.pdh.dot(w.pv);
  if (!(std::abs(avv) > 0) || !std::isfinite(avv)) return TieStep::Failed;
  // Step d = −H⁻¹(∇V + mult ∇h) with ∇hᵀd = −h.
  mult = (h0 - w.pdh.dot(w.pgrad)) / avv;
  const double stat = inf_norm(w.pgrad0 + mult * w.pdh);
  if (std::abs(h0) <= tol.lambda && stat <= std::max(gtol, 1e-6 * inf_norm(w.pgrad0))) {
    w.ptheta = w.ptheta0;
    w.px_prev = w.px_save;
    if (!evaluate(p, w, tol, solves)) return TieStep::Failed;
    angle_gradients(p, w);
    return TieStep::Converged;
  }
  w.pgrad = -(w.pgrad + mult * w.pv);
  for (Index j = 0; j < nc; ++j)
    if (!has_angle(p, w, j)) w.pgrad[j] = 0;
  const double longest = inf_norm(w.pgrad);
  if (longest > 0.5) w.pgrad *= 0.5 / longest;
  const double big_m = 2 * std::abs(mult) + 1e-12;
  const double phi0 = v0 + big_m * std::abs(h0);
  const double slope = w.pgrad0.dot(w.pgrad) - big_m * std::abs(h0);
  double t = 1;
  for (int ls = 0; ls < 8; ++ls, t *= 0.5) {
    if (budget_spent(st, w, solves)) return TieStep::Failed;
    w.ptheta = w.ptheta0 + t * w.pgrad;
    w.px_prev = w.px_save;
    if (!evaluate(p, w, tol, solves)) return TieStep::Failed;
    const double phi = objective_of(w, w.px) + big_m * std::abs(tied_value(p, w));
    if (phi <= phi0 + 1e-4 * t * std::min(slope, 0.0) + 1e-14 * (1 + std::abs(v0))) return TieStep::Stepped;
  }
  return TieStep::Failed;
}

// The scale of Q0's diagonal (Tolerances::base).
double hessian_scale(const Workspace& w) { return std::max(w.Q0.diagonal().mean(), 1e-300); }

// The objective's gradient scale at an iterate of size x_size (‖x‖∞): max(‖q0‖∞, base · x_size).
double gradient_scale(const Workspace& w, double base, double x_size) {
  return std::max(inf_norm(w.q0), base * x_size);
}

// The solve's tolerances at the scale of the current start (w.px_prev) and velocities (w.ps).
void update_tolerances(const Problem& p, const Settings& st, const Workspace& w, Tolerances& tol) {
  const double xs = std::max(inf_norm(w.px_prev), 1e-300);
  const double ss = std::max(inf_norm(p.g), inf_norm(w.ps));
  const double gs = gradient_scale(w, tol.base, xs);
  tol.lambda = st.eps_abs + st.eps_rel * xs;
  tol.sigma = st.eps_abs + st.eps_rel * ss;
  tol.rows = 0.1 * std::min(tol.lambda, tol.sigma);
  tol.grad = st.eps_abs + st.eps_rel * gs;
}

// w.modes from the guess: zero speed on the cone's boundary (a held slide) is sticking.
void set_reported_modes(Workspace& w) {
  for (std::size_t j = 0; j < w.pmodes.size(); ++j) {
    const bool held = w.pmodes[j] == Mode::Slide && w.pcorner[j] != 0;
    w.modes[j] = held ? Mode::Stick : w.pmodes[j];
  }
}

// The solution of the piece onto the exact sets, into the splitting copies and multipliers.
void write_solution(const Problem& p, Workspace& w) {
  const Index na = w.dims.na, nc = w.dims.nc;
  w.xhat = w.px;
  w.y.setZero();
  w.ys.setZero();
  Index row = 0;
  for (Index i = 0; i < na; ++i) {
    const double lo = p.lambda_a_min[i], hi = p.lambda_a_max[i];
    if (w.pact[uz(i)] != 0) {
      w.xhat[i] = w.pact[uz(i)] < 0 ? lo : hi;
      w.y[i] = w.nu[row++];
    } else {
      w.xhat[i] = std::clamp(w.px[i], lo, hi);
    }
  }
  for (Index j = 0; j < nc; ++j) {
    const Index k = na + 3 * j, r = w.prow[uz(j)];
    const double mu = p.mu[j];
    const Eigen::Vector3d s = w.ps.segment<3>(3 * j);
    switch (w.pmodes[uz(j)]) {
      case Mode::Break:
        w.xhat.segment<3>(k).setZero();
        w.shat.segment<3>(3 * j) = Eigen::Vector3d(s.x(), s.y(), std::max(0.0, s.z()));
        w.y.segment<3>(k) = w.nu.segment<3>(r);
        if (w.pcorner[uz(j)] != 0) {
          w.shat[3 * j + 2] = 0;
          w.ys[3 * j + 2] = w.nu[r + 3];
        }
        break;
      case Mode::Stick:
        w.xhat.segment<3>(k) = project_cone(w.px.segment<3>(k), mu);
        w.shat.segment<3>(3 * j).setZero();
        w.ys.segment<3>(3 * j) = w.nu.segment<3>(r);
        break;
      case Mode::Slide: {
        const double co = std::cos(w.ptheta[j]), si = std::sin(w.ptheta[j]);
        const double ln = std::max(0.0, w.px[k + 2]);
        w.xhat.segment<3>(k) = Eigen::Vector3d(-mu * ln * co, -mu * ln * si, ln);
        w.y[k] = w.nu[r];
        w.y[k + 1] = w.nu[r + 1];
        w.y[k + 2] = mu * (co * w.nu[r] + si * w.nu[r + 1]);
        w.ys[3 * j + 2] = w.nu[r + 2];
        if (w.pcorner[uz(j)] != 0) {
          w.shat.segment<3>(3 * j).setZero();
          w.ys[3 * j] = w.nu[r + 3];
          w.ys[3 * j + 1] = w.nu[r + 4];
        } else if (mu > 0) {
          const double speed = std::max(0.0, co * s.x() + si * s.y());
          w.shat.segment<3>(3 * j) = Eigen::Vector3d(speed * co, speed * si, 0);
          w.ys[3 * j] = -si * w.nu[r + 3];
          w.ys[3 * j + 1] = co * w.nu[r + 3];
        } else {
          w.shat.segment<3>(3 * j) = Eigen::Vector3d(s.x(), s.y(), 0);
        }
        break;
      }
    }
  }
  set_reported_modes(w);
}

}  // namespace

void guess_from_iterate(const Problem& p, Workspace& w) noexcept {
  const Index na = w.dims.na, nc = w.dims.nc;
  for (Index i = 0; i < na; ++i) {
    const double v = w.xhat[i];
    w.pact[uz(i)] = (bounded_below(p.lambda_a_min[i]) && v <= p.lambda_a_min[i])   ? -1
                    : (bounded_above(p.lambda_a_max[i]) && v >= p.lambda_a_max[i]) ? 1
                                                                                   : 0;
  }
  for (Index j = 0; j < nc; ++j) {
    w.pmodes[uz(j)] = w.modes[uz(j)];
    // A breaking contact projected onto σ̂_N = 0 is at the corner (penetration clipped).
    w.pcorner[uz(j)] = w.modes[uz(j)] == Mode::Break && w.shat[3 * j + 2] == 0 ? 1 : 0;
    const Eigen::Vector3d s = w.shat.segment<3>(3 * j), l = w.xhat.segment<3>(na + 3 * j);
    const double lt = std::hypot(l.x(), l.y());
    if (w.modes[uz(j)] == Mode::Stick && p.mu[j] > 0 && l.z() > 0 && lt >= p.mu[j] * l.z() * (1 - 1e-9)) {
      // Sticking on the cone's boundary: the corner of stick and slide.
      w.pmodes[uz(j)] = Mode::Slide;
      w.pcorner[uz(j)] = 1;
      w.ptheta[j] = std::atan2(-l.y(), -l.x());
      continue;
    }
    if (w.modes[uz(j)] != Mode::Slide) continue;
    if (s.head<2>().squaredNorm() > 0) {
      w.ptheta[j] = std::atan2(s.y(), s.x());
    } else if (l.head<2>().squaredNorm() > 0) {
      w.ptheta[j] = std::atan2(-l.y(), -l.x());
    }
  }
  w.ptied = -1;
  w.polish_valid = true;
}

PolishOutcome polish(const Problem& p, const Settings& settings, Workspace& w) noexcept {
  // A copy (scalars only): the switch to the analytic Hessian below extends the solve budget.
  Settings st = settings;
  PolishOutcome out;
  const Index n = w.dims.na + 3 * w.dims.nc;
  if (n == 0 || !w.polish_valid) return out;
  w.px_prev = w.xhat;
  Tolerances tol{hessian_scale(w), 0, 0, 0, 0};
  const auto set_tolerances = [&] { update_tolerances(p, st, w, tol); };
  w.ps.setZero();
  set_tolerances();
  bool evaluated = false, released = false;
  // The angle steps' Hessian: analytic per the setting, and from the first failed step on.
  bool analytic = st.polish_analytic_hessian;
  bool at_floor = false;  // an analytic step found no decrease: accept kAngleFloorFactor x gtol
  w.pH_steps = 0;
  w.pH_quasi = false;
  int early_sticks = static_cast<int>(w.dims.nc);
  while (!budget_spent(st, w, out.solves)) {
    if (!evaluated) {
      const bool free_angles = w.pfree_angles && !w.psearch && any_angle(p, w);
      // A piece the last free-angle call converged on was empty at fixed angles then: its solve
      // there would fail again (random nc = 16: 8 of 80 µs a tick), so the free angles go first,
      // and the fixed ones are tried only when they fail.
      const bool free_first = free_angles && free_angle_warm_matches(w);
      bool ok = false;
      // The free-angle Newton on the guess (its angles back when it fails); false when it changed
      // the guess, which the loop then starts over from.
      const auto free_angle_solve = [&] {
        w.ptheta0 = w.ptheta;
        const FreeAngles fa = free_angle_newton(p, st, w, tol, out.solves);
        if (fa == FreeAngles::Changed) return false;
        ok = fa == FreeAngles::Converged;
        if (!ok) w.ptheta = w.ptheta0;
        return true;
      };
      if (free_first && !free_angle_solve()) continue;
      if (!ok) ok = evaluate(p, w, tol, out.solves);
      // Empty at these angles: let the sliding directions follow the velocities.
      if (!ok && free_angles && !free_first && !free_angle_solve()) continue;
      if (!ok) {
        // An inconsistent piece (more independent rows than unknowns, e.g. a guess with most
        // actuators at bounds): drop the actuator bounds once, the primal corrections then add
        // back the violated ones one by one (tying one to the angles when there is no room).
        const bool any_bound =
            w.ptied >= 0 || std::any_of(w.pact.begin(), w.pact.end(), [](signed char a) { return a != 0; });
        if (!w.psearch || released || !any_bound) break;
        std::fill(w.pact.begin(), w.pact.end(), 0);
        w.ptied = -1;
        released = true;
        continue;
      }
      evaluated = true;
    }
    set_tolerances();
    if (correct_guess(p, w, tol, false, early_sticks) > 0) {
      evaluated = false;
      continue;
    }
    // Angle stationarity, in units of the objective per radian: compared with the gradient
    // tolerance times the impulse scale.
    const double gmax = angle_gradients(p, w);
    const double gtol = tol.grad * std::max(inf_norm(w.px), 1e-300) + 1e-14 * std::abs(objective_of(w, w.px));
    if (w.ptied >= 0) {
      double mult = 0;
      const TieStep ts = tied_newton_step(p, st, w, tol, gtol, out.solves, mult, analytic);
      if (ts == TieStep::Failed) break;
      if (ts == TieStep::Stepped) continue;
      if (mult < -tol.grad) {
        w.ptied = -1;  // the bound does not bind: free angles move the actuator back inside
        continue;
      }
    }
    // Stationary (a tied bound's step found nothing to do, or the free angles' gradient vanishes,
    // or is within a few tolerances where no step decreases the objective any more).
    if (w.ptied >= 0 || gmax <= gtol || (at_floor && gmax <= kAngleFloorFactor * gtol)) {
      if (correct_guess(p, w, tol, true, early_sticks) > 0) {
        evaluated = false;
        continue;
      }
      write_solution(p, w);
      out.success = true;
      return out;
    }
    if (!angle_newton_step(p, st, w, tol, out.solves, analytic, gmax <= kAngleFloorFactor * gtol)) {
      if (w.pflat && !at_floor) {
        // Near the gradient's precision floor the kept Hessian's step promises less than the
        // objective's noise: accept the base point (evaluated again: the step moved w.px).
        // Without this, a fresh Hessian's line search backtracked 8 times and the fallbacks ran
        // on (4 feet nc = 16: ticks of 25-40 solves at 1.5 x the tolerance). Not for a fresh
        // Hessian's step: there the polish goes on as before (the sanding's outcomes changed).
        at_floor = true;
        w.ptheta = w.ptheta0;
        w.px_prev = w.px_save;
        evaluated = false;
        continue;
      }
      // The finite differences are good to ~1e-2 only: near the optimum, at tight tolerances, their
      // step can stop decreasing the objective while the gradient is still above tolerance (Go2
      // pushed sideways, two or three feet sliding, eps 1e-10: 48 ticks ran the augmented
      // Lagrangian to max_iter, 5 ms each). Go on from the step's base point with the analytic
      // Hessian, which settles there in a few solves, with half the budget again for them.
      // With the analytic Hessian too: the angles sit at the precision floor of the piece's solves
      // when the gradient is within a few tolerances (Go2 own-plant stance, four feet sliding:
      // 1.06 x the tolerance); the base point is then the solution. Not in the neighbourhood
      // search: most of its pieces fail anyway, and the extra solves spent its budget before the
      // piece that rescued a failed cold solve (Panda nc = 4 cold sequence: 495 -> 485 of 500).
      if (w.psearch || (analytic && (at_floor || gmax > kAngleFloorFactor * gtol))) break;
      at_floor = analytic;
      if (!analytic) {
        analytic = true;
        st.polish_max_solves = std::max(st.polish_max_solves, out.solves + settings.polish_max_solves / 2);
      }
      w.ptheta = w.ptheta0;
      w.px_prev = w.px_save;
      evaluated = false;
    }
  }
  return out;
}

double objective_at_copies(Workspace& w) noexcept { return objective_of(w, w.xhat); }

bool angle_hessians_for_test(const Problem& p, const Settings& st, Workspace& w, double step,
                             AngleHessians& out) noexcept {
  const Index n = w.dims.na + 3 * w.dims.nc, nc = w.dims.nc;
  if (n == 0 || nc == 0) return false;
  Tolerances tol{hessian_scale(w), 0, 0, 0, 0};
  w.px_prev = w.xhat;
  w.ps.setZero();
  update_tolerances(p, st, w, tol);
  int solves = 0;
  if (!evaluate(p, w, tol, solves)) return false;
  update_tolerances(p, st, w, tol);
  angle_gradients(p, w);
  out.gradient = w.pgrad;
  out.objective = objective_of(w, w.px);
  out.analytic = analytic_angle_hessian(p, w, tol);
  out.hessian = w.pH;
  out.tied_gradient = w.pdh;
  // Central differences of the envelope gradient (and of the tied value), each point solved afresh
  // by a dense LU of its full KKT system [Q0 Rᵀ; R 0] (x, ν) = (q0, r): independent of the
  // multiplier iteration, and exact to rounding (that iteration's gradient is good to ~1e-7 only,
  // which a difference step would amplify).
  w.ptheta0 = w.ptheta;
  out.hessian_fd.setZero(nc, nc);
  out.tied_gradient_fd.setZero(nc);
  for (Index a = 0; a < nc; ++a) {
    if (!has_angle(p, w, a)) continue;
    for (const double sign : {1.0, -1.0}) {
      w.ptheta = w.ptheta0;
      w.ptheta[a] += sign * step;
      const Index ne = build_rows(p, w);
      Eigen::MatrixXd kkt = Eigen::MatrixXd::Zero(n + ne, n + ne);
      kkt.topLeftCorner(n, n) = w.Q0;
      kkt.bottomLeftCorner(ne, n) = w.R.topRows(ne);
      kkt.topRightCorner(n, ne) = w.R.topRows(ne).transpose();
      Eigen::VectorXd rhs(n + ne);
      rhs << w.q0, w.rr.head(ne);
      const Eigen::VectorXd sol = kkt.fullPivLu().solve(rhs);
      if (!sol.allFinite() ||
          (kkt * sol - rhs).lpNorm<Eigen::Infinity>() > 1e-9 * (1 + rhs.lpNorm<Eigen::Infinity>())) {
        w.ptheta = w.ptheta0;
        return false;
      }
      w.px = sol.head(n);
      w.nu.head(ne) = sol.tail(ne);
      w.ps = p.g;
      w.ps.noalias() += w.G * w.px;
      angle_gradients(p, w);
      out.hessian_fd.col(a) += sign / (2 * step) * w.pgrad;
      if (w.ptied >= 0) out.tied_gradient_fd[a] += sign / (2 * step) * tied_value(p, w);
    }
  }
  w.ptheta = w.ptheta0;
  return true;
}

namespace {

void save_best(Workspace& w) {
  w.bx = w.xhat;
  w.bs = w.shat;
  w.by = w.y;
  w.bys = w.ys;
  w.btheta = w.ptheta;
  std::copy(w.pmodes.begin(), w.pmodes.end(), w.bmodes.begin());
  std::copy(w.pact.begin(), w.pact.end(), w.bact.begin());
  std::copy(w.pcorner.begin(), w.pcorner.end(), w.bcorner.begin());
  w.btied = w.ptied;
  w.btied_sign = w.ptied_sign;
}

// Restores only the guess and the starting point of the next attempt.
void restore_guess(Workspace& w) {
  w.xhat = w.bx;
  w.ptheta = w.btheta;
  std::copy(w.bmodes.begin(), w.bmodes.end(), w.pmodes.begin());
  std::copy(w.bact.begin(), w.bact.end(), w.pact.begin());
  std::copy(w.bcorner.begin(), w.bcorner.end(), w.pcorner.begin());
  w.ptied = w.btied;
  w.ptied_sign = w.btied_sign;
}

// The whole best solution: guess, copies, multipliers and the modes it reports.
void restore_best(Workspace& w) {
  restore_guess(w);
  w.shat = w.bs;
  w.y = w.by;
  w.ys = w.bys;
  set_reported_modes(w);
}

}  // namespace

namespace {

// Starting angle of a contact switched to sliding: the slip direction of the solution (σ_T, else
// −λ_T), turned by `turn` of a full circle.
double slide_start(const Problem& p, const Workspace& w, Index j, double turn) {
  const Eigen::Vector3d s = w.bs.segment<3>(3 * j), l = w.bx.segment<3>(p.dims().na + 3 * j);
  double theta0 = 0;
  if (s.head<2>().squaredNorm() > 0) {
    theta0 = std::atan2(s.y(), s.x());
  } else if (l.head<2>().squaredNorm() > 0) {
    theta0 = std::atan2(-l.y(), -l.x());
  }
  return theta0 + 2 * M_PI * turn;
}

// The alternatives of contact j: (mode, start angle) pairs other than the solution's own piece.
// Returns their count (at most 2 + directions).
int alternatives(const Problem& p, const Workspace& w, Index j, int directions, Mode* modes, double* angles) {
  int n = 0;
  const Mode current = w.bmodes[uz(j)];
  for (const Mode alt : {Mode::Stick, Mode::Break, Mode::Slide}) {
    const bool angled = alt == Mode::Slide && p.mu[j] > 0;
    if (alt == current && !angled) continue;
    const int tries = angled ? directions : 1;
    for (int t = 0; t < tries; ++t) {
      if (alt == current && t == 0) continue;  // the solution itself
      modes[n] = alt;
      angles[n] = alt == Mode::Slide ? slide_start(p, w, j, double(t) / tries) : 0.0;
      ++n;
    }
  }
  return n;
}

// Polishes the guess set in w (its modes and angles) and keeps it when strictly cheaper than f0,
// the saved best's objective; otherwise restores the saved best. Strictly: ties to stick made the
// sanding pad stop where it should slide.
bool polish_if_cheaper(const Problem& p, const Settings& st, Workspace& w, double f0, int& solves) noexcept {
  w.polish_valid = true;
  const PolishOutcome po = polish(p, st, w);
  solves += po.solves;
  if (po.success && objective_at_copies(w) < f0 - 1e-12 * (1 + std::abs(f0))) return true;
  restore_best(w);
  w.polish_valid = true;
  return false;
}

}  // namespace

bool try_stick(const Problem& p, const Settings& st, Workspace& w, int& solves) noexcept {
  bool any = false;
  for (std::size_t j = 0; j < w.pmodes.size(); ++j) any |= w.pmodes[j] == Mode::Slide && w.pcorner[j] == 0;
  if (!any) return false;
  const double f0 = objective_at_copies(w);
  save_best(w);
  for (std::size_t j = 0; j < w.pmodes.size(); ++j) {
    if (w.pmodes[j] == Mode::Slide && w.pcorner[j] == 0) w.pmodes[j] = Mode::Stick;
  }
  return polish_if_cheaper(p, st, w, f0, solves);
}

bool try_slide(const Problem& p, const Settings& st, Workspace& w, int& solves) noexcept {
  const Index na = w.dims.na, nc = w.dims.nc;
  if (nc == 0) return false;
  // Relative to the scale of the polish's stationarity tolerance (update_tolerances).
  const double threshold = st.polish_slide_threshold * gradient_scale(w, hessian_scale(w), inf_norm(w.xhat));
  // A loaded sticking contact's pull to slip, |y_σ,T| (0 for the others).
  const auto pull = [&](Index j) {
    const Mode m = w.pmodes[uz(j)];
    const bool sticking = m == Mode::Stick || (m == Mode::Slide && w.pcorner[uz(j)] != 0);
    return sticking && p.mu[j] > 0 && w.xhat[na + 3 * j + 2] > 0 ? std::hypot(w.ys[3 * j], w.ys[3 * j + 1])
                                                                 : 0.0;
  };
  double largest = 0;
  for (Index j = 0; j < nc; ++j) largest = std::max(largest, pull(j));
  if (!(largest > threshold)) return false;
  const double f0 = objective_at_copies(w);
  save_best(w);
  // Contacts on one rigid body (the pad's spheres) share the pull among redundant rows in no
  // particular way, and one of them sliding alone cannot move the body: every loaded sticking
  // contact pulled within a factor of 100 of the largest slides, along its own pull (on these rows
  // the objective falls along y_σ,T: the held corner's release test in correct_guess).
  for (Index j = 0; j < nc; ++j) {
    if (!(pull(j) > 0.01 * largest)) continue;
    w.ptheta[j] = std::atan2(w.ys[3 * j + 1], w.ys[3 * j]);
    w.pmodes[uz(j)] = Mode::Slide;
    w.pcorner[uz(j)] = 0;
  }
  return polish_if_cheaper(p, st, w, f0, solves);
}

bool explore(const Problem& p, const Settings& st, Workspace& w, double& f_best, int& solves,
             int& pieces) noexcept {
  const Index nc = w.dims.nc;
  if (nc == 0) return false;
  save_best(w);
  w.psearch = true;
  bool replaced = false;
  const int directions = std::clamp(st.explore_directions, 1, 8);
  constexpr int kMaxAlt = 2 + 8;
  Mode ma[kMaxAlt], mb[kMaxAlt];
  double ta[kMaxAlt], tb[kMaxAlt];
  // Polishes the guess after it was modified; keeps it when it is better.
  const int budget_end = solves + std::max(0, st.explore_max_solves);
  const auto attempt = [&] {
    if (solves >= budget_end || past_deadline(w)) return false;
    w.polish_valid = true;
    const PolishOutcome po = polish(p, st, w);
    solves += po.solves;
    ++pieces;
    if (!po.success) return false;
    const double f = objective_at_copies(w);
    if (f >= f_best - 1e-12 * (1 + std::abs(f_best))) return false;
    f_best = f;
    save_best(w);
    return replaced = true;
  };
  const bool pairs = nc >= 2 && nc <= st.explore_pairs_max_contacts;
  // Each changed piece is started from the solution's actuator active set and, when it has one,
  // from none: the new piece's optimum often has other bounds active, and the polish's primal
  // corrections add violated bounds one by one but never release one from a failed piece.
  // Likewise the corners held by the other contacts (a break held at σ_N = 0, a slide at zero
  // speed) are released in that second start.
  const auto start_actuators = [&](int variant) {
    if (variant == 1) {
      std::fill(w.pact.begin(), w.pact.end(), 0);
      std::fill(w.pcorner.begin(), w.pcorner.end(), 0);
      w.ptied = -1;
    }
  };
  const auto variants = [&] {
    const auto nonzero = [](signed char a) { return a != 0; };
    const bool any = w.btied >= 0 || std::any_of(w.bact.begin(), w.bact.end(), nonzero) ||
                     std::any_of(w.bcorner.begin(), w.bcorner.end(), nonzero);
    return any ? 2 : 1;
  };
  const auto skip = [&](int variant) { return variant == 1 && variants() == 1; };  // the best changed
  for (Index round = 0; round < 2 * nc + 2; ++round) {
    bool improved = false;
    for (Index j = 0; j < nc; ++j) {
      const int na_j = alternatives(p, w, j, directions, ma, ta);
      for (int a = 0; a < na_j; ++a) {
        for (int v = 0, nv = variants(); v < nv; ++v) {
          if (skip(v)) continue;
          restore_guess(w);
          start_actuators(v);
          w.pmodes[uz(j)] = ma[a];
          w.pcorner[uz(j)] = 0;
          w.ptheta[j] = ta[a];
          improved |= attempt();
        }
      }
    }
    for (Index j = 0; pairs && j < nc; ++j) {
      for (Index k = j + 1; k < nc; ++k) {
        const int nj = alternatives(p, w, j, directions, ma, ta);
        const int nk = alternatives(p, w, k, directions, mb, tb);
        for (int a = 0; a < nj; ++a) {
          for (int b = 0, nv = variants(); b < nk * nv; ++b) {
            if (skip(b / nk)) continue;
            restore_guess(w);
            start_actuators(b / nk);
            w.pmodes[uz(j)] = ma[a];
            w.pcorner[uz(j)] = 0;
            w.ptheta[j] = ta[a];
            w.pmodes[uz(k)] = mb[b % nk];
            w.pcorner[uz(k)] = 0;
            w.ptheta[k] = tb[b % nk];
            improved |= attempt();
          }
        }
      }
    }
    if (!improved) break;
  }
  restore_best(w);
  w.psearch = false;
  w.polish_valid = true;
  return replaced;
}

}  // namespace ciid::qpcc::detail
