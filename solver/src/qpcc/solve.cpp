// The QPCC solve: BCL augmented Lagrangian outer loop, alternating-minimization inner loop.
//
// With x = (λa, λc) (n = na + 3nc), σ = G x + g, G = [C D], E = [A B], the smooth step minimizes
//   ½‖E x + b‖² + ½‖x − r‖²_W + ½‖x − x̂ + y/p‖²_P + ρ/2‖G x + g − σ̂ + yσ/ρ‖²,  P = diag(ξ…, η…)
// over x (σ eliminated), i.e. solves  K x = q0 + P x̂ − y + Gᵀ(ρ σ̂ − yσ − ρ g)  with the SPD
//   K = EᵀE + W + P + ρ GᵀG,
// factored (Cholesky) only when a penalty changes. The projection step then sets
// λ̂a = clamp(λa + ya/ξ) and (λ̂c,i, σ̂i) = the exact NCP projection of (λc,i + yc,i/η, σi + yσ,i/ρ).
#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "ciid/qpcc/projection.hpp"
#include "ciid/qpcc/qpcc.hpp"
#include "dense.hpp"
#include "polish.hpp"

namespace ciid::qpcc {

namespace {

using Eigen::Index;

template <class V>
double inf_norm(const Eigen::MatrixBase<V>& v) {
  return v.size() > 0 ? v.cwiseAbs().maxCoeff() : 0.0;
}

bool results_sized(const Results& r, const Dims& d) {
  const Index n3 = 3 * d.nc;
  return r.lambda_a.size() == d.na && r.lambda_c.size() == n3 && r.sigma.size() == n3 &&
         r.y_a.size() == d.na && r.y_c.size() == n3 && r.y_sigma.size() == n3 &&
         static_cast<Index>(r.modes.size()) == d.nc && r.contact_complementarity.size() == d.nc;
}

bool settings_valid(const Settings& s) {
  return s.eps_abs >= 0 && s.eps_rel >= 0 && (s.eps_abs > 0 || s.eps_rel > 0) && std::isfinite(s.eps_abs) &&
         std::isfinite(s.eps_rel) && s.max_iter > 0 && s.max_outer_iter > 0 && s.max_inner_iter > 0 &&
         s.time_limit_us >= 0 && s.penalty_init > 0 && std::isfinite(s.penalty_init) &&
         s.penalty_increase > 1 && std::isfinite(s.penalty_increase) && s.penalty_max >= 1 &&
         s.bcl_alpha >= 0 && s.bcl_beta >= 0 && s.bcl_eta_init > 0 && s.bcl_omega_init > 0 &&
         (s.bcl_restart_ratio == 0 || s.bcl_restart_ratio > 1);
}

void zero_results(Results& r) {
  r.lambda_a.setZero();
  r.lambda_c.setZero();
  r.sigma.setZero();
  r.y_a.setZero();
  r.y_c.setZero();
  r.y_sigma.setZero();
  std::fill(r.modes.begin(), r.modes.end(), Mode::Break);
  r.contact_complementarity.setZero();
  r.objective = 0;
  r.primal_residual = 0;
  r.dual_residual = 0;
  r.complementarity = 0;
}

// Cholesky of K = Q0 + diag(pen) + Gᵀ diag(ρ) G in place (lower triangle). False if not numerically
// positive definite.
bool factor(Workspace& w) {
  w.K = w.Q0;
  w.K.diagonal() += w.pen;
  if (w.Gs.rows() > 0) {
    w.Gs = w.rho_v.cwiseSqrt().asDiagonal() * w.G;
    w.K.noalias() += w.Gs.transpose() * w.Gs;
  }
  if (w.K.rows() == 0) return true;
  Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> llt(w.K);
  return llt.info() == Eigen::Success && w.K.diagonal().allFinite();
}

void solve_factored(const Workspace& w, Eigen::VectorXd& v) {
  if (v.size() == 0) return;
  w.K.triangularView<Eigen::Lower>().solveInPlace(v);
  w.K.triangularView<Eigen::Lower>().transpose().solveInPlace(v);
}

// MᵀM into out: the lower triangle by a symmetric rank update, mirrored. Half the products of a
// general one (bench "4 feet nc = 16": EᵀE was 7 of a 27 µs tick, now 5), and exactly symmetric,
// which the general product often is not. Its lower triangle equals the general product's except
// at small sizes (measured, M of 1–80 × 1–90: 88 of 7200 differ, all with ≤ 8 rows and ≤ 7 columns,
// where that one sums coefficient by coefficient).
void gram(const Eigen::MatrixXd& M, Eigen::MatrixXd& out) noexcept {
  out.setZero();
  out.selfadjointView<Eigen::Lower>().rankUpdate(M.transpose());
  out.triangularView<Eigen::StrictlyUpper>() = out.transpose();
}

}  // namespace

Status solve(const Problem& p, const Settings& st, Workspace& w, Results& r) noexcept {
  using clock = std::chrono::steady_clock;
  const auto t_start = clock::now();
  const auto elapsed_us = [&] {
    return std::chrono::duration<double, std::micro>(clock::now() - t_start).count();
  };
  // (Beyond ~11 days a limit is none: the time point would overflow.)
  w.has_deadline = st.time_limit_us > 0 && st.time_limit_us < 1e12;
  if (w.has_deadline)
    w.deadline = t_start + std::chrono::duration_cast<clock::duration>(
                               std::chrono::duration<double, std::micro>(st.time_limit_us));
  r.iterations_inner = 0;
  r.iterations_outer = 0;
  r.factorizations = 0;
  r.polish_solves = 0;
  r.polished = false;
  r.explored = 0;
  r.warm_started = false;
  const auto fail = [&](Status s) {
    zero_results(r);
    reset_warm_start(w);  // nothing of a failed solve is gone on from
    r.status = s;
    r.solve_time_us = elapsed_us();
    return s;
  };
  if (!results_sized(r, w.dims)) {
    // Cannot write results of the wrong size without allocating: report without touching them.
    w.warm_valid = false;
    r.status = Status::InvalidInput;
    r.solve_time_us = elapsed_us();
    return r.status;
  }
  if (!check(p, w) || !settings_valid(st)) return fail(Status::InvalidInput);

  const Index na = w.dims.na, nc = w.dims.nc, ns = 3 * nc, n = na + ns;
  // Assemble the data of the smooth step: EᵀE + W, −Eᵀb + W r, GᵀG.
  w.E.leftCols(na) = p.A;
  w.E.rightCols(ns) = p.B;
  w.G.leftCols(na) = p.C;
  w.G.rightCols(ns) = p.D;
  gram(w.E, w.Q0);
  w.Q0.diagonal().head(na) += p.Wa;
  w.Q0.diagonal().tail(ns) += p.Wc;
  w.q0.noalias() = w.E.transpose() * p.b;
  w.q0 = -w.q0;
  w.q0.head(na).array() += p.Wa.array() * p.lambda_a_ref.array();
  w.q0.tail(ns).array() += p.Wc.array() * p.lambda_c_ref.array();
  // (G is a copy of C and D, which check() found finite.)
  if (!detail::all_finite(w.Q0) || !detail::all_finite(w.q0)) return fail(Status::NumericalFailure);

  Eigen::VectorXd& x = w.x;
  Eigen::VectorXd& s = w.s;
  Eigen::VectorXd& xh = w.xhat;
  Eigen::VectorXd& sh = w.shat;
  Eigen::VectorXd& y = w.y;
  Eigen::VectorXd& ys = w.ys;
  const auto lo = p.lambda_a_min.array(), hi = p.lambda_a_max.array();

  // Results: the projected copies, σ recomputed from them, objective and NCP residuals.
  // After a polish the multipliers are already those of the returned copies.
  double primal = 0, dual = 0;
  int total = 0, outer = 0;
  const bool warm_entry = st.warm_start && w.warm_valid;
  r.warm_started = warm_entry;
  // Going on from a solve its time limit stopped (Workspace::resume).
  const bool resuming = warm_entry && w.resume;
  w.resume = false;
  ++w.solve_count;
  if (!warm_entry) {  // a cold solve does not depend on the previous ones
    w.plm = 0;
    w.pH_keep_valid = false;
    w.pfa_count = 0;
  }
  // Nor does it use angle Hessians kept between its own polish attempts: its pieces change from
  // one attempt to the next (the bench's cold solves at 8 contacts did worse with them).
  w.pH_warm = warm_entry;
  const auto finish = [&](Status status, bool polished) {
    if (!polished) {
      // Multipliers consistent with the returned copies (the ones the KKT residuals refer to).
      y.noalias() += w.pen.cwiseProduct(x - xh);
      ys.noalias() += w.rho_v.cwiseProduct(s - sh);
    }
    // The next warm start's polish guess (and the search's start): this solution's active set.
    if (!polished) {
      if (st.polish) {
        detail::guess_from_iterate(p, w);
      } else {
        w.polish_valid = false;
      }
    }
    if (st.polish && (warm_entry ? st.explore_warm : st.explore_cold)) {
      double f =
          status == Status::Solved ? detail::objective_at_copies(w) : std::numeric_limits<double>::infinity();
      if (detail::explore(p, st, w, f, r.polish_solves, r.explored)) {
        polished = true;
        status = Status::Solved;
      }
    }
    r.lambda_a = xh.head(na);
    r.lambda_c = xh.tail(ns);
    r.sigma = p.g;
    r.sigma.noalias() += w.G * xh;
    r.y_a = y.head(na);
    r.y_c = y.tail(ns);
    r.y_sigma = ys;
    w.r_m = p.b;
    w.r_m.noalias() += w.E * xh;
    r.objective = 0.5 * w.r_m.squaredNorm() +
                  0.5 * (p.Wa.array() * (xh.head(na) - p.lambda_a_ref).array().square()).sum() +
                  0.5 * (p.Wc.array() * (xh.tail(ns) - p.lambda_c_ref).array().square()).sum();
    r.complementarity = 0;
    for (Index i = 0; i < nc; ++i) {
      const double c =
          contact_complementarity(r.lambda_c.segment<3>(3 * i), r.sigma.segment<3>(3 * i), p.mu[i]);
      r.contact_complementarity[i] = c;
      r.complementarity = std::max(r.complementarity, c);
      r.modes[static_cast<std::size_t>(i)] = w.modes[static_cast<std::size_t>(i)];
    }
    if (polished) {
      // Primal: the copies equal the solution of the piece up to its projection; dual: the
      // stationarity ∇f + y + Gᵀyσ at the returned copies.
      primal = inf_norm(r.sigma - sh);
      w.tmp_n.noalias() = w.Q0 * xh;
      w.tmp_n -= w.q0;
      w.tmp_n += y;
      w.tmp_n.noalias() += w.G.transpose() * ys;
      dual = inf_norm(w.tmp_n);
    }
    r.primal_residual = primal;
    r.dual_residual = dual;
    r.iterations_inner = total;
    r.iterations_outer = outer + (status == Status::Solved && !polished ? 1 : 0);
    r.polished = polished;
    r.xi = na > 0 ? w.pen.head(na).maxCoeff() : 0;
    r.eta = ns > 0 ? w.pen.tail(ns).maxCoeff() : 0;
    r.rho = ns > 0 ? w.rho_v.maxCoeff() : 0;
    if (!std::isfinite(r.objective) || !r.sigma.allFinite() || !std::isfinite(r.complementarity))
      return fail(Status::NumericalFailure);
    w.warm_valid = true;
    r.status = status;
    r.solve_time_us = elapsed_us();
    return status;
  };
  const auto try_polish = [&] {
    const detail::PolishOutcome po = detail::polish(p, st, w);
    r.polish_solves += po.solves;
    if (po.success && st.polish_try_stick) detail::try_stick(p, st, w, r.polish_solves);
    if (po.success && st.polish_try_slide) detail::try_slide(p, st, w, r.polish_solves);
    return po.success;
  };

  // A warm start whose active set still holds needs no iteration at all.
  // (Its start, the previous solution, is on the previous tick's NCP set: sliding directions may
  // follow the velocities.)
  // (Also when resuming, from the unfinished iterate's modes: it solved more ticks than leaving the
  // budget to the resumed iteration, random nc = 8 under a 500 µs limit 660 against 590 of 1020,
  // measured before the resume kept the multipliers and the inner loop's place.)
  // Under a time limit it gets half the budget: a warm polish that fails (from a stopped iterate's
  // modes, or when the active set changed) could spend it all, and the augmented Lagrangian,
  // set up after it, then overran the limit by its set-up and one iteration (~150 µs at 16
  // contacts) and made no progress for the next tick to resume.
  w.pfree_angles = true;
  if (st.polish && warm_entry && w.polish_valid) {
    const auto deadline = w.deadline;
    if (w.has_deadline) w.deadline = t_start + (deadline - t_start) / 2;
    const bool polished = try_polish();
    w.deadline = deadline;
    if (polished) return finish(Status::Solved, true);
  }

  gram(w.G, w.GtG);
  if (!detail::all_finite(w.GtG)) return fail(Status::NumericalFailure);

  // Penalty scales: ρ so that ρ GᵀG weighs like EᵀE + W, then ξ and η like the diagonal of the
  // resulting blocks (their means), so the defaults do not depend on the problem's units.
  const auto mean_diag = [](const Eigen::MatrixXd& M, Index start, Index len) {
    return len > 0 ? M.diagonal().segment(start, len).mean() : 0.0;
  };
  const double hq = mean_diag(w.Q0, 0, n), hg = mean_diag(w.GtG, 0, n);
  const double base = hq > 0 ? hq : (hg > 0 ? hg : 1.0);
  const double rho0 = st.penalty_init * (hg > 0 ? base / hg : 1.0);
  const auto block_pen = [&](Index start, Index len) {
    const double v = mean_diag(w.Q0, start, len) + rho0 * mean_diag(w.GtG, start, len);
    return st.penalty_init * (v > 0 ? v : base);
  };
  w.pen0.head(na).setConstant(block_pen(0, na));
  w.pen0.tail(ns).setConstant(block_pen(na, ns));
  w.rho0.setConstant(rho0);

  const bool warm = st.warm_start && w.warm_valid && w.pen.allFinite() && w.rho_v.allFinite() &&
                    (w.pen.array() > 0).all() && (w.rho_v.array() > 0).all();
  const bool resumed = resuming && warm;
  const Workspace::OuterLoopState& at = w.resume_at;
  if (!warm) {
    xh.setZero();
    xh.head(na) = xh.head(na).array().max(lo).min(hi).matrix();
    sh.setZero();
    y.setZero();
    ys.setZero();
    w.pen_bcl.setOnes();
    w.rho_bcl.setOnes();
    w.pen_prof.setOnes();
    w.rho_prof.setOnes();
  } else if (!resumed) {
    // Keep the iterate, multipliers and mode profile; the BCL raises start over, since penalties
    // ratcheted up by earlier ticks would only make the inner loop stiffer.
    w.pen_bcl.setOnes();
    w.rho_bcl.setOnes();
  } else {
    // The multipliers as the stopped iteration had them (finish() moved them to the copies).
    y = w.resume_y;
    ys = w.resume_ys;
  }
  const double prof_hi = std::sqrt(std::max(1.0, st.mode_penalty_ratio)), prof_lo = 1 / prof_hi;
  // Recomputes the effective penalties; true when they changed (a refactorization is due).
  const auto update_penalties = [&] {
    bool changed = false;
    for (Index i = 0; i < n; ++i) {
      const double v = w.pen0[i] * w.pen_bcl[i] * w.pen_prof[i];
      changed |= v != w.pen[i];
      w.pen[i] = v;
    }
    for (Index i = 0; i < ns; ++i) {
      const double v = w.rho0[i] * w.rho_bcl[i] * w.rho_prof[i];
      changed |= v != w.rho_v[i];
      w.rho_v[i] = v;
    }
    return changed;
  };
  // Mode profile from the current copies.
  const auto set_profile = [&] {
    for (Index i = 0; i < na; ++i) {
      const bool at_bound = xh[i] == p.lambda_a_min[i] || xh[i] == p.lambda_a_max[i];
      w.pen_prof[i] = at_bound ? prof_hi : prof_lo;
    }
    for (Index i = 0; i < nc; ++i) {
      const Mode m = w.modes[static_cast<std::size_t>(i)];
      // A breaking contact projected onto σ̂_N = 0 (its velocity penetrates) sits on σ_N ≥ 0:
      // its σ is constrained like a sticking one's. With the free-block profile the penetration
      // was weighed ratio times lighter than the other contacts' rows and never enforced: on
      // unstructured 16-contact problems the iteration settled with several contacts penetrating
      // (docs/qpcc.md, "Random nc = 16").
      const bool clipped = m == Mode::Break && sh[3 * i + 2] == 0;
      const double pl = m == Mode::Break ? prof_hi : (m == Mode::Stick ? prof_lo : 1.0);
      const double ps = m == Mode::Stick || clipped ? prof_hi : (m == Mode::Break ? prof_lo : 1.0);
      w.pen_prof.segment<3>(na + 3 * i).setConstant(pl);
      w.rho_prof.segment<3>(3 * i).setConstant(ps);
    }
  };
  update_penalties();
  w.warm_valid = false;  // until this solve ends finite
  if (!factor(w)) return fail(Status::NumericalFailure);
  r.factorizations = 1;

  const auto max_ratio = [&] {
    double m = 1;
    for (Index i = 0; i < n; ++i) m = std::max(m, w.pen_bcl[i]);
    for (Index i = 0; i < ns; ++i) m = std::max(m, w.rho_bcl[i]);
    return m;
  };
  double mu_bcl = resumed ? at.mu : st.penalty_increase * max_ratio();
  double eta_k = resumed ? at.eta : st.bcl_eta_init / std::pow(mu_bcl, st.bcl_alpha);
  double omega_k = resumed ? at.omega : st.bcl_omega_init / mu_bcl;
  const double eps_floor = std::max(st.eps_rel, 1e-15);

  Status status = Status::MaxIterations;
  bool stop = false;
  // Polish attempts from the iterate once its active set has been stable for a while.
  int stable = resumed ? at.stable : 0;
  int next_polish = resumed ? at.next_polish : std::max(1, st.polish_stable_iter);
  bool free_tried = resumed && at.free_tried;
  // Where a stop at the time limit left the inner loop (0: before an outer iteration).
  int resume_inner = resumed ? at.inner : 0;
  double dscale = 0;
  int inner = 0;
  while (!stop) {
    // Scale of the gradient terms for the relative inner tolerance (fixed within the inner loop).
    if (resume_inner > 0) {
      dscale = at.dscale;
      inner = resume_inner;
      resume_inner = 0;
    } else {
      dscale = std::max({inf_norm(w.q0), inf_norm(y),
                         inf_norm(ys) * (w.G.size() > 0 ? w.G.cwiseAbs().maxCoeff() : 0.0), 1e-300});
      inner = 0;
    }
    for (;;) {
      // (1) Smooth step.
      w.tmp_s = w.rho_v.cwiseProduct(sh - p.g) - ys;
      w.rhs = w.q0 + w.pen.cwiseProduct(xh) - y;
      w.rhs.noalias() += w.G.transpose() * w.tmp_s;
      x = w.rhs;
      solve_factored(w, x);
      s = p.g;
      s.noalias() += w.G * x;
      w.xhat_prev = xh;
      w.shat_prev = sh;
      // (2) Projections.
      xh.head(na) = (x.head(na) + y.head(na).cwiseQuotient(w.pen.head(na))).array().max(lo).min(hi).matrix();
      bool active_set_changed = false;
      for (Index i = 0; i < na; ++i) {
        const bool was = w.xhat_prev[i] == p.lambda_a_min[i] || w.xhat_prev[i] == p.lambda_a_max[i];
        const bool is = xh[i] == p.lambda_a_min[i] || xh[i] == p.lambda_a_max[i];
        active_set_changed |= was != is;
      }
      for (Index i = 0; i < nc; ++i) {
        const Index k = na + 3 * i;
        const double eta = w.pen[k], rho = w.rho_v[3 * i];
        const Eigen::Vector3d zl = x.segment<3>(k) + y.segment<3>(k) / eta;
        const Eigen::Vector3d zs = s.segment<3>(3 * i) + ys.segment<3>(3 * i) / rho;
        const ContactProjection pr = project_contact(zl, zs, eta, rho, p.mu[i]);
        xh.segment<3>(k) = pr.lambda;
        sh.segment<3>(3 * i) = pr.sigma;
        active_set_changed |= w.modes[static_cast<std::size_t>(i)] != pr.mode;
        w.modes[static_cast<std::size_t>(i)] = pr.mode;
      }
      stable = active_set_changed ? 0 : stable + 1;
      // Residuals. Dual: the stationarity of the Lagrangian at the new copies with the updated
      // multipliers is P(x̂_prev − x̂) + Gᵀ R(σ̂_prev − σ̂).
      w.tmp_s = w.rho_v.cwiseProduct(w.shat_prev - sh);
      w.tmp_n = w.pen.cwiseProduct(w.xhat_prev - xh);
      w.tmp_n.noalias() += w.G.transpose() * w.tmp_s;
      dual = inf_norm(w.tmp_n);
      const double px = inf_norm(x - xh), ps = inf_norm(s - sh);
      primal = std::max(px, ps);
      ++inner;
      ++total;
      if (!std::isfinite(primal) || !std::isfinite(dual)) return fail(Status::NumericalFailure);
      const double xs = std::max(inf_norm(x), inf_norm(xh)), ss = std::max(inf_norm(s), inf_norm(sh));
      // Sliding directions free in the polish only once the iterate is (nearly) on the NCP set:
      // then it refines the point the augmented Lagrangian has found (whose dual residual may
      // stall there, docs/qpcc.md); from an early iterate it would settle for the first piece's
      // local optimum where the iteration would have gone on to a better one.
      const bool near = px <= 1e-6 * (1 + xs) && ps <= 1e-6 * (1 + ss);
      if (st.polish && (stable >= next_polish || (near && !free_tried))) {
        detail::guess_from_iterate(p, w);
        w.pfree_angles = near;
        free_tried |= near;
        if (try_polish()) return finish(Status::Solved, true);
        if (stable >= next_polish) next_polish *= 2;
      }
      const bool primal_ok = px <= st.eps_abs + st.eps_rel * xs && ps <= st.eps_abs + st.eps_rel * ss;
      if (primal_ok) {
        // The dual tolerance is relative to the largest gradient term at x.
        w.tmp_n.noalias() = w.Q0 * x;
        const double full = std::max({dscale, inf_norm(w.tmp_n), inf_norm(w.pen.cwiseProduct(x - xh))});
        if (dual <= st.eps_abs + st.eps_rel * full) {
          status = Status::Solved;
          stop = true;
          break;
        }
      }
      if (dual <= omega_k * dscale) break;
      if (inner >= st.max_inner_iter || total >= st.max_iter) break;
      if (detail::past_deadline(w)) {
        status = Status::TimeLimit;
        stop = true;
        break;
      }
    }
    if (stop) break;
    ++outer;
    if (total >= st.max_iter || outer >= st.max_outer_iter) break;
    // BCL, block by block (an actuator, a contact's λ, a contact's σ): a block whose relative
    // residual is below ηk gets its multiplier updated; the others get their penalty raised.
    const double xs = std::max({inf_norm(x), inf_norm(xh), eps_floor});
    const double ss = std::max({inf_norm(s), inf_norm(sh), eps_floor});
    bool all_ok = true, raised = false;
    const auto block = [&](Eigen::VectorXd& mult, const Eigen::VectorXd& pen, Eigen::VectorXd& ratio,
                           const Eigen::VectorXd& a, const Eigen::VectorXd& ah, Index start, Index len,
                           double scale) {
      const double res = inf_norm(a.segment(start, len) - ah.segment(start, len)) / scale;
      const bool can_raise = ratio[start] * st.penalty_increase <= st.penalty_max;
      if (res <= eta_k || !can_raise) {
        mult.segment(start, len).array() +=
            pen.segment(start, len).array() * (a.segment(start, len) - ah.segment(start, len)).array();
      } else {
        ratio.segment(start, len) *= st.penalty_increase;
        raised = true;
      }
      if (res > eta_k) all_ok = false;
    };
    for (Index i = 0; i < na; ++i) block(y, w.pen, w.pen_bcl, x, xh, i, 1, xs);
    for (Index i = 0; i < nc; ++i) {
      block(y, w.pen, w.pen_bcl, x, xh, na + 3 * i, 3, xs);
      block(ys, w.rho_v, w.rho_bcl, s, sh, 3 * i, 3, ss);
    }
    set_profile();
    if (update_penalties() || raised) {
      if (!factor(w)) return fail(Status::NumericalFailure);
      ++r.factorizations;
    }
    if (all_ok) {
      eta_k = std::max(eta_k / std::pow(mu_bcl, st.bcl_beta), 0.1 * eps_floor);
      omega_k = std::max(omega_k / mu_bcl, 0.1 * eps_floor);
    } else {
      // Raised this far without meeting the schedule: the iteration is stuck at a point where the
      // copies cannot meet (a local minimum of the splitting gap, typically a contact in the wrong
      // mode) and larger penalties only freeze it there. Start the raises over, keeping the
      // iterate, multipliers and mode profile, as a warm start does.
      if (st.bcl_restart_ratio > 0 && max_ratio() >= st.bcl_restart_ratio) {
        w.pen_bcl.setOnes();
        w.rho_bcl.setOnes();
        if (update_penalties()) {
          if (!factor(w)) return fail(Status::NumericalFailure);
          ++r.factorizations;
        }
      }
      mu_bcl = st.penalty_increase * max_ratio();
      eta_k = st.bcl_eta_init / std::pow(mu_bcl, st.bcl_alpha);
      omega_k = st.bcl_omega_init / mu_bcl;
    }
    // Also between outer iterations: an inner loop may end after one iteration, every time.
    if (detail::past_deadline(w)) {
      status = Status::TimeLimit;
      inner = 0;
      break;
    }
  }

  if (status == Status::TimeLimit) {
    // Everything the next warm solve needs to go on as if this one had not stopped: with the same
    // problem, a chain of limited solves makes the iterations of one unlimited solve.
    w.resume = true;
    w.resume_at = {.mu = mu_bcl,
                   .eta = eta_k,
                   .omega = omega_k,
                   .dscale = dscale,
                   .inner = inner,
                   .stable = stable,
                   .next_polish = next_polish,
                   .free_tried = free_tried};
    w.resume_y = y;
    w.resume_ys = ys;
  }
  return finish(status, false);
}

}  // namespace ciid::qpcc
