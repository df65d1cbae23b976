#include "ciid/daemon/qpcc_controller.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <set>

#include "ciid/common/config_error.hpp"
#include "ciid/daemon/builtin.hpp"
#include "ciid/qpcc/settings_yaml.hpp"

namespace ciid::daemon {

namespace {
TaskKind kind_of(control::TaskType t) noexcept {
  switch (t) {
    case control::TaskType::kFramePosition:
      return TaskKind::kFramePosition;
    case control::TaskType::kFrameOrientation:
      return TaskKind::kFrameOrientation;
    case control::TaskType::kFramePose:
      return TaskKind::kFramePose;
    case control::TaskType::kBasePose:
      return TaskKind::kBasePose;
    case control::TaskType::kCom:
      return TaskKind::kCom;
    case control::TaskType::kPosture:
      return TaskKind::kPosture;
    case control::TaskType::kContactForce:
      return TaskKind::kContactForce;
    case control::TaskType::kContactVelocity:
      return TaskKind::kContactVelocity;
    case control::TaskType::kAngularMomentum:
      return TaskKind::kAngularMomentum;
  }
  return TaskKind::kNone;
}

ContactMode mode_of(qpcc::Mode m) noexcept {
  switch (m) {
    case qpcc::Mode::Stick:
      return ContactMode::kStick;
    case qpcc::Mode::Slide:
      return ContactMode::kSlide;
    case qpcc::Mode::Break:
      return ContactMode::kBreak;
  }
  return ContactMode::kNone;
}

bool finite3(const std::array<double, 3>& a) noexcept {
  return std::isfinite(a[0]) && std::isfinite(a[1]) && std::isfinite(a[2]);
}

// Writes position (3) then quaternion x y z w (4) from index `at` on.
void put_pose(std::array<double, kTaskValues>& dst, std::size_t at, const Eigen::Vector3d* p,
              const Eigen::Matrix3d* R) noexcept {
  std::size_t k = at;
  if (p != nullptr)
    for (int i = 0; i < 3; ++i) dst[k++] = (*p)[i];
  if (R != nullptr) {
    const Eigen::Quaterniond q(*R);
    dst[k++] = q.x();
    dst[k++] = q.y();
    dst[k++] = q.z();
    dst[k++] = q.w();
  }
}

std::vector<double> gain_list(const YAML::Node& c, const char* name, std::size_t n, const std::string& file) {
  const std::string key = std::string("controller.") + name;
  std::vector<double> v(n, 0.0);
  const YAML::Node g = c[name];
  try {
    if (!g.IsDefined() || g.IsNull()) return v;
    if (g.IsScalar()) {
      v.assign(n, g.as<double>());
    } else if (g.IsSequence() && g.size() == n) {
      for (std::size_t i = 0; i < n; ++i) v[i] = g[i].as<double>();
    } else {
      throw ConfigError(file, key, "expected a number or one number per motor (" + std::to_string(n) + ")");
    }
  } catch (const YAML::Exception&) {
    throw ConfigError(file, key, "expected a number or a list of numbers");
  }
  for (double x : v)
    if (!std::isfinite(x) || x < 0) throw ConfigError(file, key, "gains must be finite and >= 0");
  return v;
}
// controller.dump_problems: {dir, max_files, ring}. The folder is created (and probed with a
// file) here, at configure time and by --check: a dump that cannot be written must fail before
// the robot runs, not be found empty after the failure it was meant to record.
ProblemDumpSettings dump_settings(const YAML::Node& d, const std::string& file,
                                  const std::filesystem::path& base) {
  const std::string key = "controller.dump_problems";
  if (!d.IsMap()) throw ConfigError(file, key, "expected a mapping {dir: DIR, max_files: N, ring: N}");
  for (const auto& kv : d) {
    const auto k = kv.first.as<std::string>();
    if (k != "dir" && k != "max_files" && k != "ring")
      throw ConfigError(file, key + "." + k, "unknown key (allowed: dir, max_files, ring)");
  }
  ProblemDumpSettings s;
  const auto count = [&](const char* name, long long lo, long long hi) {
    const YAML::Node n = d[name];
    const std::string k = key + "." + name;
    long long v = 0;
    try {
      if (!n.IsScalar()) throw ConfigError(file, k, "expected an integer");
      v = n.as<long long>();
    } catch (const YAML::Exception&) {
      throw ConfigError(file, k, "expected an integer");
    }
    if (v < lo || v > hi)
      throw ConfigError(file, k, "expected " + std::to_string(lo) + " to " + std::to_string(hi));
    return v;
  };
  // max_files bounds the disk used (a Go2 problem is about 18 kB); ring bounds the memory.
  if (d["max_files"].IsDefined())
    s.max_files = static_cast<std::uint64_t>(count("max_files", 1, 100'000'000));
  if (d["ring"].IsDefined()) s.ring = static_cast<std::size_t>(count("ring", 1, 4096));
  const YAML::Node dir = d["dir"];
  if (!dir.IsDefined() || !dir.IsScalar() || dir.as<std::string>().empty())
    throw ConfigError(file, key + ".dir", "missing: the folder the problems are written to");
  std::filesystem::path p = dir.as<std::string>();
  if (p.is_relative()) p = base / p;
  s.dir = p.lexically_normal();
  const std::string dk = key + ".dir";
  std::error_code ec;
  if (std::filesystem::exists(s.dir, ec) && !std::filesystem::is_directory(s.dir, ec))
    throw ConfigError(file, dk, s.dir.string() + ": not a directory");
  std::filesystem::create_directories(s.dir, ec);
  if (ec) throw ConfigError(file, dk, "cannot create " + s.dir.string() + ": " + ec.message());
  // Permission bits do not tell (root, read-only mounts, ACLs): create a file to know.
  const std::filesystem::path probe = s.dir / (".ciidd-write-test-" + std::to_string(::getpid()));
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0) throw ConfigError(file, dk, s.dir.string() + " is not writable: " + std::strerror(errno));
  ::close(fd);
  ::unlink(probe.c_str());
  return s;
}
}  // namespace

std::unique_ptr<QpccController> QpccController::from_config(const DaemonConfig& cfg) {
  const std::string file = cfg.file.string();
  const YAML::Node& c = cfg.controller;
  for (const auto& kv : c) {
    const auto k = kv.first.as<std::string>();
    if (k != "type" && k != "file" && k != "kp" && k != "kd" && k != "solver" && k != "not_converged" &&
        k != "dump_problems")
      throw ConfigError(file, "controller." + k,
                        "unknown key for controller type qpcc (allowed: type, file, kp, kd, solver, "
                        "not_converged, dump_problems)");
  }
  bool hold_not_converged = false;
  if (const YAML::Node nc = c["not_converged"]; nc.IsDefined()) {
    const std::string v = nc.IsScalar() ? nc.as<std::string>() : "";
    if (v != "use" && v != "hold")
      throw ConfigError(file, "controller.not_converged", "expected use or hold");
    hold_not_converged = v == "hold";
  }
  std::optional<ProblemDumpSettings> dump;
  if (const YAML::Node d = c["dump_problems"]; d.IsDefined() && !d.IsNull())
    dump = dump_settings(d, file, cfg.file.parent_path());
  if (!c["file"].IsDefined() || !c["file"].IsScalar())
    throw ConfigError(file, "controller.file", "missing: the controller YAML (tasks, solver, model)");
  std::filesystem::path path = c["file"].as<std::string>();
  if (path.is_relative()) path = cfg.file.parent_path() / path;
  if (!std::filesystem::exists(path))
    throw ConfigError(file, "controller.file", "no such file: " + path.string());
  std::unique_ptr<control::Controller> ctrl(
      new control::Controller(control::Controller::from_yaml(path.string())));
  if (const YAML::Node sv = c["solver"]; sv.IsDefined() && !sv.IsNull()) {
    qpcc::Settings st = ctrl->settings().solver;  // the controller file's, then the overrides
    // controller.solver: any qpcc::Settings key over the controller file's (the keys of
    // `ciid solve --settings`), so `--set controller.solver.polish_try_stick=true` needs no file edit.
    qpcc::apply_settings_yaml(sv, st, file, "controller.solver");
    ctrl->set_solver_settings(st);
  }

  const dynamics::Model& m = ctrl->model();
  std::vector<int> map;
  std::set<int> seen;
  for (std::size_t i = 0; i < cfg.motors.size(); ++i) {
    int j = -1;
    for (std::size_t k = 0; k < m.joint_names.size(); ++k)
      if (m.joint_names[k] == cfg.motors[i].joint) j = static_cast<int>(k);
    if (j < 0 || j >= ctrl->na())
      throw ConfigError(file, "motors." + std::to_string(i) + ".joint",
                        "'" + cfg.motors[i].joint + "' is not an actuated joint of " + path.string());
    if (!seen.insert(j).second)
      throw ConfigError(file, "motors." + std::to_string(i) + ".joint", "joint driven by two motors");
    map.push_back(j);
  }
  if (static_cast<int>(map.size()) != ctrl->na())
    throw ConfigError(file, "motors",
                      "the controller model has " + std::to_string(ctrl->na()) +
                          " actuated joints, the config " + std::to_string(map.size()) + " motors");
  const std::size_t n = cfg.motors.size();
  auto kp = gain_list(c, "kp", n, file);
  auto kd = gain_list(c, "kd", n, file);
  std::unique_ptr<ProblemDump> dumper;
  if (dump) dumper = std::make_unique<ProblemDump>(std::move(*dump), ctrl->problem().dims());
  return std::make_unique<QpccController>(std::move(ctrl), std::move(map), std::move(kp), std::move(kd),
                                          hold_not_converged, std::move(dumper));
}

QpccController::QpccController(std::unique_ptr<control::Controller> controller,
                               std::vector<int> motor_to_joint, std::vector<double> kp,
                               std::vector<double> kd, bool hold_not_converged,
                               std::unique_ptr<ProblemDump> dump)
    : ctrl_(std::move(controller)),
      motor_to_joint_(std::move(motor_to_joint)),
      kp_(std::move(kp)),
      kd_(std::move(kd)),
      hold_not_converged_(hold_not_converged),
      targets_(ctrl_->make_targets()),
      state_(ctrl_->make_state()),
      cmd_(ctrl_->make_command()),
      target_values_(6 * targets_.size(), 0.0),
      pending_(targets_),
      scratch_(targets_),
      pending_set_(targets_.size(), 0),
      scratch_set_(targets_.size(), 0),
      dump_(std::move(dump)) {
  report_.n_tasks = static_cast<std::uint32_t>(std::min(targets_.size(), kMaxTasks));
  for (std::size_t t = 0; t < report_.n_tasks; ++t) report_.task_kind[t] = kind_of(ctrl_->tasks()[t].type);
}

bool QpccController::convert(const TaskTargetInput& in, std::size_t task,
                             control::TaskTarget& out) const noexcept {
  const control::TaskSpec& spec = ctrl_->tasks()[task];
  if (in.kind != kind_of(spec.type) || in.gains_override) return false;
  if (!finite3(in.position) || !finite3(in.linear_velocity) || !finite3(in.angular_velocity) ||
      !finite3(in.force) || !finite3(in.linear_acceleration) || !finite3(in.angular_acceleration) ||
      !std::isfinite(in.weight_scale) || in.weight_scale < 0.0)
    return false;
  const Eigen::Vector3d p(in.position[0], in.position[1], in.position[2]);
  const Eigen::Vector3d lin(in.linear_velocity[0], in.linear_velocity[1], in.linear_velocity[2]);
  const Eigen::Vector3d ang(in.angular_velocity[0], in.angular_velocity[1], in.angular_velocity[2]);
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  const bool rotational = in.kind == TaskKind::kFrameOrientation || in.kind == TaskKind::kFramePose ||
                          in.kind == TaskKind::kBasePose;
  if (rotational) {
    const Eigen::Quaterniond q(in.orientation[3], in.orientation[0], in.orientation[1], in.orientation[2]);
    const double norm = q.norm();
    if (!std::isfinite(norm) || std::abs(norm - 1.0) > 1e-3) return false;
    R = q.normalized().toRotationMatrix();
  }
  out.weight_scale = in.active ? in.weight_scale : 0.0;
  const Eigen::Vector3d lin_a(in.linear_acceleration[0], in.linear_acceleration[1],
                              in.linear_acceleration[2]);
  const Eigen::Vector3d ang_a(in.angular_acceleration[0], in.angular_acceleration[1],
                              in.angular_acceleration[2]);
  switch (in.kind) {
    case TaskKind::kFramePosition:
    case TaskKind::kCom:
      out.position = p;
      out.velocity.head<3>() = lin;
      out.acceleration.head<3>() = lin_a;
      break;
    case TaskKind::kFrameOrientation:
      out.rotation = R;
      out.velocity.tail<3>() = ang;
      out.acceleration.tail<3>() = ang_a;
      break;
    case TaskKind::kFramePose:
    case TaskKind::kBasePose:
      out.position = p;
      out.rotation = R;
      out.velocity.head<3>() = lin;
      out.velocity.tail<3>() = ang;
      out.acceleration.head<3>() = lin_a;
      out.acceleration.tail<3>() = ang_a;
      break;
    case TaskKind::kPosture: {
      const auto na = static_cast<std::size_t>(ctrl_->na());
      if (na > kMaxJoints || static_cast<std::size_t>(out.joints_q.size()) != na) return false;
      for (std::size_t j = 0; j < na; ++j) {
        if (!std::isfinite(in.joint_positions[j])) return false;
        out.joints_q[static_cast<Eigen::Index>(j)] = in.joint_positions[j];
      }
      break;
    }
    case TaskKind::kContactForce:
      out.force = Eigen::Vector3d(in.force[0], in.force[1], in.force[2]);
      break;
    case TaskKind::kContactVelocity:
      break;  // the weight only
    case TaskKind::kAngularMomentum:
      out.velocity.tail<3>() = ang;
      out.acceleration.tail<3>() = ang_a;
      break;
    case TaskKind::kNone:
      return false;
  }
  return true;
}

void QpccController::offer_targets(const TargetsInput& in, std::int64_t now_ns) noexcept {
  // Built in scratch_ from what the next update() would use, so a bad entry changes nothing.
  for (std::size_t t = 0; t < targets_.size(); ++t) {
    scratch_[t] = has_pending_ && pending_set_[t] ? pending_[t] : targets_[t];
    scratch_set_[t] = 0;
  }
  bool ok = in.n <= kMaxTasks;
  for (std::size_t i = 0; ok && i < in.n; ++i) {
    const TaskTargetInput& e = in.tasks[i];
    const std::size_t len = strnlen(e.name.data(), kNameLen);
    std::size_t task = targets_.size();
    for (std::size_t t = 0; t < ctrl_->tasks().size(); ++t) {
      const std::string& name = ctrl_->tasks()[t].name;
      if (name.size() == len && std::memcmp(name.data(), e.name.data(), len) == 0) task = t;
    }
    ok = task < targets_.size() && convert(e, task, scratch_[task]);
    if (ok) scratch_set_[task] = 1;
  }
  if (!ok) {
    ++targets_rejected_;
    return;
  }
  for (std::size_t t = 0; t < targets_.size(); ++t) {
    if (!scratch_set_[t]) continue;
    pending_[t] = scratch_[t];
    pending_set_[t] = 1;
  }
  has_pending_ = true;
  last_target_ns_ = now_ns;
  ++targets_accepted_;
}

void QpccController::fill_report() noexcept {
  ControllerReport& r = report_;
  const control::Diagnostics& d = cmd_.diagnostics;
  r.valid = true;
  r.status = static_cast<std::uint32_t>(d.status);
  r.solver_status = static_cast<std::uint32_t>(d.solver_status);
  r.inner_iterations = static_cast<std::uint32_t>(std::max(0, d.iterations));
  r.outer_iterations = static_cast<std::uint32_t>(std::max(0, d.outer_iterations));
  r.primal_residual = d.primal_residual;
  r.dual_residual = d.dual_residual;
  r.complementarity = d.complementarity;
  r.solve_time_us = d.t_total_us;
  const int nc = std::min<int>(cmd_.num_contacts, static_cast<int>(kMaxContacts));
  r.n_contacts = static_cast<std::uint32_t>(std::max(0, nc));
  const contact::ContactSet& cs = ctrl_->contacts();
  for (std::size_t c = 0; c < kMaxContacts; ++c) {
    const int i = static_cast<int>(c);
    if (i < nc && i < cs.size()) {
      r.contact_mode[c] = mode_of(cmd_.modes[c]);
      // λ is in the contact frame (t1, t2, n); the trace carries it in world axes.
      const Eigen::Vector3d w = cs[i].basis * cmd_.lambda_c.segment<3>(3 * i);
      for (int k = 0; k < 3; ++k) r.contact_impulse[c][static_cast<std::size_t>(k)] = w[k];
    } else {
      r.contact_mode[c] = ContactMode::kNone;
      r.contact_impulse[c] = {0, 0, 0};
    }
  }
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  const dynamics::Data& data = ctrl_->data();
  for (std::size_t t = 0; t < r.n_tasks; ++t) {
    auto& tv = r.task_target[t];
    auto& mv = r.task_measured[t];
    tv.fill(nan);
    mv.fill(nan);
    const control::TaskSpec& spec = ctrl_->tasks()[t];
    const control::TaskTarget& x = targets_[t];
    const dynamics::SE3* f = spec.frame >= 0 && static_cast<std::size_t>(spec.frame) < data.oMf.size()
                                 ? &data.oMf[static_cast<std::size_t>(spec.frame)]
                                 : nullptr;
    switch (spec.type) {
      case control::TaskType::kFramePosition:
        put_pose(tv, 0, &x.position, nullptr);
        if (f) put_pose(mv, 0, &f->p, nullptr);
        break;
      case control::TaskType::kFrameOrientation:
        put_pose(tv, 0, nullptr, &x.rotation);
        if (f) put_pose(mv, 0, nullptr, &f->R);
        break;
      case control::TaskType::kFramePose:
        put_pose(tv, 0, &x.position, &x.rotation);
        if (f) put_pose(mv, 0, &f->p, &f->R);
        break;
      case control::TaskType::kBasePose: {
        put_pose(tv, 0, &x.position, nullptr);
        put_pose(tv, 3, nullptr, &x.rotation);
        for (std::size_t k = 0; k < 7; ++k) mv[k] = state_.q[static_cast<Eigen::Index>(k)];
        break;
      }
      case control::TaskType::kCom:
        put_pose(tv, 0, &x.position, nullptr);
        put_pose(mv, 0, &data.com, nullptr);
        break;
      case control::TaskType::kContactForce:
        for (std::size_t k = 0; k < 3; ++k) tv[k] = x.force[static_cast<Eigen::Index>(k)];
        break;
      case control::TaskType::kContactVelocity:
        break;  // no target values
      case control::TaskType::kAngularMomentum:
        for (std::size_t k = 0; k < 3; ++k) tv[k] = x.velocity[static_cast<Eigen::Index>(3 + k)];
        for (std::size_t k = 0; k < 3; ++k) mv[k] = data.Ag.row(static_cast<Eigen::Index>(k)).dot(state_.v);
        break;
      case control::TaskType::kPosture:
        break;  // na values do not fit TASK_VALUES; q is in the trace
    }
  }
}

void QpccController::pack(const RobotState& s) noexcept {
  const int oq = ctrl_->model().joint_q_offset(), ov = ctrl_->model().joint_v_offset();
  if (ctrl_->model().floating_base) {
    for (int k = 0; k < 7; ++k) state_.q[k] = s.base_q[static_cast<std::size_t>(k)];
    for (int k = 0; k < 6; ++k) state_.v[k] = s.base_v[static_cast<std::size_t>(k)];
  }
  for (std::size_t i = 0; i < motor_to_joint_.size(); ++i) {
    state_.q[oq + motor_to_joint_[i]] = s.q[i];
    state_.v[ov + motor_to_joint_[i]] = s.dq[i];
  }
}

void QpccController::activate(const RobotState&) noexcept {
  // The configured targets stay (a standing controller should go to its height, not freeze the
  // pose it was activated in); the solver starts cold on a new activation.
  ctrl_->reset_warm_start();
}

bool QpccController::update(const RobotState& s, bool freeze_targets, std::span<JointCommand> out) noexcept {
  if (has_pending_) {
    // Hold keeps the last accepted target: what arrives meanwhile is discarded, not queued.
    if (!freeze_targets)
      for (std::size_t t = 0; t < targets_.size(); ++t)
        if (pending_set_[t]) targets_[t] = pending_[t];
    has_pending_ = false;
    std::fill(pending_set_.begin(), pending_set_.end(), std::uint8_t{0});
  }
  report_.valid = false;
  // A floating base needs this tick's base state; a fixed base (an arm) has none.
  if (ctrl_->model().floating_base && !s.base_valid) {
    ++failures_;
    return false;
  }
  pack(s);
  for (std::size_t t = 0; t < targets_.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      target_values_[6 * t + static_cast<std::size_t>(k)] = targets_[t].position[k];
      target_values_[6 * t + 3 + static_cast<std::size_t>(k)] = targets_[t].force[k];
    }
  }
  ctrl_->step(state_, targets_, cmd_);
  fill_report();
  const control::Diagnostics& d = cmd_.diagnostics;
  if (dump_ && d.solves > 0 && d.solver_status != qpcc::Status::Solved) {
    // The problem as the last solve saw it (step() leaves it untouched after solving), with that
    // solve's own numbers (a second solve, with joint-limit rows, replaces the first).
    const qpcc::Results& res = ctrl_->results();
    qpcc::ProblemMeta meta;
    meta.tick = tick_;
    meta.time_ns = now_ns_;
    meta.status = d.solver_status;
    meta.iterations_inner = res.iterations_inner;
    meta.primal_residual = res.primal_residual;
    meta.dual_residual = res.dual_residual;
    meta.complementarity = res.complementarity;
    meta.solve_time_us = res.solve_time_us;
    meta.warm_started = res.warm_started;
    dump_->offer(ctrl_->problem(), meta);
  }
  if (!cmd_.ok()) {
    ++failures_;
    return false;
  }
  if (hold_not_converged_ && cmd_.diagnostics.status == control::StepStatus::kNotConverged) {
    ++failures_;
    ++not_converged_held_;
    return false;
  }
  for (std::size_t i = 0; i < motor_to_joint_.size(); ++i) {
    const int j = motor_to_joint_[i];
    out[i] = JointCommand{s.q[i], 0.0, kp_[i], kd_[i], cmd_.tau[j]};
  }
  return true;
}

std::unique_ptr<Controller> make_controller(const DaemonConfig& cfg) {
  const std::string type =
      cfg.controller["type"].IsDefined() ? cfg.controller["type"].as<std::string>() : "joint_hold";
  if (type == "joint_hold")
    return std::make_unique<JointHoldController>(
        JointHoldController::from_yaml(cfg.controller, cfg.motors.size(), cfg.file));
  if (type == "qpcc") return QpccController::from_config(cfg);
  throw ConfigError(cfg.file.string(), "controller.type", "'" + type + "': expected joint_hold or qpcc");
}

}  // namespace ciid::daemon
