#pragma once
// Workspace of the dynamics algorithms. Built once from a Model (allocates then), reused every
// tick: no algorithm allocates or resizes anything in it. One Data per thread; a Data only fits the
// Model it was built from. Fields are results of the last algorithm that wrote them (see
// algorithms.hpp for which one writes what); shapes are given next to each field.
#include <vector>

#include "ciid/dynamics/model.hpp"

namespace ciid::dynamics {

// Spatial inertia about a frame origin as (mass, first moment h = m·c, rotational inertia about the
// origin): sums are plain additions and transforms need no division, which makes CRBA cheap.
struct CompositeInertia {
  double mass = 0.0;
  Vector3d h = Vector3d::Zero();
  Matrix3d I = Matrix3d::Zero();
};

struct Data {
  explicit Data(const Model& model);

  // ---- forward kinematics (forward_kinematics, compute_joint_jacobians) ----
  std::vector<SE3> oMb;     // nbodies: world <- body placement (oMb[0] = identity)
  std::vector<SE3> liMi;    // nbodies: parent body <- body placement
  std::vector<Vector6d> v;  // nbodies: body spatial velocity in body axes (lin, ang)
  std::vector<Vector6d> a;  // nbodies: body spatial acceleration in body axes (no gravity)
  std::vector<SE3> oMf;     // nframes: world <- frame placement (update_frame_placements)

  // ---- Jacobians (compute_joint_jacobians) ----
  Matrix6Xd J;  // 6 x nv: column k = spatial motion of v[k] in world axes at the
                // world origin (Pinocchio's WORLD); frame_jacobian() reads it

  // ---- dynamics ----
  Eigen::VectorXd tau;              // nv: rnea()
  Eigen::VectorXd nle;              // nv: nonlinear_effects()  b(q, v)
  Eigen::VectorXd g;                // nv: generalized_gravity()
  Eigen::MatrixXd M;                // nv x nv: crba(), full symmetric
  Vector3d com = Vector3d::Zero();  // center_of_mass(), world
  Matrix3Xd Jcom;                   // 3 x nv: com_jacobian()
  Matrix3Xd Ag;                     // 3 x nv: centroidal_angular_momentum_matrix()
  double mass = 0.0;                // total mass of the moving bodies (constant)
  double kinetic_energy = 0.0;
  double potential_energy = 0.0;

  // ---- scratch (internal) ----
  std::vector<Vector6d> a_gf;          // nbodies: body acceleration with gravity (rnea)
  std::vector<Vector6d> f;             // nbodies: body forces
  std::vector<CompositeInertia> Ycrb;  // nbodies: composite inertias (body axes)
  std::vector<CompositeInertia> Ysub;  // nbodies: subtree inertias, world axes about the world origin
  std::vector<Vector3d> sub_mc;        // nbodies: subtree mass * com, world
  std::vector<double> sub_mass;        // nbodies
  Eigen::VectorXd zero_v;              // nv zeros
  Matrix6d F6;                         // free-flyer column block

  int nq = 0, nv = 0, nbodies = 0, nframes = 0;  // sizes this Data was built for
};

}  // namespace ciid::dynamics
