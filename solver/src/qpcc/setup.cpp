// Configure-time sizing of the QPCC solver objects, input checks and enum names.
#include <cmath>
#include <stdexcept>

#include "ciid/qpcc/qpcc.hpp"
#include "dense.hpp"

namespace ciid::qpcc {

const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::NotRun:
      return "not_run";
    case Status::Solved:
      return "solved";
    case Status::MaxIterations:
      return "max_iterations";
    case Status::TimeLimit:
      return "time_limit";
    case Status::NumericalFailure:
      return "numerical_failure";
    case Status::InvalidInput:
      return "invalid_input";
  }
  return "unknown";
}

const char* to_string(Mode m) noexcept {
  switch (m) {
    case Mode::Stick:
      return "stick";
    case Mode::Slide:
      return "slide";
    case Mode::Break:
      return "break";
  }
  return "unknown";
}

namespace {
void check_dims(const Dims& d) {
  if (d.na < 0 || d.nc < 0 || d.m < 0) throw std::invalid_argument("qpcc: negative problem size");
}
}  // namespace

Problem::Problem(const Dims& d) : dims_(d) {
  check_dims(d);
  const Eigen::Index n3 = 3 * d.nc;
  A.setZero(d.m, d.na);
  B.setZero(d.m, n3);
  b.setZero(d.m);
  C.setZero(n3, d.na);
  D.setZero(n3, n3);
  g.setZero(n3);
  mu.setZero(d.nc);
  lambda_a_min.setConstant(d.na, -std::numeric_limits<double>::infinity());
  lambda_a_max.setConstant(d.na, std::numeric_limits<double>::infinity());
  Wa.setZero(d.na);
  lambda_a_ref.setZero(d.na);
  Wc.setZero(n3);
  lambda_c_ref.setZero(n3);
}

Dims Problem::dims() const noexcept { return dims_; }

void init(const Dims& d, Problem& problem, Workspace& work, Results& results) {
  check_dims(d);
  problem = Problem(d);
  init(problem, work, results);
}

void init(const Problem& problem, Workspace& w, Results& r) {
  const Dims d = problem.dims();
  check_dims(d);
  const Eigen::Index n3 = 3 * d.nc, n = d.na + n3;
  w = Workspace{};
  w.dims = d;
  w.xhat.setZero(n);
  w.shat.setZero(n3);
  w.y.setZero(n);
  w.ys.setZero(n3);
  w.resume_y.setZero(n);
  w.resume_ys.setZero(n3);
  w.E.setZero(d.m, n);
  w.G.setZero(n3, n);
  w.Q0.setZero(n, n);
  w.GtG.setZero(n, n);
  w.K.setZero(n, n);
  w.q0.setZero(n);
  for (Eigen::VectorXd* v : {&w.x, &w.rhs, &w.tmp_n, &w.xhat_prev, &w.pen, &w.pen0}) v->setZero(n);
  w.pen_bcl.setOnes(n);
  w.pen_prof.setOnes(n);
  w.rho_bcl.setOnes(n3);
  w.rho_prof.setOnes(n3);
  for (Eigen::VectorXd* v : {&w.s, &w.tmp_s, &w.shat_prev, &w.rho_v, &w.rho0}) v->setZero(n3);
  w.Gs.setZero(n3, n);
  w.r_m.setZero(d.m);
  w.modes.assign(static_cast<std::size_t>(d.nc), Mode::Break);
  const Eigen::Index nrow = d.na + 5 * d.nc;  // at most 5 rows per contact (sliding held at zero speed)
  w.pmodes.assign(static_cast<std::size_t>(d.nc), Mode::Break);
  w.ptheta.setZero(d.nc);
  w.pact.assign(static_cast<std::size_t>(d.na), 0);
  w.R.setZero(nrow, n);
  w.Rs.setZero(nrow, n);
  for (Eigen::VectorXd* v : {&w.rr, &w.rho_r, &w.nu, &w.pres}) v->setZero(nrow);
  w.prow.assign(static_cast<std::size_t>(d.nc), 0);
  w.Kp.setZero(n, n);
  w.pzi.assign(static_cast<std::size_t>(n), -1);
  w.pzprim.assign(static_cast<std::size_t>(n), 0);
  w.pfree.assign(static_cast<std::size_t>(n), 0);
  w.ppivot.assign(static_cast<std::size_t>(nrow), -1);
  w.pgrow.assign(static_cast<std::size_t>(nrow), 0);
  for (Eigen::VectorXd* v : {&w.pzs, &w.px0, &w.pz, &w.pzp, &w.pzh, &w.pzr, &w.pgf}) v->setZero(n);
  w.pA.setZero(nrow, n);
  for (Eigen::VectorXd* v : {&w.pc, &w.pgn}) v->setZero(nrow);
  for (Eigen::VectorXd* v : {&w.px, &w.px_prev, &w.px_save, &w.prhs}) v->setZero(n);
  w.ps.setZero(n3);
  for (Eigen::VectorXd* v : {&w.pgrad, &w.pgrad0, &w.ptheta0, &w.pdh, &w.pv}) v->setZero(d.nc);
  w.ptied = w.btied = -1;
  w.ptied_sign = w.btied_sign = 0;
  w.pH.setZero(d.nc, d.nc);
  w.pH_keep.setZero(d.nc, d.nc);
  w.pH_keep_modes.assign(static_cast<std::size_t>(d.nc), Mode::Break);
  w.pH_keep_corner.assign(static_cast<std::size_t>(d.nc), 0);
  w.pH_keep_act.assign(static_cast<std::size_t>(d.na), 0);
  for (Eigen::VectorXd* v : {&w.pqs, &w.pqy, &w.pqhs}) v->setZero(d.nc);
  w.pH_keep_valid = false;
  w.pfact_nz = w.pfact_ng = -1;
  for (Eigen::MatrixXd* m : {&w.psz, &w.psz_prev, &w.psb}) m->setZero(n, d.nc);
  for (Eigen::MatrixXd* m : {&w.psy, &w.psc, &w.psr}) m->setZero(nrow, d.nc);
  for (Eigen::MatrixXd* m : {&w.pJ, &w.pQJ, &w.pHu}) m->setZero(n, n);
  for (Eigen::VectorXd* v : {&w.pu, &w.pdu, &w.pgu, &w.pwv}) v->setZero(n);
  for (Eigen::VectorXd* v : {&w.pcv, &w.pnu}) v->setZero(nrow);
  w.pthidx.assign(static_cast<std::size_t>(d.nc), -1);
  w.prowg.assign(static_cast<std::size_t>(nrow), -1);
  w.pfa_count = 0;
  w.pfa_modes.assign(static_cast<std::size_t>(d.nc), Mode::Break);
  w.pfa_corner.assign(static_cast<std::size_t>(d.nc), 0);
  w.pfa_act.assign(static_cast<std::size_t>(d.na), 0);
  for (Eigen::VectorXd* v : {&w.pfa_u1, &w.pfa_u2}) v->setZero(n);
  w.pfa_nu.setZero(nrow);
  w.solve_count = 0;
  w.bx.setZero(n);
  w.by.setZero(n);
  w.bs.setZero(n3);
  w.bys.setZero(n3);
  w.btheta.setZero(d.nc);
  w.bmodes.assign(static_cast<std::size_t>(d.nc), Mode::Break);
  w.bact.assign(static_cast<std::size_t>(d.na), 0);
  w.pcorner.assign(static_cast<std::size_t>(d.nc), 0);
  w.bcorner.assign(static_cast<std::size_t>(d.nc), 0);
  w.initialized = true;
  w.warm_valid = false;
  w.resume = false;

  r = Results{};
  r.lambda_a.setZero(d.na);
  r.lambda_c.setZero(n3);
  r.sigma.setZero(n3);
  r.y_a.setZero(d.na);
  r.y_c.setZero(n3);
  r.y_sigma.setZero(n3);
  r.modes.assign(static_cast<std::size_t>(d.nc), Mode::Break);
  r.contact_complementarity.setZero(d.nc);
}

namespace {
bool sized(const Eigen::MatrixXd& M, Eigen::Index r, Eigen::Index c) {
  return M.rows() == r && M.cols() == c;
}
bool sized(const Eigen::VectorXd& v, Eigen::Index r) { return v.size() == r; }
}  // namespace

bool check(const Problem& p, const Workspace& w) noexcept {
  const Dims d = w.dims;
  if (!w.initialized || !(p.dims() == d)) return false;
  const Eigen::Index n3 = 3 * d.nc;
  if (!sized(p.A, d.m, d.na) || !sized(p.B, d.m, n3) || !sized(p.b, d.m) || !sized(p.C, n3, d.na) ||
      !sized(p.D, n3, n3) || !sized(p.g, n3) || !sized(p.mu, d.nc) || !sized(p.lambda_a_min, d.na) ||
      !sized(p.lambda_a_max, d.na) || !sized(p.Wa, d.na) || !sized(p.lambda_a_ref, d.na) ||
      !sized(p.Wc, n3) || !sized(p.lambda_c_ref, n3))
    return false;
  // all_finite is false for NaN and Inf alike.
  using detail::all_finite;
  if (!all_finite(p.A) || !all_finite(p.B) || !all_finite(p.b) || !all_finite(p.C) || !all_finite(p.D) ||
      !all_finite(p.g) || !all_finite(p.mu) || !all_finite(p.Wa) || !all_finite(p.lambda_a_ref) ||
      !all_finite(p.Wc) || !all_finite(p.lambda_c_ref))
    return false;
  if ((p.mu.array() < 0).any() || (p.Wa.array() < 0).any() || (p.Wc.array() < 0).any()) return false;
  for (Eigen::Index i = 0; i < d.na; ++i) {
    const double lo = p.lambda_a_min[i], hi = p.lambda_a_max[i];
    // NaN bounds fail both comparisons; ±inf bounds are allowed; lo = +inf or hi = −inf is empty.
    if (!(lo <= hi) || lo == std::numeric_limits<double>::infinity() ||
        hi == -std::numeric_limits<double>::infinity())
      return false;
  }
  return true;
}

void reset_warm_start(Workspace& w) noexcept {
  w.warm_valid = false;
  w.polish_valid = false;
  w.resume = false;
  w.pfa_count = 0;
}

}  // namespace ciid::qpcc
