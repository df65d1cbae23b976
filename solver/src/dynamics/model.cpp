// Spatial helpers, Model look-ups and Data construction.
#include "ciid/common/config_error.hpp"
#include "ciid/dynamics/data.hpp"

namespace ciid::dynamics {

namespace {
// |d|² 1 − d dᵀ: the parallel-axis term for a unit mass at offset d.
Matrix3d parallel_axis(const Vector3d& d) {
  return d.squaredNorm() * Matrix3d::Identity() - d * d.transpose();
}
}  // namespace

Matrix6d Inertia::matrix() const {
  // About the frame origin: f = m v − m [c]× ω,  n = m [c]× v + (I_c + m S(c)) ω.
  Matrix6d y;
  const Matrix3d c = skew(com);
  y.topLeftCorner<3, 3>() = mass * Matrix3d::Identity();
  y.topRightCorner<3, 3>() = -mass * c;
  y.bottomLeftCorner<3, 3>() = mass * c;
  y.bottomRightCorner<3, 3>() = I_com + mass * parallel_axis(com);
  return y;
}

Inertia Inertia::operator+(const Inertia& o) const {
  Inertia r;
  r.mass = mass + o.mass;
  // Massless parts contribute nothing; a zero total keeps the origin as a harmless centre.
  if (r.mass > 0.0) r.com = (mass * com + o.mass * o.com) / r.mass;
  r.I_com = I_com + o.I_com + mass * parallel_axis(com - r.com) + o.mass * parallel_axis(o.com - r.com);
  return r;
}

Inertia Inertia::transformed(const SE3& aMb) const {
  Inertia r;
  r.mass = mass;
  r.com = aMb.act(com);
  r.I_com.noalias() = aMb.R * I_com * aMb.R.transpose();
  return r;
}

double Model::total_mass() const {
  double m = 0.0;
  for (std::size_t i = 1; i < bodies.size(); ++i) m += bodies[i].inertia.mass;
  return m;
}

FrameIndex find_frame(const Model& model, const std::string& name) {
  for (int i = 0; i < model.nframes(); ++i)
    if (model.frames[static_cast<std::size_t>(i)].name == name) return i;
  return -1;
}

FrameIndex frame_index(const Model& model, const std::string& name) {
  const FrameIndex f = find_frame(model, name);
  if (f < 0)
    throw ConfigError(model.source_file, "frame",
                      "no link named '" + name + "' in robot '" + model.name + "'");
  return f;
}

BodyIndex find_joint(const Model& model, const std::string& name) {
  for (int i = 1; i < model.nbodies(); ++i)
    if (model.bodies[static_cast<std::size_t>(i)].joint.name == name) return i;
  return -1;
}

Eigen::VectorXd neutral_configuration(const Model& model) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(model.nq);
  if (model.floating_base) q[6] = 1.0;  // quaternion (x, y, z, w) = identity
  return q;
}

Data::Data(const Model& model)
    : oMb(model.bodies.size()),
      liMi(model.bodies.size()),
      v(model.bodies.size(), Vector6d::Zero()),
      a(model.bodies.size(), Vector6d::Zero()),
      oMf(model.frames.size()),
      J(Matrix6Xd::Zero(6, model.nv)),
      tau(Eigen::VectorXd::Zero(model.nv)),
      nle(Eigen::VectorXd::Zero(model.nv)),
      g(Eigen::VectorXd::Zero(model.nv)),
      M(Eigen::MatrixXd::Zero(model.nv, model.nv)),
      Jcom(Matrix3Xd::Zero(3, model.nv)),
      Ag(Matrix3Xd::Zero(3, model.nv)),
      mass(model.total_mass()),
      a_gf(model.bodies.size(), Vector6d::Zero()),
      f(model.bodies.size(), Vector6d::Zero()),
      Ycrb(model.bodies.size()),
      Ysub(model.bodies.size()),
      sub_mc(model.bodies.size(), Vector3d::Zero()),
      sub_mass(model.bodies.size(), 0.0),
      zero_v(Eigen::VectorXd::Zero(model.nv)),
      F6(Matrix6d::Zero()),
      nq(model.nq),
      nv(model.nv),
      nbodies(model.nbodies()),
      nframes(model.nframes()) {}

}  // namespace ciid::dynamics
