#include "ciid/sim/scene.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iterator>
#include <limits>
#include <numbers>
#include <sstream>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"
#include "ciid/dynamics/urdf.hpp"
#include "contact_adapter.hpp"

#ifndef CIID_SHARED_DIR_DEFAULT
#define CIID_SHARED_DIR_DEFAULT ""
#endif

namespace ciid::sim {

namespace {

// The readers every ciid loader shares (ciid/common/yaml_read.hpp: the same messages everywhere).
using detail::read_double;
using detail::read_vector;

std::string str(const std::filesystem::path& p) { return p.string(); }

// Replaces every scalar "$name" by parameters[name] (recursively).
void substitute(YAML::Node node, const YAML::Node& params, const std::string& file, const std::string& path) {
  if (node.IsMap()) {
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string key = it->first.as<std::string>();
      if (path.empty() && key == "parameters") continue;
      YAML::Node child = it->second;
      if (child.IsScalar() && child.Scalar().size() > 1 && child.Scalar()[0] == '$') {
        const std::string name = child.Scalar().substr(1);
        if (!params || !params[name]) throw ConfigError(file, path + key, "unknown parameter $" + name);
        node[key] = YAML::Clone(params[name]);
      } else {
        substitute(child, params, file, path + key + ".");
      }
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      YAML::Node child = node[i];
      const std::string p = path.empty() ? "[" + std::to_string(i) + "]"
                                         : path.substr(0, path.size() - 1) + "[" + std::to_string(i) + "].";
      if (child.IsScalar() && child.Scalar().size() > 1 && child.Scalar()[0] == '$') {
        const std::string name = child.Scalar().substr(1);
        if (!params || !params[name]) throw ConfigError(file, p, "unknown parameter $" + name);
        node[i] = YAML::Clone(params[name]);
      } else {
        substitute(child, params, file, p);
      }
    }
  }
}

// A per-joint property: a number (all joints) or a map joint name -> number ("default" allowed).
void per_joint(const YAML::Node& n, const dynamics::Model& m, Eigen::VectorXd& out, const std::string& file,
               const std::string& key) {
  if (!n) return;
  const int off = m.joint_v_offset();
  if (n.IsScalar()) {
    out.tail(m.nv - off).setConstant(read_double(n, file, key));
    return;
  }
  if (!n.IsMap()) throw ConfigError(file, key, "expected a number or a map joint -> number");
  if (n["default"]) out.tail(m.nv - off).setConstant(read_double(n["default"], file, key + ".default"));
  for (auto it = n.begin(); it != n.end(); ++it) {
    const std::string name = it->first.as<std::string>();
    if (name == "default") continue;
    const dynamics::BodyIndex b = dynamics::find_joint(m, name);
    if (b < 0 || m.bodies[static_cast<std::size_t>(b)].joint.nv != 1)
      throw ConfigError(file, key + "." + name, "no 1-DoF joint of that name in the model");
    out(m.bodies[static_cast<std::size_t>(b)].joint.idx_v) = read_double(it->second, file, key + "." + name);
  }
}

Eigen::Vector4d quat_xyzw_from_rpy(const Eigen::Vector3d& rpy) {
  const Eigen::Quaterniond qq = Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
                                Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
                                Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX());
  return {qq.x(), qq.y(), qq.z(), qq.w()};
}

}  // namespace

std::filesystem::path resolve_model_path(const std::string& path, const std::filesystem::path& scene_file) {
  const std::string prefix = "models:";
  if (path.rfind(prefix, 0) == 0) {
    const char* env = std::getenv("CIID_SHARED_DIR");
    const std::filesystem::path shared = env && *env ? env : CIID_SHARED_DIR_DEFAULT;
    return shared / "models" / path.substr(prefix.size());
  }
  const std::filesystem::path p(path);
  return p.is_absolute() ? p : scene_file.parent_path() / p;
}

void apply_overrides(YAML::Node& root, const std::vector<std::string>& overrides, const std::string& file) {
  for (const std::string& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0) throw ConfigError(file, o, "--set expects key=value");
    const std::string key = o.substr(0, eq);
    YAML::Node value;
    try {
      value = YAML::Load(o.substr(eq + 1));
    } catch (const YAML::Exception& e) {
      throw ConfigError(file, key, std::string("value is not valid YAML: ") + e.what());
    }
    if (root["parameters"] && root["parameters"][key]) {
      root["parameters"][key] = value;
      continue;
    }
    // Dotted path; every element but the last must exist, so typos are reported, not created.
    std::vector<std::string> parts;
    std::stringstream ss(key);
    for (std::string part; std::getline(ss, part, '.');) parts.push_back(part);
    // A number indexes a list (faults.0.at); yaml-cpp would otherwise turn the list into a map.
    auto index_of = [](const std::string& p) -> long {
      if (p.empty() || p.size() > 6 || p.find_first_not_of("0123456789") != std::string::npos) return -1;
      return std::stol(p);
    };
    YAML::Node node = root;
    for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
      YAML::Node next;
      if (node.IsSequence()) {
        const long ix = index_of(parts[i]);
        if (ix < 0 || static_cast<std::size_t>(ix) >= node.size())
          throw ConfigError(file, key, "'" + parts[i] + "' is not an index of the list");
        next.reset(node[static_cast<std::size_t>(ix)]);
      } else {
        next.reset(node[parts[i]]);
      }
      if (!next) throw ConfigError(file, key, "no such key '" + parts[i] + "' (and not a parameter)");
      node.reset(next);
    }
    if (node.IsSequence()) {
      const long ix = index_of(parts.back());
      if (ix < 0 || static_cast<std::size_t>(ix) >= node.size())
        throw ConfigError(file, key, "'" + parts.back() + "' is not an index of the list");
      node[static_cast<std::size_t>(ix)] = value;
      continue;
    }
    if (!node.IsMap()) throw ConfigError(file, key, "cannot set a key inside a non-map");
    static const char* const kTopLevel[] = {
        "robot", "environment", "environment_file", "contact", "control",   "pushes",
        "sim",   "duration",    "parameters",       "faults",  "interfaces"};
    if (parts.size() == 1 &&
        std::find(std::begin(kTopLevel), std::end(kTopLevel), key) == std::end(kTopLevel))
      throw ConfigError(file, key, "unknown top-level key or parameter");
    node[parts.back()] = value;
  }
}

Scene load_scene(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  const std::string f = str(file);
  Scene sc;
  sc.file = file;
  sc.root = ciid::detail::load_yaml_file(f);
  if (!sc.root.IsMap()) throw ConfigError(f, "", "a scene is a YAML map");
  apply_overrides(sc.root, overrides, f);
  substitute(sc.root, sc.root["parameters"], f, "");
  const YAML::Node& root = sc.root;

  // ---- robot ----
  const YAML::Node robot = root["robot"];
  if (!robot || !robot["urdf"]) throw ConfigError(f, "robot.urdf", "missing");
  dynamics::UrdfOptions uo;
  uo.floating_base = robot["floating_base"] ? robot["floating_base"].as<bool>() : false;
  auto model = std::make_shared<dynamics::Model>(
      dynamics::load_urdf(resolve_model_path(robot["urdf"].as<std::string>(), file), uo));

  // ---- sim ----
  const YAML::Node simn = root["sim"];
  SimSettings& st = sc.settings;
  if (simn) {
    st.dt = read_double(simn, f, "sim", "dt", st.dt);
    st.substeps = simn["substeps"] ? simn["substeps"].as<int>() : st.substeps;
    st.baumgarte = read_double(simn, f, "sim", "baumgarte", st.baumgarte);
    if (simn["joint_limits"]) {
      try {
        st.joint_limits = simn["joint_limits"].as<bool>();
      } catch (const YAML::Exception&) {
        throw ConfigError(f, "sim.joint_limits", "expected true or false");
      }
    }
    if (simn["solver"]) {
      const std::string s = simn["solver"].as<std::string>();
      if (s == "admm")
        st.solver.method = forward::Method::kAdmm;
      else if (s == "pgs")
        st.solver.method = forward::Method::kPgs;
      else
        throw ConfigError(f, "sim.solver", "expected admm or pgs, got " + s);
    }
    st.solver.max_iterations =
        simn["max_iterations"] ? simn["max_iterations"].as<int>() : st.solver.max_iterations;
    st.solver.abs_tol = read_double(simn, f, "sim", "tolerance", st.solver.abs_tol);
    st.solver.rel_tol = read_double(simn, f, "sim", "rel_tolerance", st.solver.rel_tol);
    st.solver.warm_start = simn["warm_start"] ? simn["warm_start"].as<bool>() : st.solver.warm_start;
    if (simn["gravity"]) model->gravity = read_vector(simn["gravity"], f, "sim.gravity", 3);
    // A slope is the plane z = 0 with gravity tilted by slope_deg about the world y axis, so the
    // plane descends along +x: physically the same as a tilted plane, and the block's slide
    // distance is simply its x coordinate.
    if (simn["slope_deg"]) {
      const double th = read_double(simn["slope_deg"], f, "sim.slope_deg") * std::numbers::pi / 180.0;
      const double g = model->gravity.norm();
      model->gravity = Eigen::Vector3d(g * std::sin(th), 0.0, -g * std::cos(th));
    }
  }
  if (st.solver.max_iterations < 1) throw ConfigError(f, "sim.max_iterations", "must be >= 1");
  sc.duration = read_double(root, f, "", "duration", sc.duration);

  // ---- initial state ----
  sc.q0 = dynamics::neutral_configuration(*model);
  sc.v0 = Eigen::VectorXd::Zero(model->nv);
  if (const YAML::Node init = robot["initial"]) {
    if (model->floating_base) {
      if (init["position"]) sc.q0.head<3>() = read_vector(init["position"], f, "robot.initial.position", 3);
      if (init["orientation_xyzw"]) {
        Eigen::Vector4d qq = read_vector(init["orientation_xyzw"], f, "robot.initial.orientation_xyzw", 4);
        if (!(qq.norm() > 0.0)) throw ConfigError(f, "robot.initial.orientation_xyzw", "zero quaternion");
        sc.q0.segment<4>(3) = qq.normalized();
      }
      if (init["rpy_deg"]) {
        const Eigen::Vector3d rpy =
            read_vector(init["rpy_deg"], f, "robot.initial.rpy_deg", 3) * (std::numbers::pi / 180.0);
        sc.q0.segment<4>(3) = quat_xyzw_from_rpy(rpy);
      }
      // Velocities are given in world axes (what a user means by "thrown at"); v holds them in
      // base axes.
      const Eigen::Quaterniond qb(sc.q0(6), sc.q0(3), sc.q0(4), sc.q0(5));
      const Eigen::Matrix3d R = qb.toRotationMatrix();
      if (init["linear_velocity"])
        sc.v0.head<3>() =
            R.transpose() * read_vector(init["linear_velocity"], f, "robot.initial.linear_velocity", 3);
      if (init["angular_velocity"])
        sc.v0.segment<3>(3) =
            R.transpose() * read_vector(init["angular_velocity"], f, "robot.initial.angular_velocity", 3);
    }
    if (const YAML::Node js = init["joints"]) {
      for (auto it = js.begin(); it != js.end(); ++it) {
        const std::string name = it->first.as<std::string>();
        const dynamics::BodyIndex b = dynamics::find_joint(*model, name);
        if (b < 0 || model->bodies[static_cast<std::size_t>(b)].joint.nq != 1)
          throw ConfigError(f, "robot.initial.joints." + name, "no 1-DoF joint of that name");
        const auto& j = model->bodies[static_cast<std::size_t>(b)].joint;
        if (it->second.IsSequence()) {
          const Eigen::VectorXd pv = read_vector(it->second, f, "robot.initial.joints." + name, 2);
          sc.q0(j.idx_q) = pv(0);
          sc.v0(j.idx_v) = pv(1);
        } else {
          sc.q0(j.idx_q) = read_double(it->second, f, "robot.initial.joints." + name);
        }
      }
    }
  }

  // ---- joint properties: URDF values, overridden by robot.joints ----
  JointProperties& jp = sc.joints;
  jp.armature = Eigen::VectorXd::Zero(model->nv);
  jp.damping = model->damping;
  jp.friction = model->friction;
  jp.effort_limit = model->effort_limit;
  if (const YAML::Node jn = robot["joints"]) {
    per_joint(jn["armature"], *model, jp.armature, f, "robot.joints.armature");
    per_joint(jn["damping"], *model, jp.damping, f, "robot.joints.damping");
    per_joint(jn["friction"], *model, jp.friction, f, "robot.joints.friction");
    per_joint(jn["effort_limit"], *model, jp.effort_limit, f, "robot.joints.effort_limit");
  }

  // ---- control ----
  const int off = model->joint_v_offset(), nj = model->nv - off;
  if (const YAML::Node c = root["control"]) {
    const std::string mode = c["mode"] ? c["mode"].as<std::string>() : "zero";
    if (mode == "pd_hold") {
      sc.pd.enabled = true;
      Eigen::VectorXd kp = Eigen::VectorXd::Zero(model->nv), kd = kp;
      per_joint(c["kp"], *model, kp, f, "control.kp");
      per_joint(c["kd"], *model, kd, f, "control.kd");
      sc.pd.kp = kp.tail(nj);
      sc.pd.kd = kd.tail(nj);
      sc.pd.q_target = sc.q0.tail(nj);
      if (const YAML::Node t = c["target"]) {
        Eigen::VectorXd tv = Eigen::VectorXd::Zero(model->nv);
        tv.tail(nj) = sc.q0.tail(nj);  // joints not listed hold their initial position
        per_joint(t, *model, tv, f, "control.target");
        sc.pd.q_target = tv.tail(nj);
      }
    } else if (mode != "zero") {
      throw ConfigError(f, "control.mode", "expected zero or pd_hold, got " + mode);
    }
  }

  // ---- pushes ----
  if (const YAML::Node ps = root["pushes"]) {
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const std::string k = "pushes[" + std::to_string(i) + "]";
      Push p;
      if (!ps[i]["frame"]) throw ConfigError(f, k + ".frame", "missing");
      p.frame = dynamics::find_frame(*model, ps[i]["frame"].as<std::string>());
      if (p.frame < 0)
        throw ConfigError(f, k + ".frame", "no link named " + ps[i]["frame"].as<std::string>());
      if (ps[i]["force"]) p.force = read_vector(ps[i]["force"], f, k + ".force", 3);
      if (ps[i]["torque"]) p.torque = read_vector(ps[i]["torque"], f, k + ".torque", 3);
      p.start = read_double(ps[i], f, k, "start", 0.0);
      p.duration = read_double(ps[i], f, k, "duration", 0.0);
      if (p.duration < 0.0) throw ConfigError(f, k + ".duration", "must be >= 0");
      sc.pushes.push_back(p);
    }
  }
  // ---- faults: pushes go to the physics, the rest to the interfaces ----
  sc.faults = parse_faults(root, *model, f);
  for (const FaultSpec& fs : sc.faults) {
    if (fs.type != FaultType::kPush) continue;
    Push p;
    p.frame = dynamics::find_frame(*model, fs.target);
    p.force = fs.force;
    p.torque = fs.torque;
    p.start = fs.at;
    p.duration = fs.duration;
    sc.pushes.push_back(p);
  }
  sc.model = std::move(model);
  return sc;
}

std::unique_ptr<Simulator> make_simulator(const Scene& scene) {
  auto sim =
      std::make_unique<Simulator>(scene.model, make_contact_detector(scene), scene.joints, scene.settings);
  sim->set_pd_hold(scene.pd);
  sim->set_pushes(scene.pushes);
  sim->set_state(scene.q0, scene.v0);
  return sim;
}

}  // namespace ciid::sim
