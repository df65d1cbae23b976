#include "ciid/forward/contact_solver.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ciid::forward {

namespace {

constexpr double kTiny = 1e-300;

// d_i = trace(G_ii)/3: the per-contact scale turning impulses into velocities in the residual.
double contact_scale(const Eigen::Ref<const Eigen::MatrixXd>& G, int i) {
  const int k = 3 * i;
  const double d = (G(k, k) + G(k + 1, k + 1) + G(k + 2, k + 2)) / 3.0;
  return d > kTiny ? d : 1.0;
}

// Γ_μ(σ) added to σ: σ̃ = (σ_T, σ_N + μ‖σ_T‖).
Eigen::Vector3d de_saxce(const Eigen::Vector3d& sigma, double mu) {
  return {sigma.x(), sigma.y(), sigma.z() + mu * std::hypot(sigma.x(), sigma.y())};
}

bool all_finite(const Eigen::Ref<const Eigen::MatrixXd>& m) {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j))) return false;
  return true;
}

bool all_finite(const Eigen::Ref<const Eigen::VectorXd>& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v(i))) return false;
  return true;
}

// In-place dense Cholesky of the leading n x n block (lower part): written out so that it works on
// a block of preallocated storage and never allocates, whatever n is.
bool cholesky(Eigen::MatrixXd& a, int n) {
  for (int j = 0; j < n; ++j) {
    double d = a(j, j);
    for (int k = 0; k < j; ++k) d -= a(j, k) * a(j, k);
    if (!(d > 0.0)) return false;
    const double ljj = std::sqrt(d);
    a(j, j) = ljj;
    for (int i = j + 1; i < n; ++i) {
      double v = a(i, j);
      for (int k = 0; k < j; ++k) v -= a(i, k) * a(j, k);
      a(i, j) = v / ljj;
    }
  }
  return true;
}

// Solves (L Lᵀ) x = b in place (b holds x on return).
void cholesky_solve(const Eigen::MatrixXd& l, int n, Eigen::VectorXd& b) {
  for (int i = 0; i < n; ++i) {
    double v = b(i);
    for (int k = 0; k < i; ++k) v -= l(i, k) * b(k);
    b(i) = v / l(i, i);
  }
  for (int i = n - 1; i >= 0; --i) {
    double v = b(i);
    for (int k = i + 1; k < n; ++k) v -= l(k, i) * b(k);
    b(i) = v / l(i, i);
  }
}

// Largest eigenvalue of the symmetric PSD matrix shift·I − G (shift = 0: of G itself, sign +1),
// by power iteration. A handful of iterations suffice: the value only sets the ADMM penalty scale.
double power_iteration(const Eigen::Ref<const Eigen::MatrixXd>& G, double shift, double sign, int iters,
                       Eigen::VectorXd& v, Eigen::VectorXd& w, int n) {
  auto vh = v.head(n);
  auto wh = w.head(n);
  // A fixed, non-symmetric start vector avoids being orthogonal to the dominant eigenvector in
  // the symmetric hand-built cases (all contacts alike).
  for (int i = 0; i < n; ++i) vh(i) = 1.0 + 0.1 * static_cast<double>(i % 7);
  vh /= vh.norm();
  double lambda = 0.0;
  for (int k = 0; k < iters; ++k) {
    wh.noalias() = G.topLeftCorner(n, n) * vh;
    wh = shift * vh + sign * wh;
    lambda = vh.dot(wh);
    const double nrm = wh.norm();
    if (!(nrm > kTiny)) return 0.0;
    vh = wh / nrm;
  }
  return lambda;
}

bool factorize(const Eigen::Ref<const Eigen::MatrixXd>& G, double diag, int n, Workspace& ws) {
  ws.factor.topLeftCorner(n, n) = G.topLeftCorner(n, n);
  ws.factor.topLeftCorner(n, n).diagonal().array() += diag;
  return cholesky(ws.factor, n);
}

void project_all(const Eigen::VectorXd& in, const Eigen::Ref<const Eigen::VectorXd>& mu, int nc,
                 Eigen::VectorXd& out) {
  for (int i = 0; i < nc; ++i) out.segment<3>(3 * i) = project_cone(in.segment<3>(3 * i), mu(i));
}

void zero_result(Result& r, int n) {
  r.lambda.head(n).setZero();
  r.sigma.head(n).setZero();
}

SolveStatus solve_admm(const Settings& st, const Eigen::Ref<const Eigen::MatrixXd>& G,
                       const Eigen::Ref<const Eigen::VectorXd>& g,
                       const Eigen::Ref<const Eigen::VectorXd>& mu, int nc, double tol, Workspace& ws,
                       Result& res) {
  const int n = 3 * nc;
  double L = power_iteration(G, 0.0, 1.0, st.admm_power_iterations, ws.power, ws.tmp, n);
  if (!(L > kTiny)) L = 1.0;  // G == 0: contacts cannot act; any scale works
  const double eta = st.admm_eta_rel * L;
  // Smallest eigenvalue of G from the largest of L·I − G (rough, only sets ρ's starting point).
  const double lmin =
      std::max(0.0, L - power_iteration(G, L, -1.0, st.admm_power_iterations, ws.power, ws.tmp, n));
  const double m = eta + lmin;
  double rho = st.admm_rho_init > 0.0 ? st.admm_rho_init : std::sqrt(L * m);
  const double kappa = std::pow(L / std::max(m, kTiny), st.admm_rho_power);
  if (!factorize(G, rho + eta, n, ws)) return SolveStatus::kNumericalFailure;

  auto x = ws.x.head(n);
  auto z = ws.z.head(n);
  auto zp = ws.z_prev.head(n);
  auto y = ws.y.head(n);
  auto s = ws.s.head(n);
  auto rhs = ws.rhs.head(n);
  auto lam = res.lambda.head(n);

  if (st.warm_start) {
    ws.tmp.head(n) = lam;
    project_all(ws.tmp, mu, nc, ws.z);
  } else {
    z.setZero();
  }
  x = z;
  // σ for the current z (evaluate_ncp fills res.sigma), and y = −σ̃: the value y takes at the
  // fixed point, so a warm start begins consistent.
  lam = z;
  evaluate_ncp(G, g, mu, res);
  for (int i = 0; i < nc; ++i) y.segment<3>(3 * i) = -de_saxce(res.sigma.segment<3>(3 * i), mu(i));
  if (res.residual <= tol) {
    res.iterations = 0;
    res.rho = rho;
    return SolveStatus::kSolved;
  }

  for (int k = 1; k <= st.max_iterations; ++k) {
    // De Saxcé shift from the current σ: with s frozen the step is a convex cone QP.
    for (int i = 0; i < nc; ++i) {
      const auto sg = res.sigma.segment<3>(3 * i);
      s.segment<3>(3 * i) << 0.0, 0.0, mu(i) * std::hypot(sg(0), sg(1));
    }
    // x-step: argmin ½xᵀGx + (g+s)ᵀx + yᵀx + ρ/2‖x − z‖² + η/2‖x − x_k‖².
    rhs = -(g + s) - y + rho * z + eta * x;
    cholesky_solve(ws.factor, n, ws.rhs);
    x = rhs;
    // z-step: projection on K_μ; y-step: multiplier ascent; both on the over-relaxed
    // x̂ = α x + (1 − α) z (α = 1: plain ADMM).
    zp = z;
    const double a = st.admm_relaxation;
    ws.s.head(n) = a * x + (1.0 - a) * zp;  // s is free again until the next iteration's shift
    ws.tmp.head(n) = ws.s.head(n) + y / rho;
    project_all(ws.tmp, mu, nc, ws.z);
    y += rho * (ws.s.head(n) - z);

    lam = z;
    evaluate_ncp(G, g, mu, res);
    res.iterations = k;
    res.rho = rho;
    if (!std::isfinite(res.residual)) return SolveStatus::kNumericalFailure;
    if (res.residual <= tol) return SolveStatus::kSolved;

    // Spectral penalty update. The primal residual (impulses) is scaled by L to compare it with
    // the dual one (velocities), so the rule does not depend on the units of the problem.
    const double r_prim = L * (x - z).lpNorm<Eigen::Infinity>();
    const double r_dual = rho * (z - zp).lpNorm<Eigen::Infinity>();
    double new_rho = rho;
    if (r_prim > st.admm_ratio_primal_dual * r_dual)
      new_rho = rho * kappa;
    else if (r_dual > st.admm_ratio_primal_dual * r_prim)
      new_rho = rho / kappa;
    if (new_rho != rho) {
      rho = new_rho;
      if (!factorize(G, rho + eta, n, ws)) return SolveStatus::kNumericalFailure;
    }
  }
  return SolveStatus::kMaxIterations;
}

SolveStatus solve_pgs(const Settings& st, const Eigen::Ref<const Eigen::MatrixXd>& G,
                      const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& mu,
                      int nc, double tol, Workspace& ws, Result& res) {
  const int n = 3 * nc;
  auto lam = res.lambda.head(n);
  if (st.warm_start) {
    ws.tmp.head(n) = lam;
    project_all(ws.tmp, mu, nc, res.lambda);
  } else {
    lam.setZero();
  }
  // Per-contact step sizes: exact for the normal row, the largest eigenvalue of the 2x2
  // tangential block for the disc projection (a fixed point of either is an NCP solution).
  for (int i = 0; i < nc; ++i) {
    const int k = 3 * i;
    const double a = G(k, k), b = G(k, k + 1), c = G(k + 1, k + 1);
    ws.s(k) = 0.5 * (a + c) + std::sqrt(0.25 * (a - c) * (a - c) + b * b);
    ws.s(k + 1) = 0.0;
    ws.s(k + 2) = G(k + 2, k + 2);
  }
  const double w = st.pgs_relaxation;
  evaluate_ncp(G, g, mu, res);
  res.iterations = 0;
  res.rho = 0.0;
  if (res.residual <= tol) return SolveStatus::kSolved;
  for (int sweep = 1; sweep <= st.max_iterations; ++sweep) {
    for (int i = 0; i < nc; ++i) {
      const int k = 3 * i;
      Eigen::Vector3d sg = g.segment<3>(k);
      sg.noalias() += G.middleRows(k, 3) * lam;
      const double dn = ws.s(k + 2), lt = ws.s(k);
      if (dn > kTiny) {
        const double ln = std::max(0.0, lam(k + 2) - w * sg(2) / dn);
        sg += G.block<3, 1>(k, k + 2) * (ln - lam(k + 2));
        lam(k + 2) = ln;
      }
      if (lt > kTiny) {
        Eigen::Vector2d t = lam.segment<2>(k) - w * sg.head<2>() / lt;
        const double r = mu(i) * lam(k + 2), tn = t.norm();
        if (tn > r) t *= (tn > kTiny ? r / tn : 0.0);
        lam.segment<2>(k) = t;
      } else {
        lam.segment<2>(k).setZero();
      }
    }
    evaluate_ncp(G, g, mu, res);
    res.iterations = sweep;
    if (!std::isfinite(res.residual)) return SolveStatus::kNumericalFailure;
    if (res.residual <= tol) return SolveStatus::kSolved;
  }
  return SolveStatus::kMaxIterations;
}

}  // namespace

const char* to_string(SolveStatus s) noexcept {
  switch (s) {
    case SolveStatus::kNotRun:
      return "not_run";
    case SolveStatus::kSolved:
      return "solved";
    case SolveStatus::kMaxIterations:
      return "max_iterations";
    case SolveStatus::kTooManyContacts:
      return "too_many_contacts";
    case SolveStatus::kInvalidInput:
      return "invalid_input";
    case SolveStatus::kNumericalFailure:
      return "numerical_failure";
  }
  return "unknown";
}

const char* to_string(Method m) noexcept { return m == Method::kAdmm ? "admm" : "pgs"; }

Workspace::Workspace(int max_contacts) : max_contacts_(std::max(0, max_contacts)) {
  const int n = 3 * max_contacts_;
  factor = Eigen::MatrixXd::Zero(n, n);
  for (Eigen::VectorXd* v : {&x, &z, &z_prev, &y, &s, &sigma, &rhs, &tmp, &power}) v->setZero(n);
}

Result::Result(int max_contacts)
    : lambda(Eigen::VectorXd::Zero(3 * std::max(0, max_contacts))),
      sigma(Eigen::VectorXd::Zero(3 * std::max(0, max_contacts))),
      modes(static_cast<std::size_t>(std::max(0, max_contacts)), ContactMode::kBreaking) {}

Eigen::Vector3d project_cone(const Eigen::Vector3d& v, double mu) noexcept {
  const double t = std::hypot(v.x(), v.y());
  const double nn = v.z();
  // Inside K_μ (nn >= 0: with μ = 0 and no tangential part, t <= μ nn also held for nn < 0).
  if (t <= mu * nn && nn >= 0.0) return v;
  if (mu * t <= -nn) return Eigen::Vector3d::Zero();  // inside the polar cone
  const double a = (mu * t + nn) / (1.0 + mu * mu);   // onto the boundary ray
  if (!(t > kTiny)) return {0.0, 0.0, std::max(0.0, nn)};
  const double f = mu * a / t;
  return {f * v.x(), f * v.y(), a};
}

void evaluate_ncp(const Eigen::Ref<const Eigen::MatrixXd>& G, const Eigen::Ref<const Eigen::VectorXd>& g,
                  const Eigen::Ref<const Eigen::VectorXd>& mu, Result& r) noexcept {
  const int n = static_cast<int>(g.size());
  const int nc = n / 3;
  r.sigma.head(n) = g;
  r.sigma.head(n).noalias() += G * r.lambda.head(n);
  double res = 0.0, dual = 0.0, comp = 0.0;
  for (int i = 0; i < nc; ++i) {
    const Eigen::Vector3d l = r.lambda.segment<3>(3 * i);
    const Eigen::Vector3d sg = r.sigma.segment<3>(3 * i);
    const Eigen::Vector3d st = de_saxce(sg, mu(i));
    const double d = contact_scale(G, i);
    res = std::max(res, d * (l - project_cone(l - st / d, mu(i))).lpNorm<Eigen::Infinity>());
    dual = std::max(dual, std::max(0.0, -sg.z()));
    comp = std::max(comp, std::abs(l.dot(st)));
    // Mode thresholds: an impulse below 1e-9 of what cancels 1 m/s is "no contact force";
    // a slip below 1e-7 m/s is "sticking".
    const double slip = std::hypot(sg.x(), sg.y());
    if (l.z() <= 1e-9 / d)
      r.modes[static_cast<std::size_t>(i)] = ContactMode::kBreaking;
    else if (slip <= 1e-7)
      r.modes[static_cast<std::size_t>(i)] = ContactMode::kSticking;
    else
      r.modes[static_cast<std::size_t>(i)] = ContactMode::kSliding;
  }
  r.residual = res;
  r.dual_feasibility = dual;
  r.complementarity = comp;
  r.num_contacts = nc;
}

SolveStatus solve(const Settings& st, const Eigen::Ref<const Eigen::MatrixXd>& G,
                  const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::VectorXd>& mu,
                  Workspace& ws, Result& res) noexcept {
  res.method = st.method;
  res.iterations = 0;
  const Eigen::Index n = g.size();
  if (n % 3 != 0 || G.rows() != n || G.cols() != n || mu.size() != n / 3) {
    res.status = SolveStatus::kInvalidInput;
    return res.status;
  }
  const int nc = static_cast<int>(n / 3);
  if (nc > ws.max_contacts() || res.lambda.size() < n || static_cast<int>(res.modes.size()) < nc) {
    res.status = SolveStatus::kTooManyContacts;
    return res.status;
  }
  res.num_contacts = nc;
  bool ok = all_finite(G) && all_finite(g) && all_finite(mu);
  for (int i = 0; ok && i < nc; ++i) ok = mu(i) >= 0.0;
  ok = ok && st.admm_relaxation > 0.0 && st.admm_relaxation < 2.0 && st.pgs_relaxation > 0.0 &&
       st.pgs_relaxation < 2.0;
  if (!ok) {
    zero_result(res, static_cast<int>(n));
    res.status = SolveStatus::kInvalidInput;
    return res.status;
  }
  if (nc == 0) {
    res.residual = res.dual_feasibility = res.complementarity = 0.0;
    res.status = SolveStatus::kSolved;
    return res.status;
  }
  const double tol = st.abs_tol + st.rel_tol * g.lpNorm<Eigen::Infinity>();
  res.status = st.method == Method::kAdmm ? solve_admm(st, G, g, mu, nc, tol, ws, res)
                                          : solve_pgs(st, G, g, mu, nc, tol, ws, res);
  if (res.status == SolveStatus::kNumericalFailure) zero_result(res, static_cast<int>(n));
  return res.status;
}

}  // namespace ciid::forward
