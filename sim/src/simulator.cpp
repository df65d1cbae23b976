#include "ciid/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "ciid/common/config_error.hpp"
#include "ciid/dynamics/algorithms.hpp"

namespace ciid::sim {

namespace {

bool finite(const Eigen::VectorXd& x) { return x.allFinite(); }

// A joint within this distance of a limit (rad or m), plus what it could travel in a sub-step,
// gets its end-stop row: far from every limit (the usual case) the NCP is the contacts' alone.
constexpr double kStopMargin = 0.02;

// Revolute and prismatic joints whose URDF limits are finite (continuous joints have none).
int count_stops(const dynamics::Model& m, bool enabled) {
  int n = 0;
  if (!enabled) return 0;
  for (int b = 1; b < m.nbodies(); ++b) {
    const dynamics::Joint& j = m.bodies[static_cast<std::size_t>(b)].joint;
    if ((j.type == dynamics::JointType::Revolute || j.type == dynamics::JointType::Prismatic) &&
        std::isfinite(m.lower_position_limit(j.idx_q)) && std::isfinite(m.upper_position_limit(j.idx_q)))
      ++n;
  }
  return n;
}

// Cholesky written out (lower part, in place) so the factor lives in preallocated storage whatever
// the model size: no Eigen decomposition object that might reallocate.
bool cholesky_in_place(Eigen::MatrixXd& a) {
  const Eigen::Index n = a.rows();
  for (Eigen::Index j = 0; j < n; ++j) {
    double d = a(j, j) - a.row(j).head(j).squaredNorm();
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    a(j, j) = d;
    for (Eigen::Index i = j + 1; i < n; ++i) a(i, j) = (a(i, j) - a.row(i).head(j).dot(a.row(j).head(j))) / d;
  }
  return true;
}

// x := (L Lᵀ)⁻¹ x for each column of x.
template <typename Derived>
void cholesky_solve(const Eigen::MatrixXd& l, Eigen::MatrixBase<Derived>& x) {
  const Eigen::Index n = l.rows();
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    for (Eigen::Index i = 0; i < n; ++i) {
      double s = x(i, c);
      for (Eigen::Index k = 0; k < i; ++k) s -= l(i, k) * x(k, c);
      x(i, c) = s / l(i, i);
    }
    for (Eigen::Index i = n - 1; i >= 0; --i) {
      double s = x(i, c);
      for (Eigen::Index k = i + 1; k < n; ++k) s -= l(k, i) * x(k, c);
      x(i, c) = s / l(i, i);
    }
  }
}

}  // namespace

const char* to_string(StepStatus s) noexcept {
  switch (s) {
    case StepStatus::kOk:
      return "ok";
    case StepStatus::kSolverNotConverged:
      return "solver_not_converged";
    case StepStatus::kTooManyContacts:
      return "too_many_contacts";
    case StepStatus::kFailed:
      return "failed";
  }
  return "unknown";
}

Simulator::Simulator(std::shared_ptr<const dynamics::Model> model, std::unique_ptr<ContactDetector> detector,
                     JointProperties joints, SimSettings settings)
    : model_(std::move(model)),
      detector_(std::move(detector)),
      joints_(std::move(joints)),
      settings_(settings),
      nq_(model_->nq),
      nv_(model_->nv),
      nj_(model_->nv - model_->joint_v_offset()),
      joff_(model_->joint_v_offset()),
      nc_max_(detector_ ? detector_->max_contacts() : 0),
      nl_max_(count_stops(*model_, settings.joint_limits)),
      data_(*model_),
      ws_(nc_max_ + nl_max_),
      result_(nc_max_ + nl_max_) {
  const std::string src = model_->source_file;
  if (!(settings_.dt > 0.0) || !std::isfinite(settings_.dt)) throw ConfigError(src, "sim.dt", "must be > 0");
  if (settings_.substeps < 1) throw ConfigError(src, "sim.substeps", "must be >= 1");
  if (!(settings_.baumgarte >= 0.0 && settings_.baumgarte <= 1.0))
    throw ConfigError(src, "sim.baumgarte", "must be in [0, 1]");
  auto fill = [&](Eigen::VectorXd& x, double dflt, const char* key) {
    if (x.size() == 0) x = Eigen::VectorXd::Constant(nv_, dflt);
    if (x.size() != nv_) throw ConfigError(src, key, "needs one value per velocity coordinate");
    for (int i = 0; i < joff_; ++i) x(i) = dflt;
    for (int i = joff_; i < nv_; ++i)
      if (std::isnan(x(i)) || x(i) < 0.0) throw ConfigError(src, key, "must be >= 0");
  };
  fill(joints_.armature, 0.0, "armature");
  fill(joints_.damping, 0.0, "damping");
  fill(joints_.friction, 0.0, "friction");
  fill(joints_.effort_limit, std::numeric_limits<double>::infinity(), "effort_limit");

  q_ = dynamics::neutral_configuration(*model_);
  v_ = Eigen::VectorXd::Zero(nv_);
  tau_cmd_ = Eigen::VectorXd::Zero(nj_);
  tau_applied_ = Eigen::VectorXd::Zero(nj_);
  M_ = Eigen::MatrixXd::Zero(nv_, nv_);
  L_ = Eigen::MatrixXd::Zero(nv_, nv_);
  rhs_ = vfree_ = vnext_ = minv_diag_ = unit_ = Eigen::VectorXd::Zero(nv_);
  qnext_ = Eigen::VectorXd::Zero(nq_);
  J6_ = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, nv_);
  const int rows = nc_max_ + nl_max_;
  Jc_ = Eigen::MatrixXd::Zero(3 * rows, nv_);
  MinvJt_ = Eigen::MatrixXd::Zero(nv_, 3 * rows);
  G_ = Eigen::MatrixXd::Zero(3 * rows, 3 * rows);
  g_ = Eigen::VectorXd::Zero(3 * rows);
  mu_ = Eigen::VectorXd::Zero(rows);
  contacts_.resize(static_cast<std::size_t>(nc_max_));
  if (nl_max_ > 0) {
    for (int b = 1; b < model_->nbodies(); ++b) {
      const dynamics::Joint& j = model_->bodies[static_cast<std::size_t>(b)].joint;
      if ((j.type == dynamics::JointType::Revolute || j.type == dynamics::JointType::Prismatic) &&
          std::isfinite(model_->lower_position_limit(j.idx_q)) &&
          std::isfinite(model_->upper_position_limit(j.idx_q))) {
        const double lo = model_->lower_position_limit(j.idx_q), hi = model_->upper_position_limit(j.idx_q);
        if (!(lo <= hi))
          throw ConfigError(src, "joint " + j.name, "lower position limit above the upper one");
        stops_.push_back({j.idx_q, j.idx_v, lo, hi});
      }
    }
    limits_.resize(stops_.size());
  }
  W_ = Eigen::MatrixXd::Zero(nv_, nv_);
  lam_f_ = Eigen::VectorXd::Zero(nv_);
  for (int i = joff_; i < nv_; ++i) any_friction_ |= joints_.friction(i) > 0.0;
}

void Simulator::set_state(const Eigen::Ref<const Eigen::VectorXd>& q,
                          const Eigen::Ref<const Eigen::VectorXd>& v) noexcept {
  if (q.size() != nq_ || v.size() != nv_) return;
  q_ = q;
  v_ = v;
  dynamics::normalize_configuration(*model_, q_);
}

void Simulator::set_torque(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept {
  if (tau.size() != nj_) return;
  for (int i = 0; i < nj_; ++i) tau_cmd_(i) = std::isfinite(tau(i)) ? tau(i) : 0.0;  // no NaN reaches a motor
}

void Simulator::set_pd_hold(const PdHold& pd) {
  if (pd.enabled && (pd.kp.size() != nj_ || pd.kd.size() != nj_ || pd.q_target.size() != nj_))
    throw ConfigError(model_->source_file, "control", "PD gains and target need one value per joint");
  pd_ = pd;
}

void Simulator::set_pushes(std::vector<Push> pushes) {
  for (const Push& p : pushes)
    if (p.frame < 0 || p.frame >= model_->nframes())
      throw ConfigError(model_->source_file, "pushes.frame", "no such frame");
  pushes_ = std::move(pushes);
}

StepStatus Simulator::step() noexcept {
  info_ = StepInfo{};
  const int ns = settings_.substeps;
  const double h = settings_.dt / ns;
  const double t0 = time_;
  for (int k = 0; k < ns; ++k) {
    if (!substep(h)) {
      info_.status = StepStatus::kFailed;
      time_ = t0 + settings_.dt;  // state unchanged, but time moves on as it would on hardware
      return info_.status;
    }
    time_ = t0 + h * (k + 1);
  }
  time_ = t0 + settings_.dt;
  return info_.status;
}

bool Simulator::substep(double h) noexcept {
  const dynamics::Model& m = *model_;
  // Kinematics, Jacobians and dynamics at the start of the sub-step.
  dynamics::compute_joint_jacobians(m, data_, q_);
  dynamics::update_frame_placements(m, data_);
  dynamics::crba(m, data_, q_);
  dynamics::nonlinear_effects(m, data_, q_, v_);

  M_ = data_.M;
  for (int i = joff_; i < nv_; ++i) M_(i, i) += joints_.armature(i) + h * joints_.damping(i);
  L_ = M_;
  if (!cholesky_in_place(L_)) return false;

  // Emulated motor drivers: command + PD hold, saturated like the motors would.
  for (int j = 0; j < nj_; ++j) {
    double tau = tau_cmd_(j);
    if (pd_.enabled)
      tau += pd_.kp(j) * (pd_.q_target(j) - q_(m.joint_q_offset() + j)) - pd_.kd(j) * v_(joff_ + j);
    const double lim = joints_.effort_limit(joff_ + j);
    tau_applied_(j) = std::clamp(tau, -lim, lim);
  }
  rhs_ = -data_.nle;
  rhs_.tail(nj_) += tau_applied_;
  for (const Push& p : pushes_) {
    if (time_ < p.start || time_ >= p.start + p.duration) continue;
    dynamics::frame_jacobian(m, data_, p.frame, J6_);
    Eigen::Matrix<double, 6, 1> w;
    w << p.force, p.torque;
    rhs_.noalias() += J6_.transpose() * w;
  }
  rhs_ *= h;
  vfree_ = rhs_;
  cholesky_solve(L_, vfree_);
  vfree_ += v_;

  // Joint Coulomb friction: the impulses λ_f, |λ_f,j| <= friction_j·h, that bring the joints'
  // velocities as close to zero as the bounds allow, through the joint-space Delassus W = M̃⁻¹:
  // a box-constrained problem solved by projected Gauss–Seidel (exact at its fixed point: a joint
  // with |λ_f,j| below its bound ends at zero velocity). Friction is resolved before the contacts,
  // not jointly with them (a splitting; the joint friction of the robots is small).
  if (any_friction_) {
    W_.setIdentity();
    cholesky_solve(L_, W_);
    lam_f_.setZero();
    for (int sweep = 0; sweep < 100; ++sweep) {
      double change = 0.0;
      for (int i = joff_; i < nv_; ++i) {
        const double cap = joints_.friction(i) * h;
        if (cap <= 0.0) continue;
        const double vi = vfree_(i) + W_.row(i).dot(lam_f_);
        const double li = std::clamp(lam_f_(i) - vi / W_(i, i), -cap, cap);
        change = std::max(change, std::abs(li - lam_f_(i)) * W_(i, i));
        lam_f_(i) = li;
      }
      if (change < 1e-12) break;  // m/s
    }
    vfree_.noalias() += W_ * lam_f_;
  }

  // Contacts, then end stops: one NCP.
  const int nc = detector_ ? detector_->detect(m, data_, contacts_.data(), nc_max_) : 0;
  if (detector_ && detector_->dropped() > 0 && info_.status == StepStatus::kOk)
    info_.status = StepStatus::kTooManyContacts;
  int nl = 0;
  for (const Stop& s : stops_) {
    const double q = q_(s.q_index);
    const double reach = kStopMargin + h * (std::abs(v_(s.v_index)) + std::abs(vfree_(s.v_index)));
    // The nearer limit only (lower <= upper): a joint cannot touch both.
    const bool low = q - s.lower <= s.upper - q;
    const double gap = low ? q - s.lower : s.upper - q;
    if (gap < reach) limits_[static_cast<std::size_t>(nl++)] = {s.v_index, s.q_index, low ? 1 : -1, gap};
  }
  info_.num_limits = nl;
  const int rows = nc + nl;
  const int n = 3 * rows;
  if (rows > 0) {
    for (int i = 0; i < nc; ++i) {
      const ContactPoint& c = contacts_[static_cast<std::size_t>(i)];
      dynamics::point_jacobian(m, data_, c.body, c.point, J6_);
      Jc_.middleRows(3 * i, 3).noalias() = c.frame.transpose() * J6_.topRows<3>();
      info_.max_penetration = std::max(info_.max_penetration, -std::min(c.gap, 0.0));
      mu_(i) = c.mu;
    }
    // An end stop: no tangential rows (μ = 0 keeps their impulses at zero), normal ±e_j.
    for (int i = 0; i < nl; ++i) {
      const LimitRow& l = limits_[static_cast<std::size_t>(i)];
      auto r = Jc_.middleRows(3 * (nc + i), 3);
      r.setZero();
      r(2, l.v_index) = static_cast<double>(l.side);
      mu_(nc + i) = 0.0;
    }
    auto Jc = Jc_.topRows(n);
    auto MinvJt = MinvJt_.leftCols(n);
    MinvJt = Jc.transpose();
    cholesky_solve(L_, MinvJt);
    G_.topLeftCorner(n, n).noalias() = Jc * MinvJt;
    g_.head(n).noalias() = Jc * vfree_;
    for (int i = 0; i < rows; ++i) {
      const double gap =
          i < nc ? contacts_[static_cast<std::size_t>(i)].gap : limits_[static_cast<std::size_t>(i - nc)].gap;
      g_(3 * i + 2) += (gap >= 0.0 ? gap : settings_.baumgarte * gap) / h;
    }
    forward::Settings st = settings_.solver;
    st.warm_start = st.warm_start && result_.num_contacts == rows;
    const forward::SolveStatus s =
        forward::solve(st, G_.topLeftCorner(n, n), g_.head(n), mu_.head(rows), ws_, result_);
    if (s == forward::SolveStatus::kMaxIterations) {
      if (info_.status == StepStatus::kOk) info_.status = StepStatus::kSolverNotConverged;
    } else if (s != forward::SolveStatus::kSolved) {
      return false;
    }
    info_.solver_iterations = std::max(info_.solver_iterations, result_.iterations);
    info_.solver_residual = std::max(info_.solver_residual, result_.residual);
    vnext_ = vfree_;
    vnext_.noalias() += MinvJt * result_.lambda.head(n);
  } else {
    result_.num_contacts = 0;
    vnext_ = vfree_;
  }
  info_.num_contacts = nc;

  dynamics::integrate(m, q_, vnext_, h, qnext_);
  dynamics::normalize_configuration(m, qnext_);
  if (!finite(qnext_) || !finite(vnext_)) return false;
  q_ = qnext_;
  v_ = vnext_;
  return true;
}

double Simulator::kinetic_energy() {
  double e = dynamics::kinetic_energy(*model_, data_, q_, v_);
  for (int i = joff_; i < nv_; ++i) e += 0.5 * joints_.armature(i) * v_(i) * v_(i);
  return e;
}

double Simulator::energy() { return kinetic_energy() + dynamics::potential_energy(*model_, data_, q_); }

Eigen::Matrix<double, 6, 1> Simulator::momentum() {
  dynamics::forward_kinematics(*model_, data_, q_, v_);
  Eigen::Matrix<double, 6, 1> total = Eigen::Matrix<double, 6, 1>::Zero();
  for (int b = 1; b < model_->nbodies(); ++b) {
    const Eigen::Matrix<double, 6, 1> hb =
        model_->bodies[static_cast<std::size_t>(b)].inertia.matrix() * data_.v[static_cast<std::size_t>(b)];
    const dynamics::SE3& X = data_.oMb[static_cast<std::size_t>(b)];
    const Eigen::Vector3d f = X.R * hb.head<3>();
    total.head<3>() += f;
    total.tail<3>() += X.R * hb.tail<3>() + X.p.cross(f);
  }
  return total;
}

}  // namespace ciid::sim
