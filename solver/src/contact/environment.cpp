#include "ciid/contact/environment.hpp"

#include <cmath>
#include <set>

#include "ciid/common/yaml_read.hpp"

namespace ciid::contact {

using detail::check_keys;
using detail::index_key;
using detail::join_key;
using detail::read_double;
using detail::read_string;
using detail::read_vec3;
using detail::require;

Eigen::Matrix3d basis_from_normal(const Eigen::Vector3d& n) {
  // Frisvad's basis: smooth in n everywhere except at n = -z (a sign-branching variant would jump
  // wherever n.z changes sign, which a normal sweeping over a sphere crosses).
  Eigen::Vector3d t1;
  if (n.z() < -1.0 + 1e-9) {
    t1 = Eigen::Vector3d(0.0, -1.0, 0.0);
  } else {
    const double a = 1.0 / (1.0 + n.z());
    t1 = Eigen::Vector3d(1.0 - n.x() * n.x() * a, -n.x() * n.y() * a, -n.x());
  }
  // Re-orthonormalise: near -z the formula loses digits.
  t1 = (t1 - t1.dot(n) * n).normalized();
  Eigen::Matrix3d r;
  r.col(0) = t1;
  r.col(1) = n.cross(t1);
  r.col(2) = n;
  return r;
}

int Environment::find(const std::string& name) const {
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].name == name) return static_cast<int>(i);
  return -1;
}

namespace {

Eigen::Matrix3d rpy_to_matrix(const Eigen::Vector3d& rpy) {
  // URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll).
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

double read_mu(const YAML::Node& o, const std::string& file, const std::string& key) {
  const double mu = read_double(require(o, file, key, "mu"), file, join_key(key, "mu"));
  if (mu < 0.0) throw ConfigError(file, join_key(key, "mu"), "friction coefficient must be >= 0");
  return mu;
}

}  // namespace

Environment parse_environment(const YAML::Node& root, const std::string& file, const std::string& prefix) {
  check_keys(root, file, prefix, {"objects"});
  const YAML::Node list = require(root, file, prefix, "objects");
  const std::string list_key = join_key(prefix, "objects");
  if (!list.IsSequence()) throw ConfigError(file, list_key, "expected a list of objects");
  Environment env;
  std::set<std::string> names;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const YAML::Node o = list[i];
    const std::string key = index_key(list_key, i);
    if (!o.IsMap()) throw ConfigError(file, key, "expected a map");
    EnvObject obj;
    obj.name = read_string(require(o, file, key, "name"), file, join_key(key, "name"));
    if (!names.insert(obj.name).second)
      throw ConfigError(file, join_key(key, "name"), "duplicate object name '" + obj.name + "'");
    const std::string type = read_string(require(o, file, key, "type"), file, join_key(key, "type"));
    obj.mu = read_mu(o, file, key);
    if (type == "plane") {
      check_keys(o, file, key, {"name", "type", "mu", "point", "normal"});
      const Eigen::Vector3d p = read_vec3(require(o, file, key, "point"), file, join_key(key, "point"));
      Eigen::Vector3d n = read_vec3(require(o, file, key, "normal"), file, join_key(key, "normal"));
      if (n.norm() < 1e-9) throw ConfigError(file, join_key(key, "normal"), "normal must not be zero");
      n.normalize();
      obj.kind = ObjectKind::kPlane;
      obj.pose.linear() = basis_from_normal(n);
      obj.pose.translation() = p;
    } else if (type == "box" || type == "sphere") {
      const bool box = type == "box";
      if (box)
        check_keys(o, file, key, {"name", "type", "mu", "position", "rpy", "size"});
      else
        check_keys(o, file, key, {"name", "type", "mu", "position", "rpy", "radius"});
      obj.pose.translation() = read_vec3(require(o, file, key, "position"), file, join_key(key, "position"));
      if (o["rpy"]) obj.pose.linear() = rpy_to_matrix(read_vec3(o["rpy"], file, join_key(key, "rpy")));
      if (box) {
        obj.kind = ObjectKind::kBox;
        const Eigen::Vector3d size = read_vec3(require(o, file, key, "size"), file, join_key(key, "size"));
        if ((size.array() <= 0.0).any())
          throw ConfigError(file, join_key(key, "size"), "box sizes (full extents) must be > 0");
        obj.half_extents = 0.5 * size;
      } else {
        obj.kind = ObjectKind::kSphere;
        obj.radius = read_double(require(o, file, key, "radius"), file, join_key(key, "radius"));
        if (obj.radius <= 0.0) throw ConfigError(file, join_key(key, "radius"), "radius must be > 0");
      }
    } else {
      throw ConfigError(file, join_key(key, "type"),
                        "unknown object type '" + type + "' (plane, box or sphere)");
    }
    env.objects.push_back(std::move(obj));
  }
  return env;
}

Environment load_environment(const std::string& path) {
  return parse_environment(detail::load_yaml_file(path), path);
}

}  // namespace ciid::contact
