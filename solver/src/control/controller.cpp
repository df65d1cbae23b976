#include "ciid/control/controller.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "ciid/common/config_error.hpp"
#include "ciid/dynamics/algorithms.hpp"

namespace ciid::control {

const char* to_string(TaskType t) noexcept {
  switch (t) {
    case TaskType::kFramePosition:
      return "frame_position";
    case TaskType::kFrameOrientation:
      return "frame_orientation";
    case TaskType::kFramePose:
      return "frame_pose";
    case TaskType::kBasePose:
      return "base_pose";
    case TaskType::kCom:
      return "com";
    case TaskType::kPosture:
      return "posture";
    case TaskType::kContactForce:
      return "contact_force";
    case TaskType::kContactVelocity:
      return "contact_velocity";
    case TaskType::kAngularMomentum:
      return "angular_momentum";
  }
  return "?";
}

const char* to_string(StepStatus s) noexcept {
  switch (s) {
    case StepStatus::kOk:
      return "ok";
    case StepStatus::kNotConverged:
      return "not_converged";
    case StepStatus::kInvalidInput:
      return "invalid_input";
    case StepStatus::kNumericalFailure:
      return "numerical_failure";
  }
  return "?";
}

namespace {

using Clock = std::chrono::steady_clock;
double us_since(Clock::time_point t0) noexcept {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// Rotation error as a world-axes rotation vector: R_des = exp([e]x) R.
Eigen::Vector3d rotation_error(const Eigen::Matrix3d& R_des, const Eigen::Matrix3d& R) noexcept {
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(R_des * R.transpose()));
  return aa.angle() * aa.axis();
}

bool target_finite(const TaskTarget& t, int na) noexcept {
  return t.position.allFinite() && t.rotation.allFinite() && t.velocity.allFinite() &&
         t.acceleration.allFinite() && t.force.allFinite() && std::isfinite(t.weight_scale) &&
         t.weight_scale >= 0.0 && t.joints_q.size() == na && t.joints_v.size() == na &&
         t.joints_a.size() == na && t.joints_q.allFinite() && t.joints_v.allFinite() &&
         t.joints_a.allFinite();
}

// Whether a task's rows hold (ask J v+ = 0) this tick. The target must be at rest. The hold
// engages when the error and the measured velocity over the weighted rows (a mask's rows of weight
// 0 do not count) are within hold_error and hold_velocity, and once on, it stays on until the
// error passes hold_release or the velocity hold_release_velocity. The hold itself stops the
// motion, and releasing it on a velocity reading's noise handed the pad back to the PD, which kept
// the noise's motion going; but a held task asks for a stop within one tick, and on a glitch of
// the velocity estimate that saturated the torques and the solves hit the iteration limit.
bool rest_hold(const TaskSpec& T, bool was_holding, const Eigen::Matrix<double, 6, 1>& e,
               const Eigen::Matrix<double, 6, 1>& Jv, const Eigen::Matrix<double, 6, 1>& vdes,
               const Eigen::Matrix<double, 6, 1>& aff) noexcept {
  if (!(T.hold_error > 0.0)) return false;
  double e2 = 0.0, v2 = 0.0;
  for (int k = 0; k < T.dim; ++k) {
    if (!(T.weight[k] > 0.0)) continue;
    if (vdes[k] != 0.0 || aff[k] != 0.0) return false;
    e2 += e[k] * e[k];
    v2 += Jv[k] * Jv[k];
  }
  if (was_holding)
    return e2 <= T.hold_release * T.hold_release && v2 <= T.hold_release_velocity * T.hold_release_velocity;
  return e2 <= T.hold_error * T.hold_error && v2 <= T.hold_velocity * T.hold_velocity;
}

}  // namespace

Controller::Controller(std::shared_ptr<const dynamics::Model> model, contact::Environment env,
                       std::vector<TaskSpec> tasks, std::vector<std::string> contact_links,
                       contact::ContactSettings contact_settings, ControllerSettings settings,
                       Eigen::VectorXd torque_limit, const std::string& source)
    : model_(std::move(model)),
      tasks_(std::move(tasks)),
      settings_(settings),
      torque_limit_(std::move(torque_limit)) {
  const dynamics::Model& M = *model_;
  nv_ = M.nv;
  na_ = M.nv - M.joint_v_offset();
  if (torque_limit_.size() != na_)
    throw ConfigError(source, "actuation", "torque limit vector has the wrong size");
  if (!(settings_.dt > 0.0) || !std::isfinite(settings_.dt)) throw ConfigError(source, "dt", "must be > 0");
  data_ = std::make_unique<dynamics::Data>(M);
  contact_model_ = std::make_unique<contact::ContactModel>(
      contact_links.empty() ? std::vector<contact::RobotShape>{}
                            : contact::shapes_from_model(M, contact_links, source, "contact.links"),
      std::move(env), contact_settings, source);
  nc_ = contact_settings.max_contacts;
  contacts_ = contact_model_->make_set(nv_);

  // A contact-velocity task has rows for every contact slot: its per-axis weights repeated.
  for (TaskSpec& t : tasks_) {
    if (t.type != TaskType::kContactVelocity || t.dim == 3 * nc_) continue;
    if (t.weight.size() != 3 || t.kp.size() != 3)
      throw ConfigError(source, "tasks." + t.name, "contact_velocity needs 3 weights and gains (t1, t2, n)");
    t.weight = t.weight.replicate(nc_, 1).eval();
    t.kp = t.kp.replicate(nc_, 1).eval();
    t.kd = Eigen::VectorXd::Zero(3 * nc_);
    t.dim = 3 * nc_;
  }

  task_row_.clear();
  holding_.assign(tasks_.size(), 0);
  hold_ok_.assign(tasks_.size(), 0);
  m_task_ = 0;
  for (const TaskSpec& t : tasks_) {
    task_row_.push_back(m_task_);
    m_task_ += t.dim;
    has_momentum_task_ |= t.type == TaskType::kAngularMomentum;
  }
  m_limit_ = settings_.joint_limits ? na_ : 0;
  m_ = m_task_ + m_limit_;
  const int n3 = 3 * nc_;
  Jt_ = Eigen::MatrixXd::Zero(m_, nv_);
  rt_ = Eigen::VectorXd::Zero(m_);
  Sc_ = Eigen::MatrixXd::Zero(m_, n3);
  Z_ = Eigen::MatrixXd::Zero(nv_, m_ + na_ + n3);
  frameJ_ = Eigen::MatrixXd::Zero(6, nv_);
  b_ = vfr_ = tmp_nv_ = tmp_nv2_ = Eigen::VectorXd::Zero(nv_);
  q_ = Eigen::VectorXd::Zero(M.nq);
  limit_lo_ = limit_hi_ = Eigen::VectorXd::Zero(na_);
  llt_ = Eigen::LLT<Eigen::MatrixXd>(nv_);
  solver_ = qpcc::Solver(qpcc::Dims{na_, nc_, m_}, settings_.solver);
  solver_.problem.lambda_a_min = -torque_limit_ * settings_.dt;
  solver_.problem.lambda_a_max = torque_limit_ * settings_.dt;
  solver_.problem.Wa.setConstant(settings_.torque_regularization);
  solver_.problem.Wc.setConstant(settings_.contact_regularization);
  if (settings_.regularize_to_equilibrium && !M.floating_base)
    throw ConfigError(source, "regularization.contacts_toward", "'equilibrium' needs a floating base");
  prev_ids_.assign(static_cast<std::size_t>(nc_), contact::ContactId{});
  ws_xhat_ = Eigen::VectorXd::Zero(na_ + n3);
  ws_y_ = Eigen::VectorXd::Zero(na_ + n3);
  ws_shat_ = Eigen::VectorXd::Zero(n3);
  ws_ys_ = Eigen::VectorXd::Zero(n3);
  if (!(settings_.gap_stabilization > 0.0 && settings_.gap_stabilization <= 1.0))
    throw ConfigError(source, "contact.gap_stabilization", "must be in (0, 1]");
  const MeasuredStateSettings& ms = settings_.measured_state;
  if (ms.delay_ticks < 0 || ms.delay_ticks > 1)
    throw ConfigError(source, "measured_state.delay_ticks", "must be 0 or 1");
  if (!(ms.joint_position_gain >= 0.0 && ms.joint_position_gain <= 1.0))
    throw ConfigError(source, "measured_state.joint_position_gain", "must be in [0, 1]");
  if (!(ms.joint_velocity_gain >= 0.0 && ms.joint_velocity_gain <= 1.0))
    throw ConfigError(source, "measured_state.joint_velocity_gain", "must be in [0, 1]");
  for (const auto& [v, key] : {std::pair{&ms.joint_position_step, "measured_state.joint_position_step"},
                               std::pair{&ms.joint_velocity_step, "measured_state.joint_velocity_step"}})
    if ((v->size() != 0 && v->size() != na_) || !v->allFinite() || (v->size() > 0 && v->minCoeff() < 0.0))
      throw ConfigError(source, key, "expected one value >= 0 per actuated joint");
  if ((ms.joint_position_gain == 0.0 && ms.joint_position_step.size() == 0) ||
      (ms.joint_velocity_gain == 0.0 && ms.joint_velocity_step.size() == 0))
    throw ConfigError(source, "measured_state",
                      "a gain of 0 needs the joint's step (else the measurement is unused)");
  if (settings_.gap_observer && ms.joint_position_step.size() != na_)
    throw ConfigError(source, "contact.gap_observer",
                      "needs measured_state.joint_position_step (the readings' resolution)");
  gap_ = gap_pred_ = Eigen::VectorXd::Zero(nc_);
  loaded_.assign(static_cast<std::size_t>(nc_), 0);
  stuck_.assign(static_cast<std::size_t>(nc_), 0);
  proj_J_ = Eigen::MatrixXd::Zero(n3, nv_);
  proj_Y_ = Eigen::MatrixXd::Zero(nv_, n3);
  proj_G_ = Eigen::MatrixXd::Zero(n3, n3);
  proj_r_ = Eigen::VectorXd::Zero(n3);
  est_ = make_state();
  est_dv_ = Eigen::VectorXd::Zero(nv_);
  est_q_tmp_ = Eigen::VectorXd::Zero(M.nq);
}

Controller::Targets Controller::make_targets() const {
  Targets t;
  for (const TaskSpec& s : tasks_) {
    TaskTarget x = s.initial;
    if (x.joints_q.size() != na_) x.joints_q = Eigen::VectorXd::Zero(na_);
    if (x.joints_v.size() != na_) x.joints_v = Eigen::VectorXd::Zero(na_);
    if (x.joints_a.size() != na_) x.joints_a = Eigen::VectorXd::Zero(na_);
    t.push_back(x);
  }
  return t;
}

State Controller::make_state() const {
  State s;
  s.q = dynamics::neutral_configuration(*model_);
  s.v = Eigen::VectorXd::Zero(nv_);
  return s;
}

Command Controller::make_command() const {
  Command c;
  c.tau = Eigen::VectorXd::Zero(na_);
  c.v_next = Eigen::VectorXd::Zero(nv_);
  c.contact_ids.assign(static_cast<std::size_t>(nc_), contact::ContactId{});
  c.contact_frames.assign(static_cast<std::size_t>(nc_), -1);
  c.lambda_c = Eigen::VectorXd::Zero(3 * nc_);
  c.modes.assign(static_cast<std::size_t>(nc_), qpcc::Mode::Break);
  return c;
}

int Controller::task_index(const std::string& name) const {
  for (std::size_t i = 0; i < tasks_.size(); ++i)
    if (tasks_[i].name == name) return static_cast<int>(i);
  return -1;
}

void Controller::reset_warm_start() noexcept {
  solver_.reset_warm_start();
  prev_count_ = 0;
  std::fill(holding_.begin(), holding_.end(), char{0});
  have_est_ = false;
  have_gap_pred_ = false;
}

void Controller::estimate_gaps() noexcept {
  // Before remap_warm_start: prev_ids_ / gap_pred_ are still last tick's.
  const int nact = contacts_.size();
  const int ov = model_->joint_v_offset();
  const Eigen::VectorXd& step = settings_.measured_state.joint_position_step;
  for (int i = 0; i < nact; ++i) {
    const double measured = contacts_[i].gap;
    gap_[i] = measured;
    if (!settings_.gap_observer || !have_gap_pred_) continue;
    const int src = prev_slot(contacts_[i].id);
    if (src < 0) continue;
    const double c = contacts_.jacobian().row(3 * i + 2).segment(ov, na_).cwiseAbs().dot(step);
    gap_[i] = std::clamp(gap_pred_[src], measured - c, measured + c);
  }
}

const State& Controller::estimate(const State& m) noexcept {
  const MeasuredStateSettings& ms = settings_.measured_state;
  const dynamics::Model& M = *model_;
  const int oq = M.joint_q_offset(), ov = M.joint_v_offset();
  const double kq = ms.joint_position_gain, kv = ms.joint_velocity_gain;
  if (!have_est_) {
    // Nothing predicted yet (first tick, after a reset or a failed step): the measurement.
    est_.q = m.q;
    est_.v = m.v;
    have_est_ = true;
    return est_;
  }
  // Last tick's state moved by the velocity change its step predicted: q ⊕ dt (v + Δv).
  const auto predict = [&]() noexcept {
    est_.v += est_dv_;
    dynamics::integrate(M, est_.q, est_.v, settings_.dt, est_q_tmp_);
    est_.q = est_q_tmp_;
  };
  // The actuated joints: blend toward the measurement; the base: measured.
  const auto correct = [&]() noexcept {
    est_.q.tail(na_) += kq * (m.q.tail(na_) - est_.q.tail(na_));
    est_.v.tail(na_) += kv * (m.v.tail(na_) - est_.v.tail(na_));
    if (ms.joint_position_step.size() == na_)
      est_.q.tail(na_) = est_.q.tail(na_)
                             .cwiseMax(m.q.tail(na_) - ms.joint_position_step)
                             .cwiseMin(m.q.tail(na_) + ms.joint_position_step);
    if (ms.joint_velocity_step.size() == na_)
      est_.v.tail(na_) = est_.v.tail(na_)
                             .cwiseMax(m.v.tail(na_) - ms.joint_velocity_step)
                             .cwiseMin(m.v.tail(na_) + ms.joint_velocity_step);
    est_.q.head(oq) = m.q.head(oq);
    est_.v.head(ov) = m.v.head(ov);
  };
  if (ms.delay_ticks == 0) {
    predict();  // the prior for this tick
    correct();  // with this tick's measurement
  } else {
    correct();  // the measurement is of last tick's state: correct that estimate
    predict();  // then one tick forward, to the state this tick's torques act on
  }
  project_contact_velocity();
  return est_;
}

void Controller::project_contact_velocity() noexcept {
  // A rigid contact the last step kept loaded does not move along its normal (nor at all when it
  // stuck): remove that motion from the estimate, v ← v − M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹ J v (the M-metric
  // projection, i.e. the inelastic impulse the surface applies). The rest of the estimate is
  // untouched. Quantized joint velocities give the pad an apparent normal velocity of ~1 mm/s,
  // which the one-tick contact model turns into m·v/dt ≈ 3 N of force error. Uses the last step's
  // contact Jacobians and Cholesky factor of M (one tick old, like the flags).
  if (!settings_.measured_state.project_contacts) return;
  int n = 0;
  for (int k = 0; k < prev_count_ && n + 3 <= 3 * nc_; ++k) {
    const auto kk = static_cast<std::size_t>(k);
    if (!loaded_[kk]) continue;
    const auto J = contacts_.jacobian().middleRows(3 * k, 3);
    if (stuck_[kk]) {
      proj_J_.middleRows(n, 3) = J;
      n += 3;
    } else {
      proj_J_.row(n++) = J.row(2);
    }
  }
  if (n == 0) return;
  auto Y = proj_Y_.leftCols(n);
  Y = proj_J_.topRows(n).transpose();
  llt_.matrixL().solveInPlace(Y);  // Y = L⁻¹ Jᵀ
  auto G = proj_G_.topLeftCorner(n, n);
  G.noalias() = Y.transpose() * Y;  // J M⁻¹ Jᵀ
  G.diagonal().array() += 1e-12 * (1.0 + G.diagonal().maxCoeff());
  Eigen::LLT<Eigen::Ref<Eigen::MatrixXd>> chol(G);  // in place: no allocation
  if (chol.info() != Eigen::Success) return;
  auto r = proj_r_.head(n);
  r.noalias() = proj_J_.topRows(n) * est_.v;
  chol.solveInPlace(r);
  tmp_nv2_.noalias() = proj_J_.topRows(n).transpose() * r;
  llt_.solveInPlace(tmp_nv2_);
  est_.v -= tmp_nv2_;
}

void Controller::hold(const State& state, Targets& targets) noexcept {
  const dynamics::Model& M = *model_;
  dynamics::Data& d = *data_;
  q_ = state.q;
  dynamics::normalize_configuration(M, q_);
  dynamics::center_of_mass(M, d, q_);  // runs forward_kinematics(q)
  dynamics::update_frame_placements(M, d);
  for (std::size_t i = 0; i < tasks_.size() && i < targets.size(); ++i) {
    const TaskSpec& s = tasks_[i];
    TaskTarget& t = targets[i];
    t.velocity.setZero();
    t.acceleration.setZero();
    t.force.setZero();
    switch (s.type) {
      case TaskType::kFramePosition:
      case TaskType::kFrameOrientation:
      case TaskType::kFramePose:
      case TaskType::kBasePose:
        t.position = d.oMf[static_cast<std::size_t>(s.frame)].p;
        t.rotation = d.oMf[static_cast<std::size_t>(s.frame)].R;
        break;
      case TaskType::kCom:
        t.position = d.com;
        break;
      case TaskType::kPosture:
        if (t.joints_q.size() == na_) {
          t.joints_q = q_.tail(na_);
          t.joints_v.setZero();
          t.joints_a.setZero();
        }
        break;
      case TaskType::kContactForce:
      case TaskType::kContactVelocity:
      case TaskType::kAngularMomentum:  // its target (a momentum) is not a pose to hold
        break;
    }
  }
}

void Controller::build_tasks(const State& s, const Targets& targets) noexcept {
  const dynamics::Model& M = *model_;
  dynamics::Data& d = *data_;
  const double dt = settings_.dt;
  const int off_v = M.joint_v_offset();
  const int off_q = M.joint_q_offset();
  Sc_.topRows(m_task_).setZero();
  for (std::size_t ti = 0; ti < tasks_.size(); ++ti) {
    const TaskSpec& T = tasks_[ti];
    const TaskTarget& x = targets[ti];
    const int r0 = task_row_[ti];
    auto J = Jt_.middleRows(r0, T.dim);
    auto r = rt_.segment(r0, T.dim);
    Eigen::Matrix<double, 6, 1> e = Eigen::Matrix<double, 6, 1>::Zero();
    Eigen::Matrix<double, 6, 1> Jv = Eigen::Matrix<double, 6, 1>::Zero();
    Eigen::Matrix<double, 6, 1> drift = Eigen::Matrix<double, 6, 1>::Zero();
    Eigen::Matrix<double, 6, 1> vdes = x.velocity, aff = x.acceleration;
    switch (T.type) {
      case TaskType::kFramePosition:
      case TaskType::kFrameOrientation:
      case TaskType::kFramePose:
      case TaskType::kBasePose: {
        dynamics::frame_jacobian(M, d, T.frame, frameJ_);
        const dynamics::SE3& X = d.oMf[static_cast<std::size_t>(T.frame)];
        e.head<3>() = x.position - X.p;
        e.tail<3>() = rotation_error(x.rotation, X.R);
        Jv.noalias() = frameJ_ * s.v;
        drift = dynamics::frame_classical_acceleration(M, d, T.frame);
        if (T.type == TaskType::kFramePosition) {
          J = frameJ_.topRows<3>();
        } else if (T.type == TaskType::kFrameOrientation) {
          J = frameJ_.bottomRows<3>();
          // Angular quantities into the first three slots.
          e.head<3>() = e.tail<3>();
          Jv.head<3>() = Jv.tail<3>();
          drift.head<3>() = drift.tail<3>();
          vdes.head<3>() = vdes.tail<3>();
          aff.head<3>() = aff.tail<3>();
        } else {
          J = frameJ_;
        }
        break;
      }
      case TaskType::kCom: {
        J = d.Jcom;
        e.head<3>() = x.position - d.com;
        Jv.head<3>().noalias() = d.Jcom * s.v;
        // CoM drift: mass-weighted classical accelerations (a = 0) of the body centres of mass.
        Eigen::Vector3d acc = Eigen::Vector3d::Zero();
        double mass = 0.0;
        for (int b = 1; b < M.nbodies(); ++b) {
          const dynamics::Inertia& I = M.bodies[static_cast<std::size_t>(b)].inertia;
          if (I.mass <= 0.0) continue;
          const Eigen::Vector3d c = d.oMb[static_cast<std::size_t>(b)].act(I.com);
          acc += I.mass * dynamics::point_classical_acceleration(M, d, b, c).head<3>();
          mass += I.mass;
        }
        if (mass > 0.0) drift.head<3>() = acc / mass;
        break;
      }
      case TaskType::kPosture: {
        J.setZero();
        for (int j = 0; j < na_; ++j) J(j, off_v + j) = 1.0;
        break;
      }
      case TaskType::kAngularMomentum: {
        J = d.Ag;
        Jv.head<3>().noalias() = d.Ag * s.v;
        drift.head<3>() = dynamics::centroidal_angular_momentum_drift(M, d);
        vdes.head<3>() = vdes.tail<3>();  // the target momentum and its rate sit in the angular slots
        aff.head<3>() = aff.tail<3>();
        break;
      }
      case TaskType::kContactForce:
      case TaskType::kContactVelocity:
        break;
    }
    if (T.type == TaskType::kContactVelocity) {
      // Rows of this tick's contact slots on the task's links, in each contact's basis (the
      // contact Jacobian's rows t1, t2, n); unused slots are zero rows.
      J.setZero();
      r.setZero();
      const auto& Jc = contacts_.jacobian();
      for (int i = 0; i < contacts_.size() && 3 * i + 2 < T.dim; ++i) {
        const int f = contacts_[i].frame;
        if (std::find(T.contact_frames.begin(), T.contact_frames.end(), f) == T.contact_frames.end())
          continue;
        for (int k = 0; k < 3; ++k) {
          const double w = std::sqrt(T.weight[3 * i + k] * x.weight_scale);
          J.row(3 * i + k) = w * Jc.row(3 * i + k);
        }
        // Down at kp * gap while above the surface (the gap the contact row uses this tick).
        r[3 * i + 2] =
            -std::sqrt(T.weight[3 * i + 2] * x.weight_scale) * T.kp[3 * i + 2] * std::max(gap_[i], 0.0);
      }
      continue;
    }
    if (T.type == TaskType::kPosture) {
      for (int j = 0; j < na_; ++j) {
        const double ej = x.joints_q[j] - s.q[off_q + j];
        const double vj = s.v[off_v + j];
        const double ades = x.joints_a[j] + T.kp[j] * ej + T.kd[j] * (x.joints_v[j] - vj);
        const double w = std::sqrt(T.weight[j] * x.weight_scale);
        J.row(j) *= w;
        r[j] = w * (vj + dt * ades);
      }
      continue;
    }
    if (T.type == TaskType::kContactForce) {
      J.setZero();
      for (int k = 0; k < T.dim; ++k) {
        const double w = std::sqrt(T.weight[k] * x.weight_scale);
        // Normal tasks read force.z(); full tasks the world force vector.
        r[k] = w * dt * (T.full_force ? x.force[k] : x.force.z());
      }
      for (int i = 0; i < contacts_.size(); ++i) {
        const int f = contacts_[i].frame;
        if (std::find(T.contact_frames.begin(), T.contact_frames.end(), f) == T.contact_frames.end())
          continue;
        if (T.full_force) {
          for (int k = 0; k < 3; ++k)
            Sc_.block<1, 3>(r0 + k, 3 * i) =
                std::sqrt(T.weight[k] * x.weight_scale) * contacts_[i].basis.row(k);
        } else {
          Sc_(r0, 3 * i + 2) = std::sqrt(T.weight[0] * x.weight_scale);
        }
      }
      continue;
    }
    hold_ok_[ti] = rest_hold(T, holding_[ti] != 0, e, Jv, vdes, aff) ? 1 : 0;
    for (int k = 0; k < T.dim; ++k) {
      const double ades = aff[k] + T.kp[k] * e[k] + T.kd[k] * (vdes[k] - Jv[k]);
      const double w = std::sqrt(T.weight[k] * x.weight_scale);
      J.row(k) *= w;
      r[k] = w * (Jv[k] + dt * (ades - drift[k]));
    }
  }
  // The holds on one frame (or on the CoM) act together: a frame holds only while every held task
  // on it meets its conditions. Alone, the sanding pad's orientation hold also held through the
  // slides (its target is at rest all along), where it trusted a velocity estimate good only to a
  // wrist reading's step (0.03 rad/s): the pad turned up to the release band uncorrected.
  for (std::size_t ti = 0; ti < tasks_.size(); ++ti) {
    const TaskSpec& T = tasks_[ti];
    if (!(T.hold_error > 0.0)) continue;
    bool all = hold_ok_[ti] != 0;
    for (std::size_t tj = 0; tj < tasks_.size() && all; ++tj)
      if (tasks_[tj].hold_error > 0.0 && tasks_[tj].frame == T.frame) all = hold_ok_[tj] != 0;
    holding_[ti] = all ? 1 : 0;
    if (all) rt_.segment(task_row_[ti], T.dim).setZero();
  }
}

void Controller::build_contact_reference() noexcept {
  // The equilibrium reference of lambda_c follows the contact slots of this tick.
  const int nact = contacts_.size();
  if (settings_.regularize_to_equilibrium) {
    // Minimum-norm solution of the six floating-base rows J_c,6ᵀ λ = g_6 dt (data.g is computed in
    // the kinematics stage): λ = J_c,6 (J_c,6ᵀ J_c,6 + εI)⁻¹ g_6 dt; ε keeps one or two contacts
    // (rank < 6) solvable, as a least-squares fit.
    Eigen::VectorXd& ref = solver_.problem.lambda_c_ref;
    ref.setZero();
    if (nact > 0) {
      const auto J6 = contacts_.jacobian().topRows(3 * nact).leftCols<6>();
      Eigen::Matrix<double, 6, 6> G;
      G.noalias() = J6.transpose() * J6;
      G.diagonal().array() += 1e-9 * (1.0 + G.diagonal().maxCoeff());
      const Eigen::Matrix<double, 6, 1> y = G.ldlt().solve(data_->g.head<6>() * settings_.dt);
      ref.head(3 * nact).noalias() = J6 * y;
    }
  }
}

int Controller::prev_slot(contact::ContactId id) const noexcept {
  for (int k = prev_count_ - 1; k >= 0; --k)
    if (prev_ids_[static_cast<std::size_t>(k)] == id) return k;
  return -1;
}

void Controller::remap_warm_start() noexcept {
  // The solver's warm start is stored by slot; contacts are matched to last tick's by id so a
  // foot that keeps touching keeps its impulse even when another contact appears before it.
  qpcc::Workspace& w = solver_.work;
  const int n = contacts_.size();
  bool same = n == prev_count_;
  for (int i = 0; same && i < n; ++i) same = contacts_[i].id == prev_ids_[static_cast<std::size_t>(i)];
  if (w.warm_valid && !same) {
    // A solve stopped by its time limit is not gone on with across a change of contacts: its
    // kept outer-loop state (multipliers, where the inner loop was) is by slot.
    w.resume = false;
    w.pfa_count = 0;  // nor is the free-angle polish's warm start (its rows are by slot too)
    ws_xhat_ = w.xhat;
    ws_y_ = w.y;
    ws_shat_ = w.shat;
    ws_ys_ = w.ys;
    for (int i = 0; i < nc_; ++i) {
      const int src = i < n ? prev_slot(contacts_[i].id) : -1;
      if (src >= 0) {
        w.xhat.segment<3>(na_ + 3 * i) = ws_xhat_.segment<3>(na_ + 3 * src);
        w.y.segment<3>(na_ + 3 * i) = ws_y_.segment<3>(na_ + 3 * src);
        w.shat.segment<3>(3 * i) = ws_shat_.segment<3>(3 * src);
        w.ys.segment<3>(3 * i) = ws_ys_.segment<3>(3 * src);
      } else {
        w.xhat.segment<3>(na_ + 3 * i).setZero();
        w.y.segment<3>(na_ + 3 * i).setZero();
        w.shat.segment<3>(3 * i).setZero();
        w.ys.segment<3>(3 * i).setZero();
      }
    }
  }
  for (int i = 0; i < n; ++i) prev_ids_[static_cast<std::size_t>(i)] = contacts_[i].id;
  prev_count_ = n;
}

bool Controller::limit_rows(const State& s) noexcept {
  // Predicted v+ of the first solve, then rows for joints outside their velocity window.
  const qpcc::Results& res = solver_.results;
  const int n3 = 3 * nc_;
  tmp_nv_.noalias() = Z_.middleCols(m_, na_) * res.lambda_a;
  tmp_nv_.noalias() += Z_.rightCols(n3) * res.lambda_c;
  llt_.matrixU().solveInPlace(tmp_nv_);
  tmp_nv_ += vfr_;
  const int off_v = model_->joint_v_offset();
  const double w = std::sqrt(settings_.joint_limit_weight);
  qpcc::Problem& P = solver_.problem;
  bool any = false;
  int limited = 0;
  for (int j = 0; j < na_; ++j) {
    const double vj = tmp_nv_[off_v + j];
    const double tol = 1e-9 * (1.0 + std::abs(vj));
    if (vj <= limit_hi_[j] + tol && vj >= limit_lo_[j] - tol) continue;
    any = true;
    ++limited;
    const int row = m_task_ + j;
    // Z column for this row: L^-1 (w e_j).
    auto z = Z_.col(row);
    z.setZero();
    z[off_v + j] = w;
    llt_.matrixL().solveInPlace(z);
    P.A.row(row).noalias() = z.transpose() * Z_.middleCols(m_, na_);
    P.B.row(row).noalias() = z.transpose() * Z_.rightCols(n3);
    P.b[row] = w * vfr_[off_v + j] - w * std::clamp(vj, limit_lo_[j], limit_hi_[j]);
  }
  (void)s;
  limited_ = limited;
  return any;
}

StepStatus Controller::step(const State& measured, const Targets& targets, Command& out) noexcept {
  const auto t_start = Clock::now();
  const dynamics::Model& M = *model_;
  dynamics::Data& d = *data_;
  Diagnostics& diag = out.diagnostics;
  diag = Diagnostics{};
  const double dt = settings_.dt;
  const int n3 = 3 * nc_;
  const State* sp = &measured;
  auto fail = [&](StepStatus st) noexcept {
    have_est_ = false;  // the torques were not applied as predicted
    have_gap_pred_ = false;
    out.tau.setZero();
    if (sp->v.size() == nv_ && out.v_next.size() == nv_)
      out.v_next = sp->v;
    else
      out.v_next.setZero();
    out.num_contacts = 0;
    out.lambda_c.setZero();
    diag.status = st;
    diag.t_total_us = us_since(t_start);
    return st;
  };
  if (measured.q.size() != M.nq || measured.v.size() != nv_ || !measured.q.allFinite() ||
      !measured.v.allFinite() || targets.size() != tasks_.size() || out.tau.size() != na_ ||
      out.lambda_c.size() != n3) {
    have_est_ = false;
    out.tau.setZero();
    diag.status = StepStatus::kInvalidInput;
    return StepStatus::kInvalidInput;
  }
  for (const TaskTarget& t : targets)
    if (!target_finite(t, na_)) return fail(StepStatus::kInvalidInput);
  if (settings_.measured_state.estimating()) {
    sp = &estimate(measured);
  } else {
    est_.q = measured.q;
    est_.v = measured.v;
  }
  const State& s = *sp;
  q_ = s.q;
  dynamics::normalize_configuration(M, q_);

  // ---- kinematics ----
  auto t0 = Clock::now();
  dynamics::crba(M, d, q_);
  dynamics::nonlinear_effects(M, d, q_, s.v);
  b_ = d.nle;
  if (settings_.regularize_to_gravity || settings_.regularize_to_equilibrium)
    dynamics::generalized_gravity(M, d, q_);
  if (settings_.regularize_to_gravity) {
    solver_.problem.lambda_a_ref = d.g.tail(na_) * dt;
  }
  dynamics::com_jacobian(M, d, q_);  // runs compute_joint_jacobians(q)
  if (has_momentum_task_) dynamics::centroidal_angular_momentum_matrix(M, d);  // on com_jacobian's kinematics
  // Last: leaves data.v and data.a (with a = 0) for the drift terms J̇v.
  tmp_nv_.setZero();
  dynamics::forward_kinematics(M, d, q_, s.v, tmp_nv_);
  dynamics::update_frame_placements(M, d);
  diag.t_kinematics_us = us_since(t0);

  // ---- collision ----
  t0 = Clock::now();
  diag.contact_status = contact::detect_contacts(*contact_model_, d.oMf, contacts_);
  if (diag.contact_status == contact::ContactStatus::kInvalidInput) return fail(StepStatus::kInvalidInput);
  contact::compute_contact_jacobians(M, d, contacts_);
  const int nact = contacts_.size();
  diag.contacts = nact;
  diag.contacts_dropped = contacts_.dropped;
  estimate_gaps();
  diag.t_collision_us = us_since(t0);

  // ---- assembly ----
  t0 = Clock::now();
  llt_.compute(d.M);
  if (llt_.info() != Eigen::Success) return fail(StepStatus::kNumericalFailure);
  build_tasks(s, targets);
  build_contact_reference();
  if (m_limit_ > 0) {
    Jt_.bottomRows(m_limit_).setZero();
    rt_.tail(m_limit_).setZero();
    Sc_.bottomRows(m_limit_).setZero();
    const int off_v = M.joint_v_offset(), off_q = M.joint_q_offset();
    const double brake = settings_.joint_limit_braking;
    for (int j = 0; j < na_; ++j) {
      const double vmax = M.velocity_limit[off_v + j];
      const double qn = q_[off_q + j];
      const double to_hi = M.upper_position_limit[off_q + j] - qn;
      const double to_lo = qn - M.lower_position_limit[off_q + j];
      double hi = std::min(vmax, to_hi / dt);
      double lo = std::max(-vmax, -to_lo / dt);
      if (brake > 0.0) {  // the speed from which the joint stops at the limit
        hi = std::min(hi, std::sqrt(2.0 * brake * std::max(0.0, to_hi)));
        lo = std::max(lo, -std::sqrt(2.0 * brake * std::max(0.0, to_lo)));
      }
      hi = std::max(hi, -vmax);
      lo = std::min(lo, vmax);
      if (lo > hi) lo = hi = 0.5 * (lo + hi);
      limit_lo_[j] = lo;
      limit_hi_[j] = hi;
    }
  }
  Z_.leftCols(m_) = Jt_.transpose();
  Z_.middleCols(m_, na_).setZero();
  Z_.block(M.joint_v_offset(), m_, na_, na_).setIdentity();
  Z_.rightCols(n3).leftCols(3 * nact) = contacts_.jacobian().topRows(3 * nact).transpose();
  Z_.rightCols(n3).rightCols(n3 - 3 * nact).setZero();
  llt_.matrixL().solveInPlace(Z_);
  vfr_ = b_;
  llt_.solveInPlace(vfr_);
  vfr_ = s.v - dt * vfr_;
  qpcc::Problem& P = solver_.problem;
  const auto Zt = Z_.leftCols(m_);
  const auto Za = Z_.middleCols(m_, na_);
  const auto Zc = Z_.rightCols(n3);
  P.A.noalias() = Zt.transpose() * Za;
  P.B.noalias() = Zt.transpose() * Zc;
  P.B += Sc_;
  P.b.noalias() = Jt_ * vfr_;
  P.b -= rt_;
  P.C.noalias() = Zc.transpose() * Za;
  P.D.noalias() = Zc.transpose() * Zc;
  P.g.head(3 * nact).noalias() = contacts_.jacobian().topRows(3 * nact) * vfr_;
  for (int i = 0; i < nc_; ++i) {
    if (i < nact) {
      P.g[3 * i + 2] += settings_.gap_stabilization * gap_[i] / dt;
      P.mu[i] = contacts_[i].mu;
    } else {
      // Empty slot: no coupling and a separating velocity, so its only solution is lambda = 0.
      P.g.segment<3>(3 * i) = Eigen::Vector3d(0.0, 0.0, 1.0);
      P.mu[i] = 0.0;
    }
  }
  remap_warm_start();
  diag.t_assembly_us = us_since(t0);

  // ---- solve ----
  t0 = Clock::now();
  qpcc::Status st = solver_.solve();
  diag.solves = 1;
  diag.iterations = solver_.results.iterations_inner;
  diag.outer_iterations = solver_.results.iterations_outer;
  if (m_limit_ > 0 &&
      (st == qpcc::Status::Solved || st == qpcc::Status::MaxIterations || st == qpcc::Status::TimeLimit)) {
    if (limit_rows(s)) {
      // The time limit is the tick's: the second solve gets what the first left, and at least a
      // tenth of it (the joint-limit rows must be solved for, even after a first solve that
      // spent it all; it goes on from that one's iterate).
      const double budget = solver_.settings.time_limit_us;
      if (budget > 0)
        solver_.settings.time_limit_us = std::max(budget - solver_.results.solve_time_us, 0.1 * budget);
      st = solver_.solve();
      solver_.settings.time_limit_us = budget;
      diag.solves = 2;
      diag.iterations += solver_.results.iterations_inner;
      diag.outer_iterations += solver_.results.iterations_outer;
    }
    diag.limited_joints = limited_;
  }
  diag.t_solve_us = us_since(t0);
  const qpcc::Results& res = solver_.results;
  diag.solver_status = st;
  diag.polished = res.polished;
  diag.primal_residual = res.primal_residual;
  diag.dual_residual = res.dual_residual;
  diag.complementarity = res.complementarity;
  if (st == qpcc::Status::NumericalFailure || st == qpcc::Status::InvalidInput ||
      st == qpcc::Status::NotRun || !res.lambda_a.allFinite() || !res.lambda_c.allFinite())
    return fail(StepStatus::kNumericalFailure);

  // ---- output ----
  out.tau = res.lambda_a / dt;
  tmp_nv_.noalias() = Za * res.lambda_a;
  tmp_nv_.noalias() += Zc * res.lambda_c;
  llt_.matrixU().solveInPlace(tmp_nv_);
  out.v_next = vfr_ + tmp_nv_;
  est_dv_ = out.v_next - s.v;  // the prior of the next tick's estimate
  out.num_contacts = nact;
  out.lambda_c = res.lambda_c;
  for (int i = 0; i < nc_; ++i) {
    out.contact_ids[static_cast<std::size_t>(i)] = i < nact ? contacts_[i].id : contact::ContactId{};
    out.contact_frames[static_cast<std::size_t>(i)] = i < nact ? contacts_[i].frame : -1;
    out.modes[static_cast<std::size_t>(i)] = res.modes[static_cast<std::size_t>(i)];
    // By slot, as prev_ids_ (set for this tick's contacts in remap_warm_start).
    const auto si = static_cast<std::size_t>(i);
    loaded_[si] = i < nact && res.modes[si] != qpcc::Mode::Break && res.lambda_c[3 * i + 2] > 0.0;
    stuck_[si] = loaded_[si] && res.modes[si] == qpcc::Mode::Stick;
    if (i < nact) gap_pred_[i] = gap_[i] + dt * contacts_.jacobian().row(3 * i + 2).dot(out.v_next);
  }
  have_gap_pred_ = settings_.gap_observer;
  diag.status = st == qpcc::Status::Solved ? StepStatus::kOk : StepStatus::kNotConverged;
  diag.t_total_us = us_since(t_start);
  return diag.status;
}

}  // namespace ciid::control
