// Rigid-body algorithms in body coordinates (Featherstone's RNEA and CRBA), plus kinematics,
// Jacobians, centre of mass, energies and the configuration-space Lie group.
// Nothing here allocates: every buffer lives in Data, every temporary is fixed-size.
#include <cassert>
#include <cmath>

#include "ciid/dynamics/algorithms.hpp"

namespace ciid::dynamics {

namespace {

using std::size_t;

inline size_t u(int i) { return static_cast<size_t>(i); }

// Motion (v, ω) given in parent coordinates at the parent origin, expressed in the child frame,
// where pMc = (R, p) places the child in the parent.
inline Vector6d motion_to_child(const SE3& pMc, const Vector6d& m) {
  Vector6d r;
  const Vector3d w = m.tail<3>();
  r.head<3>().noalias() = pMc.R.transpose() * (m.head<3>() + w.cross(pMc.p));
  r.tail<3>().noalias() = pMc.R.transpose() * w;
  return r;
}

// Force (f, n) at the child origin in child coordinates, expressed in the parent at its origin.
inline Vector6d force_to_parent(const SE3& pMc, const Vector6d& f) {
  Vector6d r;
  r.head<3>().noalias() = pMc.R * f.head<3>();
  r.tail<3>().noalias() = pMc.R * f.tail<3>();
  r.tail<3>() += pMc.p.cross(r.head<3>());
  return r;
}

// Motion cross product  m × s  (spatial, linear first).
inline Vector6d cross_motion(const Vector6d& m, const Vector6d& s) {
  Vector6d r;
  const Vector3d v = m.head<3>(), w = m.tail<3>();
  r.head<3>() = w.cross(s.head<3>()) + v.cross(s.tail<3>());
  r.tail<3>() = w.cross(s.tail<3>());
  return r;
}

// Dual cross product  m ×* f.
inline Vector6d cross_force(const Vector6d& m, const Vector6d& f) {
  Vector6d r;
  const Vector3d v = m.head<3>(), w = m.tail<3>();
  r.head<3>() = w.cross(f.head<3>());
  r.tail<3>() = w.cross(f.tail<3>()) + v.cross(f.head<3>());
  return r;
}

// Spatial inertia times motion, about the body origin.
inline Vector6d inertia_times(const Inertia& I, const Vector6d& m) {
  Vector6d r;
  const Vector3d w = m.tail<3>();
  r.head<3>() = I.mass * (m.head<3>() + w.cross(I.com));
  r.tail<3>().noalias() = I.I_com * w;
  r.tail<3>() += I.com.cross(r.head<3>());
  return r;
}

inline CompositeInertia to_composite(const Inertia& I) {
  CompositeInertia c;
  c.mass = I.mass;
  c.h = I.mass * I.com;
  c.I = I.I_com + I.mass * (I.com.squaredNorm() * Matrix3d::Identity() - I.com * I.com.transpose());
  return c;
}

// Y * m about the origin: f = m v + ω × h, n = I ω + h × v.
inline Vector6d inertia_times(const CompositeInertia& Y, const Vector6d& m) {
  Vector6d r;
  const Vector3d v = m.head<3>(), w = m.tail<3>();
  r.head<3>() = Y.mass * v + w.cross(Y.h);
  r.tail<3>().noalias() = Y.I * w;
  r.tail<3>() += Y.h.cross(v);
  return r;
}

// acc += Y expressed in the parent frame, where pMc = (R, p) places Y's frame in the parent:
// h' = R h + m p,  I' = R I Rᵀ + m(|p|² 1 − p pᵀ) + 2(p·Rh) 1 − p (Rh)ᵀ − (Rh) pᵀ.
inline void add_to_parent(const SE3& pMc, const CompositeInertia& Y, CompositeInertia& acc) {
  const Vector3d rh = pMc.R * Y.h;
  const Vector3d& p = pMc.p;
  Matrix3d RI;
  RI.noalias() = pMc.R * Y.I;
  acc.I.noalias() += RI * pMc.R.transpose();
  const double d = Y.mass * p.squaredNorm() + 2.0 * p.dot(rh);
  acc.I.diagonal().array() += d;
  acc.I.noalias() -= Y.mass * p * p.transpose() + p * rh.transpose() + rh * p.transpose();
  acc.h += rh + Y.mass * p;
  acc.mass += Y.mass;
}

// Rotation by angle about a unit axis (Rodrigues).
inline Matrix3d axis_rotation(const Vector3d& k, double angle) {
  const double s = std::sin(angle), c = std::cos(angle), t = 1.0 - c;
  Matrix3d r;
  r(0, 0) = c + t * k.x() * k.x();
  r(1, 1) = c + t * k.y() * k.y();
  r(2, 2) = c + t * k.z() * k.z();
  const double xy = t * k.x() * k.y(), xz = t * k.x() * k.z(), yz = t * k.y() * k.z();
  r(0, 1) = xy - s * k.z();
  r(1, 0) = xy + s * k.z();
  r(0, 2) = xz + s * k.y();
  r(2, 0) = xz - s * k.y();
  r(1, 2) = yz - s * k.x();
  r(2, 1) = yz + s * k.x();
  return r;
}

inline Eigen::Quaterniond base_quaternion(const ConstVecRef& q) {
  // Stored x, y, z, w; normalized here so a slightly drifted q still gives a rotation.
  Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
  quat.normalize();
  return quat;
}

// Joint motion subspace column of a 1-DoF joint, in body axes, times a scalar.
inline Vector6d joint_motion(const Joint& j, double s) {
  Vector6d m;
  if (j.type == JointType::Prismatic) {
    m.head<3>() = j.axis * s;
    m.tail<3>().setZero();
  } else {
    m.head<3>().setZero();
    m.tail<3>() = j.axis * s;
  }
  return m;
}

// Sᵀ f for a 1-DoF joint.
inline double joint_force(const Joint& j, const Vector6d& f) {
  return j.type == JointType::Prismatic ? j.axis.dot(f.head<3>()) : j.axis.dot(f.tail<3>());
}

inline void joint_placement(const Joint& j, const ConstVecRef& q, SE3& out) {
  switch (j.type) {
    case JointType::Revolute:
    case JointType::Continuous: {
      const double angle = q[j.idx_q];
      const Matrix3d& R0 = j.placement.R;
      // Axes along a coordinate axis (nearly all URDFs) mix only two columns of R0.
      int k = -1;
      double sign = 1.0;
      for (int i = 0; i < 3; ++i)
        if (std::abs(j.axis[i]) == 1.0) {
          k = i;
          sign = j.axis[i];
        }
      if (k >= 0) {
        // Same argument for sin and cos so the compiler fuses them into one sincos call.
        const double s = sign * std::sin(angle), c = std::cos(angle);
        const int a = (k + 1) % 3, b = (k + 2) % 3;
        // Rot about e_k: e_a -> c e_a + s e_b, e_b -> −s e_a + c e_b.
        out.R.col(k) = R0.col(k);
        out.R.col(a) = c * R0.col(a) + s * R0.col(b);
        out.R.col(b) = c * R0.col(b) - s * R0.col(a);
      } else {
        out.R.noalias() = R0 * axis_rotation(j.axis, angle);
      }
      out.p = j.placement.p;
      break;
    }
    case JointType::Prismatic:
      out.R = j.placement.R;
      out.p.noalias() = j.placement.p + j.placement.R * (j.axis * q[j.idx_q]);
      break;
    case JointType::FreeFlyer:
      out.R = base_quaternion(q).toRotationMatrix();
      out.p = q.segment<3>(j.idx_q);
      break;
    case JointType::Fixed:
      out = j.placement;
      break;
  }
}

inline void check_sizes([[maybe_unused]] const Model& model, [[maybe_unused]] const Data& data) {
  assert(data.nbodies == model.nbodies() && data.nv == model.nv && data.nq == model.nq &&
         data.nframes == model.nframes() && "Data was built for another Model");
}

// Positions only: liMi and oMb.
void kinematics_positions(const Model& model, Data& data, const ConstVecRef& q) {
  check_sizes(model, data);
  assert(q.size() == model.nq);
  data.oMb[0] = SE3::Identity();
  for (int i = 1; i < model.nbodies(); ++i) {
    const Body& b = model.bodies[u(i)];
    joint_placement(b.joint, q, data.liMi[u(i)]);
    const SE3& oMp = data.oMb[u(b.parent)];
    const SE3& lMi = data.liMi[u(i)];
    data.oMb[u(i)].R.noalias() = oMp.R * lMi.R;
    data.oMb[u(i)].p.noalias() = oMp.R * lMi.p;
    data.oMb[u(i)].p += oMp.p;
  }
}

// Body velocity contribution of body i's own joint, in body axes.
inline Vector6d own_joint_velocity(const Joint& j, const ConstVecRef& v) {
  if (j.type == JointType::FreeFlyer) return v.segment<6>(j.idx_v);
  return joint_motion(j, v[j.idx_v]);
}

inline Vector3d gravity_free(const Model& model) { return model.gravity; }

// Spatial velocity of a body point at body-axes offset r: (v + ω×r, ω) rotated to world.
inline Vector6d body_point_velocity_world(const SE3& oMb, const Vector6d& vb, const Vector3d& r) {
  Vector6d out;
  const Vector3d w = vb.tail<3>();
  out.head<3>().noalias() = oMb.R * (vb.head<3>() + w.cross(r));
  out.tail<3>().noalias() = oMb.R * w;
  return out;
}

inline Vector6d body_point_acc_world(const SE3& oMb, const Vector6d& vb, const Vector6d& ab,
                                     const Vector3d& r) {
  Vector6d out;
  const Vector3d w = vb.tail<3>();
  const Vector3d vp = vb.head<3>() + w.cross(r);
  out.head<3>().noalias() = oMb.R * (ab.head<3>() + ab.tail<3>().cross(r) + w.cross(vp));
  out.tail<3>().noalias() = oMb.R * ab.tail<3>();
  return out;
}

// exp of a body twist (v, ω) in SE(3): returns the relative placement.
void se3_exp(const Vector3d& v, const Vector3d& w, Eigen::Quaterniond& dq, Vector3d& dp) {
  const double th2 = w.squaredNorm();
  const double th = std::sqrt(th2);
  double a, b;  // V = I + a [ω]× + b [ω]×²
  if (th < 1e-4) {
    // Taylor: (1−cos θ)/θ² and (θ − sin θ)/θ³, accurate far past double precision here.
    a = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
    b = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0;
  } else {
    a = (1.0 - std::cos(th)) / th2;
    b = (th - std::sin(th)) / (th2 * th);
  }
  const Vector3d wv = w.cross(v);
  dp = v + a * wv + b * w.cross(wv);
  const double half = 0.5 * th;
  const double s = th < 1e-8 ? 0.5 - th2 / 48.0 : std::sin(half) / th;  // sin(θ/2)/θ
  dq.w() = std::cos(half);
  dq.vec() = s * w;
}

// data.J from data.oMb: each v column as a world motion at the world origin.
void world_joint_columns(const Model& model, Data& data) {
  for (int i = 1; i < model.nbodies(); ++i) {
    const Joint& j = model.bodies[u(i)].joint;
    const SE3& oMi = data.oMb[u(i)];
    if (j.type == JointType::FreeFlyer) {
      // Body twist (v_b, ω_b) -> world motion at the world origin: (R v_b + p × R ω_b, R ω_b).
      const Matrix3d px = skew(oMi.p);
      data.J.block<3, 3>(0, j.idx_v) = oMi.R;
      data.J.block<3, 3>(3, j.idx_v).setZero();
      data.J.block<3, 3>(0, j.idx_v + 3).noalias() = px * oMi.R;
      data.J.block<3, 3>(3, j.idx_v + 3) = oMi.R;
    } else {
      const Vector3d ax = oMi.R * j.axis;
      if (j.type == JointType::Prismatic) {
        data.J.col(j.idx_v).head<3>() = ax;
        data.J.col(j.idx_v).tail<3>().setZero();
      } else {
        data.J.col(j.idx_v).head<3>() = oMi.p.cross(ax);
        data.J.col(j.idx_v).tail<3>() = ax;
      }
    }
  }
}

}  // namespace

void forward_kinematics(const Model& model, Data& data, const ConstVecRef& q) {
  kinematics_positions(model, data, q);
}

void forward_kinematics(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v) {
  kinematics_positions(model, data, q);
  assert(v.size() == model.nv);
  data.v[0].setZero();
  for (int i = 1; i < model.nbodies(); ++i) {
    const Body& b = model.bodies[u(i)];
    data.v[u(i)] = motion_to_child(data.liMi[u(i)], data.v[u(b.parent)]) + own_joint_velocity(b.joint, v);
  }
}

void forward_kinematics(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v,
                        const ConstVecRef& a) {
  kinematics_positions(model, data, q);
  assert(v.size() == model.nv && a.size() == model.nv);
  data.v[0].setZero();
  data.a[0].setZero();
  for (int i = 1; i < model.nbodies(); ++i) {
    const Body& b = model.bodies[u(i)];
    const Vector6d vj = own_joint_velocity(b.joint, v);
    data.v[u(i)] = motion_to_child(data.liMi[u(i)], data.v[u(b.parent)]) + vj;
    data.a[u(i)] = motion_to_child(data.liMi[u(i)], data.a[u(b.parent)]) + own_joint_velocity(b.joint, a) +
                   cross_motion(data.v[u(i)], vj);
  }
}

void update_frame_placements(const Model& model, Data& data) {
  for (int f = 0; f < model.nframes(); ++f) data.oMf[u(f)] = frame_placement(model, data, f);
}

SE3 frame_placement(const Model& model, const Data& data, FrameIndex frame) {
  const Frame& fr = model.frames[u(frame)];
  return data.oMb[u(fr.body)] * fr.placement;
}

Vector6d frame_velocity(const Model& model, const Data& data, FrameIndex frame) {
  const Frame& fr = model.frames[u(frame)];
  return body_point_velocity_world(data.oMb[u(fr.body)], data.v[u(fr.body)], fr.placement.p);
}

Vector6d frame_classical_acceleration(const Model& model, const Data& data, FrameIndex frame) {
  const Frame& fr = model.frames[u(frame)];
  return body_point_acc_world(data.oMb[u(fr.body)], data.v[u(fr.body)], data.a[u(fr.body)], fr.placement.p);
}

Vector6d point_velocity(const Model&, const Data& data, BodyIndex body, const Vector3d& p_world) {
  const SE3& oMb = data.oMb[u(body)];
  return body_point_velocity_world(oMb, data.v[u(body)], oMb.act_inv(p_world));
}

Vector6d point_classical_acceleration(const Model&, const Data& data, BodyIndex body,
                                      const Vector3d& p_world) {
  const SE3& oMb = data.oMb[u(body)];
  return body_point_acc_world(oMb, data.v[u(body)], data.a[u(body)], oMb.act_inv(p_world));
}

void compute_joint_jacobians(const Model& model, Data& data, const ConstVecRef& q) {
  kinematics_positions(model, data, q);
  world_joint_columns(model, data);
}

void point_jacobian(const Model& model, const Data& data, BodyIndex body, const Vector3d& p_world, J6Ref J) {
  assert(J.cols() == model.nv);
  J.setZero();
  for (BodyIndex b = body; b > 0; b = model.bodies[u(b)].parent) {
    const Joint& j = model.bodies[u(b)].joint;
    for (int k = j.idx_v; k < j.idx_v + j.nv; ++k) {
      const auto col = data.J.col(k);
      J.col(k).head<3>() = col.head<3>() + col.tail<3>().cross(p_world);
      J.col(k).tail<3>() = col.tail<3>();
    }
  }
}

void frame_jacobian(const Model& model, const Data& data, FrameIndex frame, J6Ref J) {
  const Frame& fr = model.frames[u(frame)];
  point_jacobian(model, data, fr.body, data.oMb[u(fr.body)].act(fr.placement.p), J);
}

const Eigen::VectorXd& rnea(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v,
                            const ConstVecRef& a) {
  kinematics_positions(model, data, q);
  assert(v.size() == model.nv && a.size() == model.nv);
  data.v[0].setZero();
  // Gravity enters as an upward acceleration of the world (Featherstone's trick).
  data.a_gf[0].head<3>() = -gravity_free(model);
  data.a_gf[0].tail<3>().setZero();
  const int n = model.nbodies();
  for (int i = 1; i < n; ++i) {
    const Body& b = model.bodies[u(i)];
    const SE3& X = data.liMi[u(i)];
    const Vector6d vj = own_joint_velocity(b.joint, v);
    data.v[u(i)] = motion_to_child(X, data.v[u(b.parent)]) + vj;
    data.a_gf[u(i)] = motion_to_child(X, data.a_gf[u(b.parent)]) + own_joint_velocity(b.joint, a) +
                      cross_motion(data.v[u(i)], vj);
    data.f[u(i)] = inertia_times(b.inertia, data.a_gf[u(i)]) +
                   cross_force(data.v[u(i)], inertia_times(b.inertia, data.v[u(i)]));
  }
  for (int i = n - 1; i >= 1; --i) {
    const Body& b = model.bodies[u(i)];
    if (b.joint.type == JointType::FreeFlyer)
      data.tau.segment<6>(b.joint.idx_v) = data.f[u(i)];
    else
      data.tau[b.joint.idx_v] = joint_force(b.joint, data.f[u(i)]);
    if (b.parent > 0) data.f[u(b.parent)] += force_to_parent(data.liMi[u(i)], data.f[u(i)]);
  }
  return data.tau;
}

const Eigen::VectorXd& nonlinear_effects(const Model& model, Data& data, const ConstVecRef& q,
                                         const ConstVecRef& v) {
  rnea(model, data, q, v, data.zero_v);
  data.nle = data.tau;
  return data.nle;
}

const Eigen::VectorXd& generalized_gravity(const Model& model, Data& data, const ConstVecRef& q) {
  rnea(model, data, q, data.zero_v, data.zero_v);
  data.g = data.tau;
  return data.g;
}

const Eigen::MatrixXd& crba(const Model& model, Data& data, const ConstVecRef& q) {
  // CRBA in world coordinates (as Pinocchio does): with every joint column S_k and every composite
  // inertia Y_i expressed at the world origin, M(j, k) = S_jᵀ (Y_i S_k) for k on body i and j on i
  // or an ancestor — one 6-vector dot product per entry instead of a force transform per ancestor.
  kinematics_positions(model, data, q);
  world_joint_columns(model, data);
  const int n = model.nbodies();
  for (int i = 1; i < n; ++i) {
    CompositeInertia& Y = data.Ycrb[u(i)];
    Y = CompositeInertia{};
    add_to_parent(data.oMb[u(i)], to_composite(model.bodies[u(i)].inertia), Y);
  }
  for (int i = n - 1; i >= 1; --i) {
    const int p = model.bodies[u(i)].parent;
    if (p <= 0) continue;
    CompositeInertia& Yp = data.Ycrb[u(p)];
    const CompositeInertia& Y = data.Ycrb[u(i)];
    Yp.mass += Y.mass;
    Yp.h += Y.h;
    Yp.I += Y.I;
  }
  Eigen::MatrixXd& M = data.M;
  for (int i = 1; i < n; ++i) {
    const Joint& ji = model.bodies[u(i)].joint;
    for (int k = ji.idx_v; k < ji.idx_v + ji.nv; ++k) {
      const Vector6d F = inertia_times(data.Ycrb[u(i)], data.J.col(k));
      // Own body: the whole block (free-flyer), then the ancestors' columns.
      for (int jdx = ji.idx_v; jdx <= k; ++jdx) {
        const double m = data.J.col(jdx).dot(F);
        M(jdx, k) = m;
        M(k, jdx) = m;
      }
      for (int b = model.bodies[u(i)].parent; b > 0; b = model.bodies[u(b)].parent) {
        const Joint& jb = model.bodies[u(b)].joint;
        for (int jdx = jb.idx_v; jdx < jb.idx_v + jb.nv; ++jdx) {
          const double m = data.J.col(jdx).dot(F);
          M(jdx, k) = m;
          M(k, jdx) = m;
        }
      }
    }
  }
  // Entries between bodies on different branches are structurally zero (set when Data was built).
  return M;
}

const Vector3d& center_of_mass(const Model& model, Data& data, const ConstVecRef& q) {
  kinematics_positions(model, data, q);
  Vector3d mc = Vector3d::Zero();
  for (int i = 1; i < model.nbodies(); ++i) {
    const Inertia& I = model.bodies[u(i)].inertia;
    mc += I.mass * data.oMb[u(i)].act(I.com);
  }
  data.com = data.mass > 0.0 ? Vector3d(mc / data.mass) : Vector3d::Zero();
  return data.com;
}

const Matrix3Xd& com_jacobian(const Model& model, Data& data, const ConstVecRef& q) {
  compute_joint_jacobians(model, data, q);
  const int n = model.nbodies();
  for (int i = 0; i < n; ++i) {
    data.sub_mass[u(i)] = 0.0;
    data.sub_mc[u(i)].setZero();
  }
  for (int i = n - 1; i >= 1; --i) {
    const Inertia& I = model.bodies[u(i)].inertia;
    data.sub_mass[u(i)] += I.mass;
    data.sub_mc[u(i)] += I.mass * data.oMb[u(i)].act(I.com);
    const int p = model.bodies[u(i)].parent;
    data.sub_mass[u(p)] += data.sub_mass[u(i)];
    data.sub_mc[u(p)] += data.sub_mc[u(i)];
  }
  const double inv_m = data.mass > 0.0 ? 1.0 / data.mass : 0.0;
  data.com = data.sub_mc[0] * inv_m;
  for (int i = 1; i < n; ++i) {
    const Joint& j = model.bodies[u(i)].joint;
    for (int k = j.idx_v; k < j.idx_v + j.nv; ++k) {
      // Velocity of the subtree's mass-weighted centre: m v_O + ω × (m c).
      const auto col = data.J.col(k);
      data.Jcom.col(k) =
          (data.sub_mass[u(i)] * col.head<3>() + col.tail<3>().cross(data.sub_mc[u(i)])) * inv_m;
    }
  }
  return data.Jcom;
}

const Matrix3Xd& centroidal_angular_momentum_matrix(const Model& model, Data& data, const ConstVecRef& q) {
  compute_joint_jacobians(model, data, q);
  return centroidal_angular_momentum_matrix(model, data);
}

const Matrix3Xd& centroidal_angular_momentum_matrix(const Model& model, Data& data) {
  const int n = model.nbodies();
  // Subtree inertias in world axes about the world origin, where data.J's columns are expressed:
  // a column's momentum is then Ysub * S, with no transform per column.
  for (int i = 0; i < n; ++i) data.Ysub[u(i)] = CompositeInertia{};
  for (int i = n - 1; i >= 1; --i) {
    add_to_parent(data.oMb[u(i)], to_composite(model.bodies[u(i)].inertia), data.Ysub[u(i)]);
    const int p = model.bodies[u(i)].parent;
    if (p >= 1) {
      CompositeInertia& Yp = data.Ysub[u(p)];
      Yp.mass += data.Ysub[u(i)].mass;
      Yp.h += data.Ysub[u(i)].h;
      Yp.I += data.Ysub[u(i)].I;
    }
  }
  // The moving bodies' centre: the subtrees of the root's children.
  Vector3d mc = Vector3d::Zero();
  for (int i = 1; i < n; ++i)
    if (model.bodies[u(i)].parent == 0) mc += data.Ysub[u(i)].h;
  data.com = data.mass > 0.0 ? Vector3d(mc / data.mass) : Vector3d::Zero();
  for (int i = 1; i < n; ++i) {
    const Joint& j = model.bodies[u(i)].joint;
    for (int k = j.idx_v; k < j.idx_v + j.nv; ++k) {
      // (linear momentum, angular momentum about the origin) of the subtree moved by column k,
      // then about the centre of mass: L_G = L_O − c × p.
      const Vector6d h = inertia_times(data.Ysub[u(i)], data.J.col(k));
      data.Ag.col(k) = h.tail<3>() - data.com.cross(h.head<3>());
    }
  }
  return data.Ag;
}

Vector3d centroidal_angular_momentum_drift(const Model& model, const Data& data) {
  // dh/dt of each body at zero generalized acceleration is its Newton–Euler force I a + v ×* I v
  // (body axes, a = the drift acceleration); summed at the world origin, then about the centre.
  Vector6d hdot = Vector6d::Zero();
  for (int i = 1; i < model.nbodies(); ++i) {
    const Inertia& I = model.bodies[u(i)].inertia;
    const Vector6d& v = data.v[u(i)];
    const Vector6d f = inertia_times(I, data.a[u(i)]) + cross_force(v, inertia_times(I, v));
    hdot += force_to_parent(data.oMb[u(i)], f);
  }
  return hdot.tail<3>() - data.com.cross(hdot.head<3>());
}

double kinetic_energy(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v) {
  forward_kinematics(model, data, q, v);
  double e = 0.0;
  for (int i = 1; i < model.nbodies(); ++i)
    e += data.v[u(i)].dot(inertia_times(model.bodies[u(i)].inertia, data.v[u(i)]));
  data.kinetic_energy = 0.5 * e;
  return data.kinetic_energy;
}

double potential_energy(const Model& model, Data& data, const ConstVecRef& q) {
  kinematics_positions(model, data, q);
  double e = 0.0;
  for (int i = 1; i < model.nbodies(); ++i) {
    const Inertia& I = model.bodies[u(i)].inertia;
    e -= I.mass * model.gravity.dot(data.oMb[u(i)].act(I.com));
  }
  data.potential_energy = e;
  return e;
}

void integrate(const Model& model, const ConstVecRef& q, const ConstVecRef& v, double dt, VecRef q_out) {
  assert(q.size() == model.nq && v.size() == model.nv && q_out.size() == model.nq);
  int q0 = 0, v0 = 0;
  if (model.floating_base) {
    const Eigen::Quaterniond quat = base_quaternion(q);
    Eigen::Quaterniond dq;
    Vector3d dp;
    se3_exp(v.segment<3>(0) * dt, v.segment<3>(3) * dt, dq, dp);
    const Vector3d p = q.segment<3>(0) + quat * dp;
    Eigen::Quaterniond qn = quat * dq;
    qn.normalize();
    q_out.segment<3>(0) = p;
    q_out[3] = qn.x();
    q_out[4] = qn.y();
    q_out[5] = qn.z();
    q_out[6] = qn.w();
    q0 = 7;
    v0 = 6;
  }
  const int n = model.nq - q0;
  q_out.segment(q0, n) = q.segment(q0, n) + dt * v.segment(v0, n);
}

void difference(const Model& model, const ConstVecRef& q0, const ConstVecRef& q1, VecRef dv) {
  assert(q0.size() == model.nq && q1.size() == model.nq && dv.size() == model.nv);
  int qo = 0, vo = 0;
  if (model.floating_base) {
    const Eigen::Quaterniond a = base_quaternion(q0), b = base_quaternion(q1);
    Eigen::Quaterniond r = a.conjugate() * b;
    if (r.w() < 0.0) r.coeffs() = -r.coeffs();  // shortest rotation
    const Vector3d p = a.conjugate() * (q1.segment<3>(0) - q0.segment<3>(0));
    // log of the rotation
    const double sn = r.vec().norm();
    const double th = 2.0 * std::atan2(sn, r.w());
    const Vector3d w = sn < 1e-12 ? Vector3d(2.0 * r.vec() / r.w()) : Vector3d(r.vec() * (th / sn));
    // V⁻¹ = I − ½[ω]× + c [ω]×², c = (1 − θ sin θ / (2(1 − cos θ))) / θ²
    const double th2 = w.squaredNorm();
    double c;
    if (th2 < 1e-8)
      c = 1.0 / 12.0 + th2 / 720.0;
    else {
      const double t = std::sqrt(th2);
      c = (1.0 - t * std::sin(t) / (2.0 * (1.0 - std::cos(t)))) / th2;
    }
    const Vector3d wp = w.cross(p);
    dv.segment<3>(0) = p - 0.5 * wp + c * w.cross(wp);
    dv.segment<3>(3) = w;
    qo = 7;
    vo = 6;
  }
  const int n = model.nq - qo;
  dv.segment(vo, n) = q1.segment(qo, n) - q0.segment(qo, n);
}

void normalize_configuration(const Model& model, VecRef q) {
  if (model.floating_base) q.segment<4>(3).normalize();
}

}  // namespace ciid::dynamics
