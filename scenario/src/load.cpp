// Scenario files: overrides, parameter substitution, the generated controller config and scene,
// the initial state (IK for an arm, feet on the ground for a legged robot) and the target script.
#include <cctype>
#include <cmath>
#include <fstream>
#include <numbers>
#include <set>
#include <sstream>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"
#include "ciid/contact/contact_set.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/scenario/scenario.hpp"

namespace ciid::scenario {

namespace {

namespace fs = std::filesystem;

std::string key_join(const std::string& a, const std::string& b) { return a.empty() ? b : a + "." + b; }

// Numbers and lists as the scene loader reads them (one helper, the same messages).
double num(const YAML::Node& n, const std::string& file, const std::string& key) {
  return detail::read_double(n, file, key);
}

Eigen::Vector3d vec3(const YAML::Node& n, const std::string& file, const std::string& key) {
  return detail::read_vector(n, file, key, 3);
}

Eigen::Matrix3d rpy_matrix(const Eigen::Vector3d& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

void check_keys(const YAML::Node& n, const std::string& file, const std::string& prefix,
                const std::set<std::string>& allowed) {
  if (!n.IsMap()) throw ConfigError(file, prefix, "expected a map");
  for (const auto& kv : n) {
    const std::string k = kv.first.as<std::string>();
    if (!allowed.count(k)) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ConfigError(file, key_join(prefix, k), "unknown key (allowed: " + list + ")");
    }
  }
}

// ---- ${expression} ----
class Parser {
 public:
  Parser(const std::string& s, const YAML::Node& p, const std::string& f, const std::string& k)
      : s_(s), params_(p), file_(f), key_(k) {}
  double parse() {
    const double v = sum();
    skip();
    if (i_ != s_.size()) fail("unexpected '" + s_.substr(i_) + "'");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& why) const {
    throw ConfigError(file_, key_, "in expression '" + s_ + "': " + why);
  }
  void skip() {
    while (i_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[i_]))) ++i_;
  }
  double sum() {
    double v = product();
    for (;;) {
      skip();
      if (i_ < s_.size() && (s_[i_] == '+' || s_[i_] == '-')) {
        const char op = s_[i_++];
        const double r = product();
        v = op == '+' ? v + r : v - r;
      } else {
        return v;
      }
    }
  }
  double product() {
    double v = unary();
    for (;;) {
      skip();
      if (i_ < s_.size() && (s_[i_] == '*' || s_[i_] == '/')) {
        const char op = s_[i_++];
        const double r = unary();
        if (op == '/' && r == 0.0) fail("division by zero");
        v = op == '*' ? v * r : v / r;
      } else {
        return v;
      }
    }
  }
  double unary() {
    skip();
    if (i_ < s_.size() && s_[i_] == '-') {
      ++i_;
      return -unary();
    }
    return atom();
  }
  double atom() {
    skip();
    if (i_ >= s_.size()) fail("expression ends early");
    if (s_[i_] == '(') {
      ++i_;
      const double v = sum();
      skip();
      if (i_ >= s_.size() || s_[i_] != ')') fail("missing ')'");
      ++i_;
      return v;
    }
    if (std::isdigit(static_cast<unsigned char>(s_[i_])) || s_[i_] == '.') {
      std::size_t used = 0;
      const double v = std::stod(s_.substr(i_), &used);
      i_ += used;
      return v;
    }
    if (std::isalpha(static_cast<unsigned char>(s_[i_])) || s_[i_] == '_') {
      const std::size_t b = i_;
      while (i_ < s_.size() && (std::isalnum(static_cast<unsigned char>(s_[i_])) || s_[i_] == '_')) ++i_;
      const std::string name = s_.substr(b, i_ - b);
      if (name == "pi") return std::numbers::pi;
      if (!params_ || !params_[name]) fail("unknown parameter '" + name + "'");
      return num(params_[name], file_, "parameters." + name);
    }
    fail("unexpected '" + std::string(1, s_[i_]) + "'");
  }
  const std::string& s_;
  const YAML::Node& params_;
  const std::string& file_;
  const std::string& key_;
  std::size_t i_ = 0;
};

// A scalar "$name" becomes the parameter's node, "${expr}" its value.
bool substitute_scalar(YAML::Node& slot, const YAML::Node& params, const std::string& file,
                       const std::string& key) {
  if (!slot.IsScalar()) return false;
  const std::string s = slot.Scalar();
  if (s.size() > 3 && s.rfind("${", 0) == 0 && s.back() == '}') {
    slot = YAML::Node(evaluate(s.substr(2, s.size() - 3), params, file, key));
    return true;
  }
  if (s.size() > 1 && s[0] == '$') {
    const std::string name = s.substr(1);
    if (!params || !params[name]) throw ConfigError(file, key, "unknown parameter $" + name);
    slot = YAML::Clone(params[name]);
    return true;
  }
  return false;
}

void substitute(YAML::Node node, const YAML::Node& params, const std::string& file, const std::string& path) {
  if (node.IsMap()) {
    for (auto it = node.begin(); it != node.end(); ++it) {
      const std::string key = it->first.as<std::string>();
      if (path.empty() && key == "parameters") continue;
      YAML::Node child = it->second;
      YAML::Node copy = child;
      if (substitute_scalar(copy, params, file, key_join(path, key)))
        node[key] = copy;
      else
        substitute(child, params, file, key_join(path, key));
    }
  } else if (node.IsSequence()) {
    for (std::size_t i = 0; i < node.size(); ++i) {
      const std::string k = path + "[" + std::to_string(i) + "]";
      YAML::Node child = node[i];
      YAML::Node copy = child;
      if (substitute_scalar(copy, params, file, k))
        node[i] = copy;
      else
        substitute(child, params, file, k);
    }
  }
}

std::vector<std::string> split_path(const std::string& key) {
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string part; std::getline(ss, part, '.');) parts.push_back(part);
  return parts;
}

// Sets node at a dotted path. A sequence element is found by index or by its `name` field (so
// `tasks.pad_force.weight` works on a controller config). All but the last key must exist; the
// last must too unless `create` (the controller/scene `set:` maps may add keys).
void set_path(YAML::Node root, const std::string& key, const YAML::Node& value, bool create,
              const std::string& file) {
  const std::vector<std::string> parts = split_path(key);
  if (parts.empty()) throw ConfigError(file, key, "empty key");
  YAML::Node node = root;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const std::string& p = parts[i];
    const bool last = i + 1 == parts.size();
    if (node.IsSequence()) {
      std::size_t idx = node.size();
      bool is_index = !p.empty() && std::all_of(p.begin(), p.end(), [](char c) { return std::isdigit(c); });
      if (is_index) idx = std::stoul(p);
      for (std::size_t k = 0; !is_index && k < node.size(); ++k)
        if (node[k].IsMap() && node[k]["name"] && node[k]["name"].as<std::string>() == p) idx = k;
      if (idx >= node.size()) throw ConfigError(file, key, "no list element '" + p + "'");
      if (last) {
        node[idx] = value;
        return;
      }
      YAML::Node next = node[idx];
      node.reset(next);
      continue;
    }
    if (!node.IsMap()) throw ConfigError(file, key, "cannot set a key inside a non-map");
    if (last) {
      if (!create && !node[p]) throw ConfigError(file, key, "no such key '" + p + "' (and not a parameter)");
      node[p] = value;
      return;
    }
    if (!node[p]) throw ConfigError(file, key, "no such key '" + p + "'");
    YAML::Node next = node[p];
    node.reset(next);
  }
}

YAML::Node parse_value(const std::string& text, const std::string& file, const std::string& key) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(file, key, std::string("value is not valid YAML: ") + e.what());
  }
}

YAML::Node load_yaml(const fs::path& p) { return ciid::detail::load_yaml_file(p.string()); }

void write_yaml(const fs::path& p, const YAML::Node& n, const std::string& comment) {
  std::ofstream out(p);
  if (!out) throw ConfigError(p.string(), "", "cannot open for writing");
  YAML::Emitter em;
  em.SetDoublePrecision(17);
  em << n;
  out << "# " << comment << "\n" << em.c_str() << "\n";
}

std::string absolute_from(const fs::path& base_file, const std::string& rel) {
  if (rel.rfind("models:", 0) == 0) return rel;  // the scene loader resolves these
  const fs::path p(rel);
  return p.is_absolute() ? rel : fs::absolute(base_file.parent_path() / p).lexically_normal().string();
}

// Applies a `set:` map (dotted path → value) to a document.
void apply_set(YAML::Node doc, const YAML::Node& set, const std::string& file, const std::string& key) {
  if (!set) return;
  if (!set.IsMap()) throw ConfigError(file, key, "expected a map of dotted keys to values");
  for (const auto& kv : set) set_path(doc, kv.first.as<std::string>(), kv.second, true, file);
}

Expect parse_expect(const YAML::Node& n, const std::string& file, const std::string& key) {
  const std::string s = n.as<std::string>();
  if (s == "any") return Expect::kAny;
  if (s == "stick") return Expect::kStick;
  if (s == "slide") return Expect::kSlide;
  if (s == "break") return Expect::kBreak;
  throw ConfigError(file, key, "expected any, stick, slide or break");
}

std::vector<Phase> parse_script(const YAML::Node& script, const control::Controller& c,
                                const std::string& file) {
  std::vector<Phase> phases;
  if (!script) return phases;
  if (!script.IsSequence()) throw ConfigError(file, "script", "expected a list of phases");
  for (std::size_t i = 0; i < script.size(); ++i) {
    const std::string k = "script[" + std::to_string(i) + "]";
    const YAML::Node n = script[i];
    check_keys(n, file, k, {"name", "duration", "until", "threshold", "timeout", "expect", "tasks"});
    Phase p;
    p.name = n["name"] ? n["name"].as<std::string>() : "phase" + std::to_string(i);
    if (n["duration"]) p.duration = num(n["duration"], file, k + ".duration");
    if (n["until"]) {
      const std::string u = n["until"].as<std::string>();
      if (u == "contact")
        p.until = Until::kContact;
      else if (u == "lift_off")
        p.until = Until::kLiftOff;
      else
        throw ConfigError(file, k + ".until", "'" + u + "' is not an event: contact or lift_off");
    }
    if (n["threshold"]) p.contact_threshold = num(n["threshold"], file, k + ".threshold");
    if (n["timeout"]) p.timeout = num(n["timeout"], file, k + ".timeout");
    if (n["expect"]) p.expect = parse_expect(n["expect"], file, k + ".expect");
    if (!(p.duration > 0.0) && p.until == Until::kDuration)
      throw ConfigError(file, k + ".duration", "a phase needs duration > 0 or an until: event");
    if (const YAML::Node tasks = n["tasks"]) {
      if (!tasks.IsMap()) throw ConfigError(file, k + ".tasks", "expected a map task name -> changes");
      for (const auto& kv : tasks) {
        const std::string tn = kv.first.as<std::string>();
        const std::string tk = k + ".tasks." + tn;
        TaskChange ch;
        ch.task = tn;
        ch.task_index = c.task_index(tn);
        if (ch.task_index < 0)
          throw ConfigError(file, tk, "no task named '" + tn + "' in the controller config");
        const YAML::Node v = kv.second;
        check_keys(v, file, tk,
                   {"position", "move", "velocity", "rpy", "force", "weight", "ramp", "profile"});
        if (v["position"]) ch.position = vec3(v["position"], file, tk + ".position");
        if (v["move"]) ch.move = vec3(v["move"], file, tk + ".move");
        if (v["velocity"]) ch.velocity = vec3(v["velocity"], file, tk + ".velocity");
        if (v["rpy"]) ch.rotation = rpy_matrix(vec3(v["rpy"], file, tk + ".rpy"));
        if (v["force"]) ch.force = num(v["force"], file, tk + ".force");
        if (v["weight"]) ch.weight = num(v["weight"], file, tk + ".weight");
        if ((ch.position ? 1 : 0) + (ch.move ? 1 : 0) + (ch.velocity ? 1 : 0) > 1)
          throw ConfigError(file, tk, "give one of position, move, velocity");
        ch.ramp = v["ramp"] ? num(v["ramp"], file, tk + ".ramp") : p.duration;
        if (ch.ramp < 0.0) throw ConfigError(file, tk + ".ramp", "must be >= 0");
        if (v["profile"]) {
          const std::string pr = v["profile"].as<std::string>();
          if (pr == "smooth")
            ch.profile = Profile::kSmooth;
          else if (pr == "linear")
            ch.profile = Profile::kLinear;
          else
            throw ConfigError(file, tk + ".profile", "expected smooth or linear");
        }
        p.changes.push_back(ch);
      }
    }
    phases.push_back(std::move(p));
  }
  return phases;
}

// Damped least squares on the frame pose (configure time).
Eigen::VectorXd solve_ik(const dynamics::Model& m, Eigen::VectorXd q, int frame, const Eigen::Vector3d& p,
                         const Eigen::Matrix3d& R, const std::string& file) {
  dynamics::Data d(m);
  Eigen::MatrixXd J = Eigen::MatrixXd::Zero(6, m.nv);
  for (int it = 0; it < 500; ++it) {
    dynamics::compute_joint_jacobians(m, d, q);
    dynamics::update_frame_placements(m, d);
    const dynamics::SE3& X = d.oMf[static_cast<std::size_t>(frame)];
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = p - X.p;
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(R * X.R.transpose()));
    e.tail<3>() = aa.angle() * aa.axis();
    if (e.norm() < 1e-10) return q;
    dynamics::frame_jacobian(m, d, frame, J);
    const Eigen::MatrixXd JJt = J * J.transpose() + 1e-6 * Eigen::MatrixXd::Identity(6, 6);
    const Eigen::VectorXd dq = J.transpose() * JJt.ldlt().solve(e);
    q += dq;
    for (int j = 0; j < m.nq; ++j)
      q[j] = std::clamp(q[j], m.lower_position_limit[j] + 1e-3, m.upper_position_limit[j] - 1e-3);
  }
  throw ConfigError(file, "initial.ik", "inverse kinematics did not converge (target out of reach?)");
}

}  // namespace

double evaluate(const std::string& expression, const YAML::Node& parameters, const std::string& file,
                const std::string& key) {
  return Parser(expression, parameters, file, key).parse();
}

fs::path find_scenario(const std::string& name, const fs::path& configs_dir) {
  const fs::path direct(name);
  if (direct.extension() == ".yaml" && fs::exists(direct)) return direct;
  const fs::path shipped = configs_dir / "scenarios" / (name + ".yaml");
  if (fs::exists(shipped)) return shipped;
  std::string known;
  if (fs::is_directory(configs_dir / "scenarios"))
    for (const auto& e : fs::directory_iterator(configs_dir / "scenarios"))
      if (e.path().extension() == ".yaml") known += (known.empty() ? "" : ", ") + e.path().stem().string();
  throw ConfigError(name, "", "no such scenario (shipped: " + known + ")");
}

Scenario load_scenario(const fs::path& file, const std::vector<std::string>& overrides,
                       const fs::path& work_dir) {
  const std::string f = file.string();
  Scenario sc;
  sc.file = fs::absolute(file);
  sc.work_dir = work_dir;
  sc.root = load_yaml(file);
  YAML::Node& root = sc.root;
  if (!root.IsMap()) throw ConfigError(f, "", "a scenario is a YAML map");
  check_keys(root, f, "",
             {"name", "description", "plot", "duration", "parameters", "environment", "controller", "scene",
              "initial", "track_frame", "script", "metrics", "overrun_us", "daemon"});
  for (const std::string& o : overrides) {
    const auto eq = o.find('=');
    if (eq == std::string::npos || eq == 0) throw ConfigError(f, o, "--set expects key=value");
    const std::string key = o.substr(0, eq);
    const YAML::Node value = parse_value(o.substr(eq + 1), f, key);
    if (root["parameters"] && root["parameters"][key]) {
      root["parameters"][key] = value;
      continue;
    }
    set_path(root, key, value, false, f);
  }
  substitute(root, root["parameters"], f, "");

  sc.name = root["name"] ? root["name"].as<std::string>() : file.stem().string();
  sc.description = root["description"] ? root["description"].as<std::string>() : "";
  sc.plot = root["plot"] ? root["plot"].as<std::string>() : "generic";
  sc.duration = root["duration"] ? num(root["duration"], f, "duration") : 1.0;
  if (!(sc.duration > 0.0)) throw ConfigError(f, "duration", "must be > 0");
  sc.track_frame = root["track_frame"] ? root["track_frame"].as<std::string>() : "";
  if (root["overrun_us"]) sc.overrun_us = num(root["overrun_us"], f, "overrun_us");
  if (const YAML::Node dn = root["daemon"]) {
    check_keys(dn, f, "daemon", {"file"});
    if (!dn["file"]) throw ConfigError(f, "daemon.file", "missing");
    sc.daemon_template = absolute_from(sc.file, dn["file"].as<std::string>());
  }
  fs::create_directories(work_dir);

  // ---- controller config: the file, its `set:` overrides, the scenario's environment ----
  const YAML::Node cn = root["controller"];
  if (!cn || !cn["file"]) throw ConfigError(f, "controller.file", "missing");
  check_keys(cn, f, "controller", {"file", "set", "can_set"});
  const fs::path cfile = absolute_from(sc.file, cn["file"].as<std::string>());
  YAML::Node ctrl = load_yaml(cfile);
  apply_set(ctrl, cn["set"], f, "controller.set");
  if (ctrl["robot"] && ctrl["robot"]["urdf"])
    ctrl["robot"]["urdf"] = absolute_from(cfile, ctrl["robot"]["urdf"].as<std::string>());
  if (root["environment"])
    ctrl["environment"] = YAML::Clone(root["environment"]);
  else if (ctrl["environment"] && ctrl["environment"].IsScalar())
    ctrl["environment"] = absolute_from(cfile, ctrl["environment"].as<std::string>());
  sc.controller_file = work_dir / "controller.yaml";
  write_yaml(sc.controller_file, ctrl, "generated by ciid scenario from " + cfile.string());
  // Over CAN (`--can`): the same controller with `can_set` on top (how it takes the CAN-measured
  // state: docs/controller.md, "Measured state"). Validated here, as the other one.
  sc.controller_can_file = sc.controller_file;
  if (const YAML::Node cs = cn["can_set"]) {
    YAML::Node can = YAML::Clone(ctrl);
    apply_set(can, cs, f, "controller.can_set");
    sc.controller_can_file = work_dir / "controller_can.yaml";
    write_yaml(sc.controller_can_file, can,
               "generated by ciid scenario from " + cfile.string() + " (can_set)");
    (void)control::Controller::from_yaml(sc.controller_can_file.string());
  }
  const control::Controller c = control::Controller::from_yaml(sc.controller_file.string());
  const dynamics::Model& m = c.model();

  // ---- scene: inline, with the scenario's environment and the resolved initial state ----
  YAML::Node scene = YAML::Clone(root["scene"]);
  if (!scene || !scene.IsMap()) throw ConfigError(f, "scene", "missing (an inline ciid-sim scene)");
  if (scene["robot"] && scene["robot"]["urdf"])
    scene["robot"]["urdf"] = absolute_from(sc.file, scene["robot"]["urdf"].as<std::string>());
  if (root["environment"]) {
    scene.remove("environment_file");
    scene["environment"] = YAML::Clone(root["environment"]);
  }
  scene["duration"] = sc.duration;

  // Initial state: joints (a map by name), then optional IK of a frame pose (arm) or the robot
  // lowered/raised so its lowest contact candidate just touches (legged robot).
  Eigen::VectorXd q = dynamics::neutral_configuration(m);
  const YAML::Node init = root["initial"];
  if (init) {
    check_keys(init, f, "initial", {"joints", "base_position", "ik", "on_ground"});
    if (const YAML::Node js = init["joints"]) {
      for (const auto& kv : js) {
        const std::string jn = kv.first.as<std::string>();
        int idx = -1;
        for (std::size_t k = 0; k < m.joint_names.size(); ++k)
          if (m.joint_names[k] == jn) idx = static_cast<int>(k);
        if (idx < 0) throw ConfigError(f, "initial.joints." + jn, "no joint of that name");
        q[m.joint_q_offset() + idx] = num(kv.second, f, "initial.joints." + jn);
      }
    }
    if (init["base_position"]) {
      if (!m.floating_base) throw ConfigError(f, "initial.base_position", "the robot has a fixed base");
      q.head<3>() = vec3(init["base_position"], f, "initial.base_position");
    }
    if (const YAML::Node ik = init["ik"]) {
      check_keys(ik, f, "initial.ik", {"frame", "position", "rpy"});
      const int fr = dynamics::find_frame(m, ik["frame"].as<std::string>());
      if (fr < 0) throw ConfigError(f, "initial.ik.frame", "no such frame");
      q = solve_ik(m, q, fr, vec3(ik["position"], f, "initial.ik.position"),
                   rpy_matrix(vec3(ik["rpy"], f, "initial.ik.rpy")), f);
    }
    if (init["on_ground"] && init["on_ground"].as<bool>()) {
      if (!m.floating_base) throw ConfigError(f, "initial.on_ground", "needs a floating base");
      // Shift the base so the smallest contact gap is zero (feet resting on the ground).
      for (int it = 0; it < 3; ++it) {
        dynamics::Data d(m);
        dynamics::forward_kinematics(m, d, q);
        dynamics::update_frame_placements(m, d);
        contact::ContactModel wide = c.contact_model();
        contact::ContactSettings cs = wide.settings();
        cs.margin = 10.0;
        const contact::ContactModel cm(wide.shapes(), wide.environment(), cs, f);
        contact::ContactSet set = cm.make_set(m.nv);
        contact::detect_contacts(cm, d.oMf, set);
        if (set.size() == 0) throw ConfigError(f, "initial.on_ground", "no contact candidate found");
        double gmin = set[0].gap;
        for (int i = 1; i < set.size(); ++i) gmin = std::min(gmin, set[i].gap);
        q[2] -= gmin;
      }
    }
  }
  YAML::Node ri = scene["robot"]["initial"];
  if (!ri) ri = YAML::Node(YAML::NodeType::Map);
  if (m.floating_base) {
    ri["position"] = std::vector<double>{q[0], q[1], q[2]};
    ri["orientation_xyzw"] = std::vector<double>{q[3], q[4], q[5], q[6]};
  }
  YAML::Node jmap(YAML::NodeType::Map);
  for (std::size_t k = 0; k < m.joint_names.size(); ++k)
    jmap[m.joint_names[k]] = q[m.joint_q_offset() + static_cast<int>(k)];
  ri["joints"] = jmap;
  scene["robot"]["initial"] = ri;
  sc.scene_file = work_dir / "scene.yaml";
  write_yaml(sc.scene_file, scene, "generated by ciid scenario from " + sc.file.string());

  sc.phases = parse_script(root["script"], c, f);
  if (const YAML::Node ms = root["metrics"]) {
    if (!ms.IsMap()) throw ConfigError(f, "metrics", "expected a map name -> {min, max, ...}");
    for (const auto& kv : ms) {
      MetricSpec s;
      s.name = kv.first.as<std::string>();
      const std::string k = "metrics." + s.name;
      s.params = kv.second;
      if (!s.params.IsMap()) throw ConfigError(f, k, "expected a map");
      s.kind = s.params["kind"] ? s.params["kind"].as<std::string>() : s.name;
      if (s.params["min"]) s.min = num(s.params["min"], f, k + ".min");
      if (s.params["max"]) s.max = num(s.params["max"], f, k + ".max");
      sc.metrics.push_back(s);
    }
  }
  return sc;
}

}  // namespace ciid::scenario
