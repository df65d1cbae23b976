#pragma once
// Rigid-body algorithms, Pinocchio-style free functions on a constant Model and a Data workspace.
// All of them are REAL-TIME SAFE (no allocation, no lock, no exception) unless marked otherwise.
// Argument sizes (q: nq, v/a: nv, J: 6 x nv) and the Data/Model pairing are checked with assert()
// only: a mismatch is a programming error. Pass Eigen vectors (or contiguous blocks); an arbitrary
// expression may make Eigen build a temporary, which allocates.
// Conventions: see model.hpp.
#include "ciid/dynamics/data.hpp"

namespace ciid::dynamics {

using ConstVecRef = Eigen::Ref<const Eigen::VectorXd>;
using VecRef = Eigen::Ref<Eigen::VectorXd>;
using J6Ref = Eigen::Ref<Matrix6Xd>;
using J3Ref = Eigen::Ref<Matrix3Xd>;

// ---------------- kinematics ----------------
// Writes data.liMi, data.oMb.
void forward_kinematics(const Model& model, Data& data, const ConstVecRef& q);
// Also data.v.
void forward_kinematics(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v);
// Also data.a. With a = 0 the frame/point classical accelerations below are the drift J̇·v.
void forward_kinematics(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v,
                        const ConstVecRef& a);

// data.oMf for every frame, from data.oMb (after forward_kinematics).
void update_frame_placements(const Model& model, Data& data);
// World placement of one frame from data.oMb (after forward_kinematics).
SE3 frame_placement(const Model& model, const Data& data, FrameIndex frame);

// Velocity of a frame (after forward_kinematics(q, v)): (velocity of its origin, angular
// velocity), both in world axes (LOCAL_WORLD_ALIGNED).
Vector6d frame_velocity(const Model& model, const Data& data, FrameIndex frame);
// Classical acceleration of a frame (after forward_kinematics(q, v, a)): (second time derivative
// of its origin's world position, angular acceleration), world axes. Equals J a + J̇ v.
Vector6d frame_classical_acceleration(const Model& model, const Data& data, FrameIndex frame);

// Same for a point fixed on a body, given by its current WORLD position (e.g. a contact point).
Vector6d point_velocity(const Model& model, const Data& data, BodyIndex body, const Vector3d& p_world);
Vector6d point_classical_acceleration(const Model& model, const Data& data, BodyIndex body,
                                      const Vector3d& p_world);

// ---------------- Jacobians ----------------
// Runs forward_kinematics(q) and fills data.J.
void compute_joint_jacobians(const Model& model, Data& data, const ConstVecRef& q);
// Frame Jacobian 6 x nv, LOCAL_WORLD_ALIGNED at the frame origin (after compute_joint_jacobians).
// Columns of joints that do not move the frame are set to zero.
void frame_jacobian(const Model& model, const Data& data, FrameIndex frame, J6Ref J);
// Jacobian of a point fixed on `body`, given by its current world position, world axes.
void point_jacobian(const Model& model, const Data& data, BodyIndex body, const Vector3d& p_world, J6Ref J);

// ---------------- dynamics ----------------
// Inverse dynamics tau = M(q) a + b(q, v) (gravity included; damping and friction not). -> data.tau
const Eigen::VectorXd& rnea(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v,
                            const ConstVecRef& a);
// b(q, v) = Coriolis/centrifugal + gravity. -> data.nle
const Eigen::VectorXd& nonlinear_effects(const Model& model, Data& data, const ConstVecRef& q,
                                         const ConstVecRef& v);
// g(q) = dV/dq (in v coordinates). -> data.g
const Eigen::VectorXd& generalized_gravity(const Model& model, Data& data, const ConstVecRef& q);
// Joint-space inertia matrix M(q), full symmetric. Also runs forward_kinematics(q). -> data.M
const Eigen::MatrixXd& crba(const Model& model, Data& data, const ConstVecRef& q);

// Centre of mass of the moving bodies, world. Runs forward_kinematics(q). -> data.com
const Vector3d& center_of_mass(const Model& model, Data& data, const ConstVecRef& q);
// Its Jacobian 3 x nv (d com / dt = Jcom v). Also sets data.com. -> data.Jcom
const Matrix3Xd& com_jacobian(const Model& model, Data& data, const ConstVecRef& q);

// Centroidal angular momentum L = Ag v: the moving bodies' angular momentum about their centre of
// mass, world axes (the angular rows of Orin and Goswami's centroidal momentum matrix). 3 x nv.
// Runs compute_joint_jacobians(q); also sets data.com. -> data.Ag
const Matrix3Xd& centroidal_angular_momentum_matrix(const Model& model, Data& data, const ConstVecRef& q);
// The same from the kinematics already in data (after compute_joint_jacobians(q), e.g. by
// com_jacobian): no second kinematics pass.
const Matrix3Xd& centroidal_angular_momentum_matrix(const Model& model, Data& data);
// Its drift Ȧg v (dL/dt at zero generalized acceleration), after forward_kinematics(q, v, 0) and
// data.com of the same q (e.g. centroidal_angular_momentum_matrix).
Vector3d centroidal_angular_momentum_drift(const Model& model, const Data& data);

// 1/2 v' M v. Runs forward_kinematics(q, v). -> data.kinetic_energy
double kinetic_energy(const Model& model, Data& data, const ConstVecRef& q, const ConstVecRef& v);
// -sum m_i g·c_i (zero at the world origin). Runs forward_kinematics(q). -> data.potential_energy
double potential_energy(const Model& model, Data& data, const ConstVecRef& q);

// ---------------- configuration space ----------------
// q_out = q ⊕ v·dt. q_out may alias q. The base moves by exp of its body-axes twist.
void integrate(const Model& model, const ConstVecRef& q, const ConstVecRef& v, double dt, VecRef q_out);
// dv such that q0 ⊕ dv = q1.
void difference(const Model& model, const ConstVecRef& q0, const ConstVecRef& q1, VecRef dv);
// Normalizes the base quaternion in place.
void normalize_configuration(const Model& model, VecRef q);

}  // namespace ciid::dynamics
