// Controller YAML (configure time). Format: docs/controller.md; examples: configs/controllers/.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <set>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/dynamics/urdf.hpp"
#include "ciid/qpcc/settings_yaml.hpp"

namespace ciid::control {

using detail::check_keys;
using detail::index_key;
using detail::join_key;
using detail::read_bool;
using detail::read_double;
using detail::read_int;
using detail::read_string;
using detail::read_vec3;
using detail::read_vector;
using detail::require;

namespace {

// A per-axis quantity: a scalar (same on every axis) or a list of `dim` numbers, all >= 0.
Eigen::VectorXd read_axes(const YAML::Node& node, const std::string& file, const std::string& key, int dim,
                          double fallback, const std::string& what) {
  Eigen::VectorXd out = Eigen::VectorXd::Constant(dim, fallback);
  if (node) {
    if (node.IsSequence())
      out = read_vector(node, file, key, dim);
    else
      out.setConstant(read_double(node, file, key));
  }
  for (int i = 0; i < dim; ++i)
    if (out[i] < 0.0)
      throw ConfigError(file, key, what + " must be >= 0 (got " + std::to_string(out[i]) + ")");
  return out;
}

Eigen::Matrix3d rpy_matrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::string resolve(const std::string& file, const std::string& rel) {
  const std::filesystem::path p(rel);
  if (p.is_absolute()) return rel;
  return (std::filesystem::path(file).parent_path() / p).lexically_normal().string();
}

TaskSpec parse_task(const YAML::Node& n, const std::string& file, const std::string& key,
                    const dynamics::Model& model, int na) {
  TaskSpec t;
  t.name = read_string(require(n, file, key, "name"), file, join_key(key, "name"));
  const std::string type = read_string(require(n, file, key, "type"), file, join_key(key, "type"));
  static const std::pair<const char*, TaskType> kTypes[] = {
      {"frame_position", TaskType::kFramePosition},
      {"frame_orientation", TaskType::kFrameOrientation},
      {"frame_pose", TaskType::kFramePose},
      {"base_pose", TaskType::kBasePose},
      {"com", TaskType::kCom},
      {"posture", TaskType::kPosture},
      {"contact_force", TaskType::kContactForce},
      {"contact_velocity", TaskType::kContactVelocity},
      {"angular_momentum", TaskType::kAngularMomentum}};
  bool found = false;
  for (const auto& [name, tt] : kTypes)
    if (type == name) {
      t.type = tt;
      found = true;
    }
  if (!found)
    throw ConfigError(
        file, join_key(key, "type"),
        "unknown task type '" + type +
            "' (frame_position, frame_orientation, frame_pose, base_pose, com, posture, contact_force, "
            "contact_velocity, angular_momentum)");
  std::set<std::string> allowed = {"name", "type", "weight", "mask", "kp", "kd", "target"};
  const bool frame_task = t.type == TaskType::kFramePosition || t.type == TaskType::kFrameOrientation ||
                          t.type == TaskType::kFramePose;
  if (frame_task) allowed.insert("frame");
  const bool hold_task =
      t.type == TaskType::kFramePosition || t.type == TaskType::kFrameOrientation || t.type == TaskType::kCom;
  if (hold_task) allowed.insert("hold");
  if (t.type == TaskType::kContactForce) allowed = {"name", "type", "weight", "links", "mode", "target"};
  if (t.type == TaskType::kContactVelocity) allowed = {"name", "type", "weight", "links", "kp"};
  if (t.type == TaskType::kAngularMomentum) allowed = {"name", "type", "weight", "mask", "kd", "target"};
  check_keys(n, file, key, allowed);

  switch (t.type) {
    case TaskType::kFramePosition:
    case TaskType::kFrameOrientation:
    case TaskType::kCom:
    case TaskType::kAngularMomentum:
      t.dim = 3;
      break;
    case TaskType::kFramePose:
    case TaskType::kBasePose:
      t.dim = 6;
      break;
    case TaskType::kPosture:
      t.dim = na;
      break;
    case TaskType::kContactVelocity:
      t.dim = 3;  // per contact axis (t1, t2, n); the controller repeats them for every contact slot
      break;
    case TaskType::kContactForce: {
      const std::string mode = n["mode"] ? read_string(n["mode"], file, join_key(key, "mode")) : "normal";
      if (mode != "normal" && mode != "full")
        throw ConfigError(file, join_key(key, "mode"), "must be 'normal' or 'full'");
      t.full_force = mode == "full";
      t.dim = t.full_force ? 3 : 1;
      break;
    }
  }
  if (frame_task) {
    t.frame_name = read_string(require(n, file, key, "frame"), file, join_key(key, "frame"));
    t.frame = dynamics::find_frame(model, t.frame_name);
    if (t.frame < 0)
      throw ConfigError(file, join_key(key, "frame"),
                        "no link named '" + t.frame_name + "' in the robot model");
  }
  if (t.type == TaskType::kBasePose) {
    if (!model.floating_base)
      throw ConfigError(file, join_key(key, "type"),
                        "base_pose needs a floating-base robot (robot.floating_base: true)");
    t.frame = model.frames.empty() ? -1 : 0;
    for (int f = 0; f < model.nframes(); ++f)
      if (model.frames[static_cast<std::size_t>(f)].parent_frame < 0) t.frame = f;
    t.frame_name = model.frames[static_cast<std::size_t>(t.frame)].name;
  }
  if (t.type == TaskType::kContactForce || t.type == TaskType::kContactVelocity) {
    const YAML::Node links = require(n, file, key, "links");
    if (!links.IsSequence() || links.size() == 0)
      throw ConfigError(file, join_key(key, "links"), "expected a non-empty list of link names");
    for (std::size_t i = 0; i < links.size(); ++i) {
      const std::string l = read_string(links[i], file, index_key(join_key(key, "links"), i));
      const int f = dynamics::find_frame(model, l);
      if (f < 0) throw ConfigError(file, index_key(join_key(key, "links"), i), "no link named '" + l + "'");
      t.contact_frames.push_back(f);
    }
  }
  t.weight = read_axes(n["weight"], file, join_key(key, "weight"), t.dim, 1.0, "weight");
  if (n["mask"]) {
    const Eigen::VectorXd mask = read_vector(n["mask"], file, join_key(key, "mask"), t.dim);
    for (int i = 0; i < t.dim; ++i) {
      if (mask[i] != 0.0 && mask[i] != 1.0)
        throw ConfigError(file, join_key(key, "mask"), "entries must be 0 or 1");
      t.weight[i] *= mask[i];
    }
  }
  if (t.type == TaskType::kContactVelocity) {
    // One gain [1/s]: a contact above the surface is asked to come down at kp * gap.
    const double kp = n["kp"] ? read_double(n["kp"], file, join_key(key, "kp")) : 0.0;
    if (!(kp >= 0.0) || !std::isfinite(kp)) throw ConfigError(file, join_key(key, "kp"), "must be >= 0");
    t.kp = Eigen::Vector3d(0.0, 0.0, kp);
  } else {
    t.kp = read_axes(n["kp"], file, join_key(key, "kp"), t.dim, 0.0, "gain kp");
  }
  t.kd = read_axes(n["kd"], file, join_key(key, "kd"), t.dim, 0.0, "gain kd");
  if (const YAML::Node h = n["hold"]) {
    const std::string hk = join_key(key, "hold");
    check_keys(h, file, hk, {"error", "release", "velocity", "release_velocity"});
    const auto positive = [&](const char* name, const YAML::Node& v) {
      const double x = read_double(v, file, join_key(hk, name));
      if (!(x > 0.0) || !std::isfinite(x))
        throw ConfigError(file, join_key(hk, name), "must be a finite number > 0");
      return x;
    };
    t.hold_error = positive("error", require(h, file, hk, "error"));
    t.hold_velocity = positive("velocity", require(h, file, hk, "velocity"));
    t.hold_release = h["release"] ? positive("release", h["release"]) : 2.0 * t.hold_error;
    t.hold_release_velocity =
        h["release_velocity"] ? positive("release_velocity", h["release_velocity"]) : 4.0 * t.hold_velocity;
    if (t.hold_release_velocity < t.hold_velocity)
      throw ConfigError(file, join_key(hk, "release_velocity"), "must be >= hold.velocity");
    if (t.hold_release < t.hold_error)
      throw ConfigError(file, join_key(hk, "release"), "must be >= hold.error");
  }

  // Initial target.
  t.initial.joints_q = Eigen::VectorXd::Zero(na);
  t.initial.joints_v = Eigen::VectorXd::Zero(na);
  t.initial.joints_a = Eigen::VectorXd::Zero(na);
  if (const YAML::Node tg = n["target"]) {
    const std::string tk = join_key(key, "target");
    // The task's weight scale until a target changes it (0: configured but off, e.g. a rest-phase
    // task a script switches on).
    if (tg["weight_scale"]) {
      t.initial.weight_scale = read_double(tg["weight_scale"], file, join_key(tk, "weight_scale"));
      if (!(t.initial.weight_scale >= 0.0) || !std::isfinite(t.initial.weight_scale))
        throw ConfigError(file, join_key(tk, "weight_scale"), "must be finite and >= 0");
    }
    if (t.type == TaskType::kPosture) {
      check_keys(tg, file, tk, {"q", "weight_scale"});
      const YAML::Node q = tg["q"];
      if (q && q.IsMap()) {
        // By joint name; joints not listed keep 0.
        for (const auto& kv : q) {
          const std::string j = kv.first.as<std::string>();
          const std::string jk = join_key(join_key(tk, "q"), j);
          int idx = -1;
          for (int i = 0; i < na; ++i)
            if (model.joint_names[static_cast<std::size_t>(i)] == j) idx = i;
          if (idx < 0) throw ConfigError(file, jk, "no joint named '" + j + "'");
          t.initial.joints_q[idx] = read_double(kv.second, file, jk);
        }
      } else if (q) {
        t.initial.joints_q = read_vector(q, file, join_key(tk, "q"), na);
      }
    } else if (t.type == TaskType::kAngularMomentum) {
      check_keys(tg, file, tk, {"momentum", "weight_scale"});
      if (tg["momentum"])
        t.initial.velocity.tail<3>() = read_vec3(tg["momentum"], file, join_key(tk, "momentum"));
    } else if (t.type == TaskType::kContactForce) {
      check_keys(tg, file, tk, {"force", "weight_scale"});
      const YAML::Node f = require(tg, file, tk, "force");
      if (t.full_force)
        t.initial.force = read_vec3(f, file, join_key(tk, "force"));
      else
        t.initial.force.z() = read_double(f, file, join_key(tk, "force"));
    } else {
      check_keys(tg, file, tk, {"position", "rpy", "velocity", "weight_scale"});
      if (tg["position"]) t.initial.position = read_vec3(tg["position"], file, join_key(tk, "position"));
      if (tg["rpy"]) t.initial.rotation = rpy_matrix(read_vec3(tg["rpy"], file, join_key(tk, "rpy")));
      if (tg["velocity"]) {
        const Eigen::VectorXd v =
            read_vector(tg["velocity"], file, join_key(tk, "velocity"), t.dim == 6 ? 6 : 3);
        if (t.type == TaskType::kFrameOrientation)
          t.initial.velocity.tail<3>() = v;
        else
          t.initial.velocity.head(v.size()) = v;
      }
    }
  }
  return t;
}

}  // namespace

Controller Controller::from_yaml(const std::string& file) {
  const YAML::Node root = detail::load_yaml_file(file);
  check_keys(root, file, "",
             {"robot", "environment", "dt", "contact", "measured_state", "actuation", "regularization",
              "joint_limits", "solver", "tasks"});
  // Robot.
  const YAML::Node robot = require(root, file, "", "robot");
  check_keys(robot, file, "robot", {"urdf", "floating_base"});
  dynamics::UrdfOptions uo;
  if (robot["floating_base"])
    uo.floating_base = read_bool(robot["floating_base"], file, "robot.floating_base");
  const std::string urdf =
      resolve(file, read_string(require(robot, file, "robot", "urdf"), file, "robot.urdf"));
  if (!std::filesystem::exists(urdf)) throw ConfigError(file, "robot.urdf", "file not found: " + urdf);
  auto model = std::make_shared<const dynamics::Model>(dynamics::load_urdf(urdf, uo));
  const int na = model->nv - model->joint_v_offset();

  // Environment: a file name or an inline map.
  contact::Environment env;
  if (const YAML::Node e = root["environment"]) {
    if (e.IsScalar())
      env = contact::load_environment(resolve(file, e.as<std::string>()));
    else
      env = contact::parse_environment(e, file, "environment");
  }

  ControllerSettings cs;
  cs.dt = read_double(root, file, "", "dt", 1e-3);
  if (!(cs.dt > 0.0)) throw ConfigError(file, "dt", "must be > 0");

  // How the measured state is taken (ControllerSettings::measured_state; the constructor checks
  // the ranges and names the key).
  if (const YAML::Node ms = root["measured_state"]) {
    check_keys(ms, file, "measured_state",
               {"delay_ticks", "joint_position_gain", "joint_velocity_gain", "project_contacts",
                "joint_position_step", "joint_velocity_step"});
    MeasuredStateSettings& m = cs.measured_state;
    if (ms["delay_ticks"]) m.delay_ticks = read_int(ms["delay_ticks"], file, "measured_state.delay_ticks");
    m.joint_position_gain =
        read_double(ms, file, "measured_state", "joint_position_gain", m.joint_position_gain);
    m.joint_velocity_gain =
        read_double(ms, file, "measured_state", "joint_velocity_gain", m.joint_velocity_gain);
    if (ms["joint_position_step"])
      m.joint_position_step = read_axes(ms["joint_position_step"], file, "measured_state.joint_position_step",
                                        na, 0.0, "joint_position_step");
    if (ms["joint_velocity_step"])
      m.joint_velocity_step = read_axes(ms["joint_velocity_step"], file, "measured_state.joint_velocity_step",
                                        na, 0.0, "joint_velocity_step");
    if (ms["project_contacts"])
      m.project_contacts = read_bool(ms["project_contacts"], file, "measured_state.project_contacts");
  }

  // Contacts.
  contact::ContactSettings csett;
  std::vector<std::string> links;
  if (const YAML::Node c = root["contact"]) {
    check_keys(c, file, "contact", {"links", "margin", "max_contacts", "gap_stabilization", "gap_observer"});
    const YAML::Node l = require(c, file, "contact", "links");
    if (!l.IsSequence()) throw ConfigError(file, "contact.links", "expected a list of link names");
    for (std::size_t i = 0; i < l.size(); ++i)
      links.push_back(read_string(l[i], file, index_key("contact.links", i)));
    csett.margin = read_double(c, file, "contact", "margin", csett.margin);
    if (csett.margin < 0.0) throw ConfigError(file, "contact.margin", "must be >= 0");
    if (c["max_contacts"]) csett.max_contacts = read_int(c["max_contacts"], file, "contact.max_contacts");
    if (csett.max_contacts < 1 || csett.max_contacts > 256)
      throw ConfigError(file, "contact.max_contacts", "must be in 1..256");
    // ControllerSettings::gap_stabilization (the constructor checks the range and names the key).
    cs.gap_stabilization = read_double(c, file, "contact", "gap_stabilization", cs.gap_stabilization);
    if (c["gap_observer"]) cs.gap_observer = read_bool(c["gap_observer"], file, "contact.gap_observer");
  } else {
    csett.max_contacts = 1;  // the solver needs at least one (empty) slot
  }

  // Actuation.
  Eigen::VectorXd tau_max = model->effort_limit.tail(na);
  if (const YAML::Node a = root["actuation"]) {
    check_keys(a, file, "actuation", {"torque_limits", "torque_limit_scale"});
    if (a["torque_limit_scale"]) {
      const double s = read_double(a["torque_limit_scale"], file, "actuation.torque_limit_scale");
      if (!(s > 0.0 && s <= 1.0))
        throw ConfigError(file, "actuation.torque_limit_scale", "must be in (0, 1]");
      tau_max *= s;
    }
    if (const YAML::Node tl = a["torque_limits"]) {
      if (!tl.IsMap()) throw ConfigError(file, "actuation.torque_limits", "expected a map joint name -> N m");
      for (const auto& kv : tl) {
        const std::string j = kv.first.as<std::string>();
        const std::string k = "actuation.torque_limits." + j;
        int idx = -1;
        for (int i = 0; i < na; ++i)
          if (model->joint_names[static_cast<std::size_t>(i)] == j) idx = i;
        if (idx < 0) throw ConfigError(file, k, "no joint named '" + j + "'");
        const double v = read_double(kv.second, file, k);
        if (!(v > 0.0)) throw ConfigError(file, k, "must be > 0");
        if (v > model->effort_limit[model->joint_v_offset() + idx])
          throw ConfigError(file, k,
                            "looser than the URDF effort limit (" +
                                std::to_string(model->effort_limit[model->joint_v_offset() + idx]) + ")");
        tau_max[idx] = v;
      }
    }
  }
  for (int i = 0; i < na; ++i)
    if (!std::isfinite(tau_max[i]))
      throw ConfigError(file, "actuation.torque_limits",
                        "joint '" + model->joint_names[static_cast<std::size_t>(i)] +
                            "' has no URDF effort limit; give one here");

  if (const YAML::Node r = root["regularization"]) {
    check_keys(r, file, "regularization", {"torques", "torques_toward", "contacts", "contacts_toward"});
    cs.torque_regularization = read_double(r, file, "regularization", "torques", cs.torque_regularization);
    if (cs.torque_regularization < 0.0) throw ConfigError(file, "regularization.torques", "must be >= 0");
    if (r["torques_toward"]) {
      const std::string t = read_string(r["torques_toward"], file, "regularization.torques_toward");
      if (t != "zero" && t != "gravity")
        throw ConfigError(file, "regularization.torques_toward", "must be 'zero' or 'gravity'");
      cs.regularize_to_gravity = t == "gravity";
    }
    cs.contact_regularization = read_double(r, file, "regularization", "contacts", cs.contact_regularization);
    if (cs.contact_regularization < 0.0) throw ConfigError(file, "regularization.contacts", "must be >= 0");
    if (r["contacts_toward"]) {
      const std::string t = read_string(r["contacts_toward"], file, "regularization.contacts_toward");
      if (t != "zero" && t != "equilibrium")
        throw ConfigError(file, "regularization.contacts_toward", "must be 'zero' or 'equilibrium'");
      cs.regularize_to_equilibrium = t == "equilibrium";
      if (cs.regularize_to_equilibrium && !model->floating_base)
        throw ConfigError(file, "regularization.contacts_toward", "'equilibrium' needs a floating base");
    }
  }
  if (const YAML::Node jl = root["joint_limits"]) {
    check_keys(jl, file, "joint_limits", {"enabled", "weight", "braking"});
    if (jl["enabled"]) cs.joint_limits = read_bool(jl["enabled"], file, "joint_limits.enabled");
    cs.joint_limit_weight = read_double(jl, file, "joint_limits", "weight", cs.joint_limit_weight);
    if (!(cs.joint_limit_weight > 0.0)) throw ConfigError(file, "joint_limits.weight", "must be > 0");
    cs.joint_limit_braking = read_double(jl, file, "joint_limits", "braking", cs.joint_limit_braking);
    if (!(cs.joint_limit_braking >= 0.0))
      throw ConfigError(file, "joint_limits.braking", "must be >= 0 (rad/s², 0: off)");
  }
  // The QPCC settings: the reader `ciid solve` and the daemon's controller.solver overrides use,
  // so every qpcc::Settings key is accepted here too, with the same checks and messages.
  if (const YAML::Node s = root["solver"]) qpcc::apply_settings_yaml(s, cs.solver, file, "solver");

  // Tasks.
  std::vector<TaskSpec> tasks;
  const YAML::Node tl = require(root, file, "", "tasks");
  if (!tl.IsSequence()) throw ConfigError(file, "tasks", "expected a list of tasks");
  std::set<std::string> names;
  for (std::size_t i = 0; i < tl.size(); ++i) {
    const std::string key = index_key("tasks", i);
    if (!tl[i].IsMap()) throw ConfigError(file, key, "expected a map");
    TaskSpec t = parse_task(tl[i], file, key, *model, na);
    if (t.type == TaskType::kContactVelocity)
      for (std::size_t l = 0; l < t.contact_frames.size(); ++l)
        if (std::find(links.begin(), links.end(),
                      model->frames[static_cast<std::size_t>(t.contact_frames[l])].name) == links.end())
          throw ConfigError(file, index_key(join_key(key, "links"), l),
                            "not one of contact.links (it would never have a contact)");
    if (!names.insert(t.name).second)
      throw ConfigError(file, join_key(key, "name"), "duplicate task name '" + t.name + "'");
    tasks.push_back(std::move(t));
  }
  return Controller(model, std::move(env), std::move(tasks), std::move(links), csett, cs, tau_max, file);
}

}  // namespace ciid::control
