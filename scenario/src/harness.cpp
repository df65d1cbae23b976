// The in-process lockstep loop: the controller ticks at the simulator's state, its torques drive
// one simulator step, and everything both sides saw is recorded in the trace.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "ciid/common/config_error.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/scenario/scenario.hpp"

namespace ciid::scenario {

namespace {

// Quintic s(u) = 10u³ − 15u⁴ + 6u⁵ (rest to rest) and its derivatives in u; or linear.
void profile(Profile p, double u, double& s, double& ds, double& dds) {
  if (u >= 1.0) {
    s = 1.0;
    ds = dds = 0.0;
    return;
  }
  u = std::max(u, 0.0);
  if (p == Profile::kLinear) {
    s = u;
    ds = 1.0;
    dds = 0.0;
    return;
  }
  s = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u);
  ds = 30.0 * u * u * (1.0 - u) * (1.0 - u);
  dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u);
}

int mode_code(qpcc::Mode m) {
  switch (m) {
    case qpcc::Mode::Break:
      return 1;
    case qpcc::Mode::Stick:
      return 2;
    case qpcc::Mode::Slide:
      return 3;
  }
  return 0;
}

bool has_position(control::TaskType t) {
  return t == control::TaskType::kFramePosition || t == control::TaskType::kFramePose ||
         t == control::TaskType::kBasePose || t == control::TaskType::kCom;
}
bool has_rotation(control::TaskType t) {
  return t == control::TaskType::kFrameOrientation || t == control::TaskType::kFramePose ||
         t == control::TaskType::kBasePose;
}

double longest_ramp(const Phase& p) noexcept {
  double r = 0.0;
  for (const TaskChange& ch : p.changes) r = std::max(r, ch.ramp);
  return r;
}

}  // namespace

struct Harness::Cols {
  int t, phase, status, solver_status, iterations, outer, solves, primal, dual, compl_, solve_us, step_us;
  int ctrl_contacts, n_stick, n_slide, n_break, ctrl_fn, ctrl_fz, ctrl_ft;
  int sim_contacts, sim_loaded, sim_touching, sim_fn, sim_fz, sim_ft, sim_status, sim_iter, sim_res, sim_pen;
  std::vector<int> mode, cframe;
  struct TaskCols {
    int x = -1, y = -1, z = -1, vx = -1, vy = -1, vz = -1, f = -1, w = -1, ori = -1;
  };
  std::vector<TaskCols> task;
  int fx = -1, fy = -1, fz = -1, fvx = -1, fvy = -1, fvz = -1;
  int bx = -1, by = -1, bz = -1, bqx = -1, bqy = -1, bqz = -1, bqw = -1, bvz = -1;
  std::vector<int> q, v, tau;
  int frame = -1, limit = -1, com_z = -1, com_vz = -1;
};

Harness::Harness(const Scenario& sc, Link* link) : sc_(sc), link_(link) {
  ctrl_.reset(new control::Controller(control::Controller::from_yaml(sc.controller_file.string())));
  scene_ = sim::load_scene(sc.scene_file);
  sim_ = sim::make_simulator(scene_);
  const dynamics::Model& cm = ctrl_->model();
  const dynamics::Model& sm = sim_->model();
  na_ = ctrl_->na();
  if (cm.nq != sm.nq || cm.nv != sm.nv || cm.joint_names != sm.joint_names)
    throw ConfigError(sc.file.string(), "scene.robot", "the scene's robot differs from the controller's");
  if (std::abs(ctrl_->settings().dt - sim_->settings().dt) > 1e-12)
    throw ConfigError(sc.file.string(), "scene.sim.dt", "lockstep needs the controller's dt");
  script_ = std::make_unique<TargetScript>(sc, *ctrl_);
  state_ = ctrl_->make_state();
  initial_ = ctrl_->make_state();
  cmd_ = ctrl_->make_command();
  applied_ = Eigen::VectorXd::Zero(na_);
  if (link_ != nullptr) link_->attach(*sim_, *ctrl_);
  setup_trace();
}

Harness::~Harness() = default;

void Harness::setup_trace() {
  c_ = std::make_unique<Cols>();
  Cols& c = *c_;
  Trace& T = trace_;
  c.t = T.add_column("t");
  c.phase = T.add_column("phase");
  c.status = T.add_column("ctrl_status");
  c.solver_status = T.add_column("solver_status");
  c.iterations = T.add_column("iterations");
  c.outer = T.add_column("outer_iterations");
  c.solves = T.add_column("solves");
  c.primal = T.add_column("primal_residual");
  c.dual = T.add_column("dual_residual");
  c.compl_ = T.add_column("complementarity");
  c.solve_us = T.add_column("solve_us");
  c.step_us = T.add_column("step_us");
  c.ctrl_contacts = T.add_column("ctrl_contacts");
  c.n_stick = T.add_column("n_stick");
  c.n_slide = T.add_column("n_slide");
  c.n_break = T.add_column("n_break");
  c.ctrl_fn = T.add_column("ctrl_fn");
  c.ctrl_fz = T.add_column("ctrl_fz");
  c.ctrl_ft = T.add_column("ctrl_ft");
  c.sim_contacts = T.add_column("sim_contacts");
  c.sim_loaded = T.add_column("sim_loaded");
  c.sim_touching = T.add_column("sim_touching");
  c.sim_fn = T.add_column("sim_fn");
  c.sim_fz = T.add_column("sim_fz");
  c.sim_ft = T.add_column("sim_ft");
  c.sim_status = T.add_column("sim_status");
  c.sim_iter = T.add_column("sim_iterations");
  c.sim_res = T.add_column("sim_residual");
  c.sim_pen = T.add_column("sim_penetration");
  const int nc = static_cast<int>(cmd_.modes.size());
  for (int k = 0; k < nc; ++k) c.mode.push_back(T.add_column("mode" + std::to_string(k)));
  for (int k = 0; k < nc; ++k) c.cframe.push_back(T.add_column("cframe" + std::to_string(k)));
  for (const control::TaskSpec& s : ctrl_->tasks()) {
    Cols::TaskCols tc;
    const std::string p = "tgt_" + s.name + "_";
    if (has_position(s.type)) {
      tc.x = T.add_column(p + "x");
      tc.y = T.add_column(p + "y");
      tc.z = T.add_column(p + "z");
      tc.vx = T.add_column(p + "vx");
      tc.vy = T.add_column(p + "vy");
      tc.vz = T.add_column(p + "vz");
    }
    if (s.type == control::TaskType::kContactForce) tc.f = T.add_column(p + "f");
    if (has_rotation(s.type)) tc.ori = T.add_column("ori_err_" + s.name);
    tc.w = T.add_column(p + "w");
    c.task.push_back(tc);
  }
  const dynamics::Model& m = ctrl_->model();
  if (!sc_.track_frame.empty()) {
    c.frame = dynamics::find_frame(m, sc_.track_frame);
    if (c.frame < 0) throw ConfigError(sc_.file.string(), "track_frame", "no frame " + sc_.track_frame);
    c.fx = T.add_column("frame_x");
    c.fy = T.add_column("frame_y");
    c.fz = T.add_column("frame_z");
    c.fvx = T.add_column("frame_vx");
    c.fvy = T.add_column("frame_vy");
    c.fvz = T.add_column("frame_vz");
  }
  if (m.floating_base) {
    c.bx = T.add_column("base_x");
    c.by = T.add_column("base_y");
    c.bz = T.add_column("base_z");
    c.bqx = T.add_column("base_qx");
    c.bqy = T.add_column("base_qy");
    c.bqz = T.add_column("base_qz");
    c.bqw = T.add_column("base_qw");
    c.bvz = T.add_column("base_vz");
  }
  c.com_z = T.add_column("com_z");
  c.com_vz = T.add_column("com_vz");
  c.limit = T.add_column("limit_violation");
  for (const std::string& j : m.joint_names) c.q.push_back(T.add_column("q_" + j));
  for (const std::string& j : m.joint_names) c.v.push_back(T.add_column("v_" + j));
  for (const std::string& j : m.joint_names) c.tau.push_back(T.add_column("tau_" + j));
}

void TargetScript::start_phase(int p, long tick, double t) {
  // The ending phase's changes at its end: a ramp as long as the phase reaches its value (the last
  // update saw it one tick short, and a velocity ramped to rest would stay a hair above zero). A
  // phase its event ends ends on every ramp's final value, so the next phases' moves (relative to
  // it) do not depend on when the event came: the jump's push ends at lift-off, its target at the
  // top.
  if (phase_ >= 0) {
    const Phase& ending = sc_.phases[static_cast<std::size_t>(phase_)];
    const double el = t - phase_t0_;
    apply_changes(ending, ending.until == Until::kDuration ? el : std::max(el, longest_ramp(ending)), false);
  }
  phase_ = p;
  phase_tick_ = tick;
  phase_t0_ = t;
  contact_streak_ = 0;
  // Position ramps of the previous phase end here: no stale feed-forward.
  const Phase& ph = sc_.phases[static_cast<std::size_t>(p)];
  for (std::size_t i = 0; i < targets_.size(); ++i) {
    // A task keeps integrating its velocity target unless this phase gives it a position.
    bool integrating = targets_[i].velocity.head<3>().squaredNorm() > 0.0 && vel_mode_[i];
    for (const TaskChange& ch : ph.changes)
      if (ch.task_index == static_cast<int>(i) && (ch.position || ch.move)) integrating = false;
    if (!integrating) {
      targets_[i].velocity.setZero();
      targets_[i].acceleration.setZero();
      vel_mode_[i] = false;
    }
    for (const TaskChange& ch : ph.changes)
      if (ch.task_index == static_cast<int>(i) && ch.velocity) vel_mode_[i] = true;
  }
  phase_start_ = targets_;
}

TargetScript::TargetScript(const Scenario& sc, control::Controller& controller)
    : sc_(sc), ctrl_(controller), targets_(controller.make_targets()), phase_start_(targets_) {}

bool TargetScript::needs_observations() const noexcept {
  return phase_ >= 0 && phase_ + 1 < static_cast<int>(sc_.phases.size()) &&
         sc_.phases[static_cast<std::size_t>(phase_)].until != Until::kDuration;
}

void TargetScript::observe(long tick, bool ok, double normal_force) noexcept {
  if (phase_ < 0 || tick < phase_tick_) return;  // phase_ >= 0: the script has phases
  contact_streak_ =
      sc_.phases[static_cast<std::size_t>(phase_)].event_tick(ok, normal_force) ? contact_streak_ + 1 : 0;
}

void TargetScript::update(long tick, double t, const control::State& state) {
  if (phase_ < 0) {
    ctrl_.hold(state, targets_);
    // The config's own force targets and weights stand until the script changes them.
    const control::Controller::Targets cfg = ctrl_.make_targets();
    for (std::size_t i = 0; i < targets_.size(); ++i) {
      targets_[i].force = cfg[i].force;
      targets_[i].weight_scale = cfg[i].weight_scale;
    }
    vel_mode_.assign(targets_.size(), false);
    if (sc_.phases.empty()) {
      phase_start_ = targets_;
      return;
    }
    start_phase(0, tick, t);
  }
  if (sc_.phases.empty()) return;
  // Phase transitions (the last phase lasts until the end of the run).
  for (;;) {
    const Phase& p = sc_.phases[static_cast<std::size_t>(phase_)];
    const double el = t - phase_t0_;
    bool done = false;
    if (p.until != Until::kDuration)
      done = (el >= p.duration - 1e-9 && contact_streak_ >= p.contact_ticks) ||
             (p.timeout > 0.0 && el >= p.timeout - 1e-9);
    else
      done = el >= p.duration - 1e-9;
    if (!done || phase_ + 1 >= static_cast<int>(sc_.phases.size())) break;
    start_phase(phase_ + 1, tick, t);
  }
  apply_changes(sc_.phases[static_cast<std::size_t>(phase_)], t - phase_t0_, true);
}

void TargetScript::apply_changes(const Phase& p, double el, bool integrate) {
  const double dt = ctrl_.settings().dt;
  for (std::size_t i = 0; i < targets_.size(); ++i) {
    control::TaskTarget& x = targets_[i];
    const control::TaskTarget& x0 = phase_start_[i];
    bool vel_changed = false;
    for (const TaskChange& ch : p.changes) {
      if (ch.task_index != static_cast<int>(i)) continue;
      double s = 1, ds = 0, dds = 0;
      if (ch.ramp > 0.0) profile(ch.profile, el >= ch.ramp - 1e-9 ? 1.0 : el / ch.ramp, s, ds, dds);
      const double inv = ch.ramp > 0.0 ? 1.0 / ch.ramp : 0.0;
      if (ch.position || ch.move) {
        const Eigen::Vector3d to = ch.position ? *ch.position : Eigen::Vector3d(x0.position + *ch.move);
        const Eigen::Vector3d d = to - x0.position;
        x.position = x0.position + s * d;
        x.velocity.head<3>() = ds * inv * d;
        x.acceleration.head<3>() = dds * inv * inv * d;
      }
      if (ch.velocity) {
        vel_changed = true;
        const Eigen::Vector3d d = *ch.velocity - x0.velocity.head<3>();
        x.velocity.head<3>() = x0.velocity.head<3>() + s * d;
        x.acceleration.head<3>() = ds * inv * d;
      }
      if (ch.rotation) {
        const Eigen::AngleAxisd aa(Eigen::Matrix3d(*ch.rotation * x0.rotation.transpose()));
        x.rotation = Eigen::AngleAxisd(s * aa.angle(), aa.axis()).toRotationMatrix() * x0.rotation;
        x.velocity.tail<3>() = ds * inv * aa.angle() * aa.axis();
        x.acceleration.tail<3>() = dds * inv * inv * aa.angle() * aa.axis();
      }
      if (ch.force) x.force.z() = x0.force.z() + s * (*ch.force - x0.force.z());
      if (ch.weight) x.weight_scale = x0.weight_scale + s * (*ch.weight - x0.weight_scale);
    }
    // Velocity targets move the position target along (the path is the integral).
    if (integrate && (vel_mode_[i] || vel_changed)) x.position += dt * x.velocity.head<3>();
  }
}

void Harness::tick() {
  const double t = sim_->time();
  // The script's clock is the tick's, k·Δt, as `ciid scenario` streams it to the daemon (the
  // simulator's time is a running sum of its steps and differs in the last bits).
  const double t_script = static_cast<double>(tick_) * ctrl_->settings().dt;
  if (link_ != nullptr) {
    link_->measure(*sim_, state_);
  } else {
    state_.q = sim_->q();
    state_.v = sim_->v();
  }
  if (tick_ == 0) {
    // The script's first hold is on the simulator's initial state, as `ciid scenario` does over
    // DDS and CAN (the scene's), not on what a link measured of it.
    initial_.q = sim_->q();
    initial_.v = sim_->v();
  }
  script_->update(tick_, t_script, tick_ == 0 ? initial_ : state_);
  if (tick_ == 0 && link_ != nullptr && !link_->commands_first_tick()) {
    ++tick_;
    applied_.setZero();
    sim_->set_torque(applied_);
    sim_->step();
    return;
  }
  ctrl_->step(state_, script_->targets(), cmd_);
  const double dt = ctrl_->settings().dt;
  // Predicted normal force sum: what the script's contact event listens to.
  ctrl_fn_ = 0.0;
  for (int i = 0; i < cmd_.num_contacts; ++i) ctrl_fn_ += cmd_.lambda_c[3 * i + 2] / dt;
  script_->observe(tick_, cmd_.ok(), ctrl_fn_);
  ++tick_;
  if (!cmd_.ok())
    applied_.setZero();
  else if (link_ != nullptr)
    link_->actuate(*sim_, cmd_.tau, applied_);
  else
    applied_ = cmd_.tau;
  sim_->set_torque(applied_);
  sim_->step();
  record(t);
}

void Harness::record(double t) {
  Cols& c = *c_;
  Trace& T = trace_;
  const control::Diagnostics& d = cmd_.diagnostics;
  const double dt = ctrl_->settings().dt;
  T.set(c.t, t);
  T.set(c.phase, script_->phase());
  T.set(c.status, static_cast<double>(d.status));
  T.set(c.solver_status, static_cast<double>(d.solver_status));
  T.set(c.iterations, d.iterations);
  T.set(c.outer, d.outer_iterations);
  T.set(c.solves, d.solves);
  T.set(c.primal, d.primal_residual);
  T.set(c.dual, d.dual_residual);
  T.set(c.compl_, d.complementarity);
  T.set(c.solve_us, d.t_solve_us);
  T.set(c.step_us, d.t_total_us);
  int ns = 0, nsl = 0, nb = 0;
  Eigen::Vector3d fw = Eigen::Vector3d::Zero();
  double fn = 0.0;
  const contact::ContactSet& cs = ctrl_->contacts();
  for (std::size_t k = 0; k < c.mode.size(); ++k) {
    const int i = static_cast<int>(k);
    const bool used = cmd_.ok() && i < cmd_.num_contacts;
    const int code = used ? mode_code(cmd_.modes[k]) : 0;
    ns += code == 2;
    nsl += code == 3;
    nb += code == 1;
    T.set(c.mode[k], code);
    T.set(c.cframe[k], used ? cmd_.contact_frames[k] : -1);
    if (used) {
      const Eigen::Vector3d l = cmd_.lambda_c.segment<3>(3 * i) / dt;
      fn += l.z();
      fw += cs[i].basis * l;
    }
  }
  T.set(c.ctrl_contacts, cmd_.ok() ? cmd_.num_contacts : 0);
  T.set(c.n_stick, ns);
  T.set(c.n_slide, nsl);
  T.set(c.n_break, nb);
  T.set(c.ctrl_fn, fn);
  T.set(c.ctrl_fz, fw.z());
  T.set(c.ctrl_ft, fw.head<2>().norm());
  // The simulator's impulses are of its last sub-step (h = dt / substeps).
  const double h = sim_->settings().dt / sim_->settings().substeps;
  Eigen::Vector3d sw = Eigen::Vector3d::Zero();
  double sn = 0.0;
  int loaded = 0, touching = 0;
  for (int i = 0; i < sim_->num_contacts(); ++i) {
    const Eigen::Vector3d l = sim_->impulse(i) / h;
    sn += l.z();
    sw += sim_->contact(i).frame * l;
    loaded += l.z() >= 1.0;                    // N: a contact that carries load
    touching += sim_->contact(i).gap <= 1e-3;  // m: resting on the surface
  }
  T.set(c.sim_loaded, loaded);
  T.set(c.sim_touching, touching);
  const sim::StepInfo& si = sim_->last_step();
  T.set(c.sim_contacts, sim_->num_contacts());
  T.set(c.sim_fn, sn);
  T.set(c.sim_fz, sw.z());
  T.set(c.sim_ft, sw.head<2>().norm());
  T.set(c.sim_status, static_cast<double>(si.status));
  T.set(c.sim_iter, si.solver_iterations);
  T.set(c.sim_res, si.solver_residual);
  T.set(c.sim_pen, si.max_penetration);
  const dynamics::Model& m = ctrl_->model();
  const dynamics::Data& dd = ctrl_->data();  // kinematics at the state of this tick
  for (std::size_t i = 0; i < c.task.size(); ++i) {
    const Cols::TaskCols& tc = c.task[i];
    const control::TaskTarget& x = script_->targets()[i];
    const control::TaskSpec& s = ctrl_->tasks()[i];
    if (tc.x >= 0) {
      T.set(tc.x, x.position.x());
      T.set(tc.y, x.position.y());
      T.set(tc.z, x.position.z());
      T.set(tc.vx, x.velocity[0]);
      T.set(tc.vy, x.velocity[1]);
      T.set(tc.vz, x.velocity[2]);
    }
    if (tc.f >= 0) T.set(tc.f, x.force.z());
    if (tc.ori >= 0) {
      const Eigen::Matrix3d& R = dd.oMf[static_cast<std::size_t>(s.frame)].R;
      T.set(tc.ori, Eigen::AngleAxisd(Eigen::Matrix3d(x.rotation * R.transpose())).angle());
    }
    T.set(tc.w, x.weight_scale);
  }
  if (c.frame >= 0) {
    const dynamics::SE3& X = dd.oMf[static_cast<std::size_t>(c.frame)];
    const dynamics::Vector6d fv = dynamics::frame_velocity(m, dd, c.frame);
    T.set(c.fx, X.p.x());
    T.set(c.fy, X.p.y());
    T.set(c.fz, X.p.z());
    T.set(c.fvx, fv[0]);
    T.set(c.fvy, fv[1]);
    T.set(c.fvz, fv[2]);
  }
  const Eigen::VectorXd& q = state_.q;
  const Eigen::VectorXd& v = state_.v;
  if (m.floating_base) {
    T.set(c.bx, q[0]);
    T.set(c.by, q[1]);
    T.set(c.bz, q[2]);
    T.set(c.bqx, q[3]);
    T.set(c.bqy, q[4]);
    T.set(c.bqz, q[5]);
    T.set(c.bqw, q[6]);
    const Eigen::Quaterniond qb(q[6], q[3], q[4], q[5]);
    T.set(c.bvz, (qb.normalized().toRotationMatrix() * v.head<3>()).z());
  }
  T.set(c.com_z, dd.com.z());
  T.set(c.com_vz, (dd.Jcom * v).z());
  const int oq = m.joint_q_offset(), ov = m.joint_v_offset();
  double beyond = 0.0;  // how far the furthest joint is past a position limit [rad]
  for (int j = 0; j < na_; ++j)
    beyond = std::max(
        {beyond, q[oq + j] - m.upper_position_limit[oq + j], m.lower_position_limit[oq + j] - q[oq + j]});
  T.set(c.limit, beyond);
  for (int j = 0; j < na_; ++j) {
    T.set(c.q[static_cast<std::size_t>(j)], q[oq + j]);
    T.set(c.v[static_cast<std::size_t>(j)], v[ov + j]);
    T.set(c.tau[static_cast<std::size_t>(j)], cmd_.ok() ? cmd_.tau[j] : 0.0);
  }
  T.commit();
}

long Harness::run_realtime(std::optional<double> duration) {
  const double dur = duration.value_or(sc_.duration);
  const long steps = std::lround(dur / sim_->settings().dt);
  const long period_ns = std::lround(sim_->settings().dt * 1e9);
  trace_.reserve(trace_.rows() + static_cast<std::size_t>(steps));
  const auto t0 = std::chrono::steady_clock::now();
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  long late = 0;
  for (long k = 0; k < steps; ++k) {
    tick();
    next.tv_nsec += period_ns;
    while (next.tv_nsec >= 1'000'000'000L) {
      next.tv_nsec -= 1'000'000'000L;
      ++next.tv_sec;
    }
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (now.tv_sec > next.tv_sec || (now.tv_sec == next.tv_sec && now.tv_nsec > next.tv_nsec)) ++late;
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
  }
  wall_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return late;
}

void Harness::run(std::optional<double> duration) {
  const double dur = duration.value_or(sc_.duration);
  const long steps = std::lround(dur / sim_->settings().dt);
  trace_.reserve(trace_.rows() + static_cast<std::size_t>(steps));
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < steps; ++k) tick();
  wall_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace ciid::scenario
