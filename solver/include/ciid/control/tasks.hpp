#pragma once
// Task descriptions (configure time) and task targets (updated every tick).
//
// Every task contributes rows W^1/2 (J v+ - r) to the QPCC objective, in the impulse form
//   r = J v + dt (a_des - Jdot v),   a_des = a_ff + Kp e + Kd (v_des - J v),
// except contact-force tasks, whose rows are W^1/2 (S lambda_c - f_des dt) (S sums the impulses
// of the task's contacts), and contact-velocity tasks, whose rows are W^1/2 (J_c v+ - (0, 0,
// -kp max(gap, 0))) in each present contact's basis: a stance that does not slide, and a foot
// hovering within the margin brought down at kp * gap instead of the contact row's gap / dt.
// Angular-momentum tasks take J = Ag and a_des = ḣ_ff + Kd (h_des − Ag v) (no position error: a
// momentum has none; the drift is Ȧg v). 6D rows are
// ordered (linear x y z, angular x y z), world axes, at the frame origin (the dynamics module's
// LOCAL_WORLD_ALIGNED convention).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace ciid::control {

enum class TaskType {
  kFramePosition,     // 3 rows: frame origin position
  kFrameOrientation,  // 3 rows: frame orientation, error log3(R_des R^T) in world axes
  kFramePose,         // 6 rows: position + orientation (SE(3) error in LOCAL_WORLD_ALIGNED form)
  kBasePose,          // 6 rows: kFramePose on the floating base's root frame
  kCom,               // 3 rows: centre of mass
  kPosture,           // na rows: actuated joint positions
  kContactForce,      // 1 row (normal) or 3 rows (full, world axes): summed impulses on given links
  kContactVelocity,   // 3 rows per contact slot (t1, t2, n): velocity v+ of the given links' contacts
  kAngularMomentum,   // 3 rows: centroidal angular momentum Ag v+ (about the CoM, world axes)
};
const char* to_string(TaskType t) noexcept;

// Per-task target, written by the caller before step(). Which fields are read depends on the type:
//   position/rotation/velocity/acceleration: frame, base and CoM tasks (6D: velocity = (lin, ang));
//   joints_q/joints_v/joints_a: posture (na entries);
//   force: contact force; normal tasks read force.z() as the target normal force [N];
//   velocity.tail<3>() / acceleration.tail<3>(): angular momentum [N m s] and its rate [N m].
struct TaskTarget {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 6, 1> velocity = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 1> acceleration = Eigen::Matrix<double, 6, 1>::Zero();  // feed-forward
  Eigen::VectorXd joints_q, joints_v, joints_a;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  double weight_scale = 1.0;  // multiplies the configured weight (0 switches the task off)
};

// Configure-time description of one task (from the controller YAML).
struct TaskSpec {
  std::string name;
  TaskType type = TaskType::kFramePosition;
  int frame = -1;  // frame tasks
  std::string frame_name;
  int dim = 0;                      // number of rows
  Eigen::VectorXd weight;           // dim, >= 0 (selection mask already folded in)
  Eigen::VectorXd kp;               // dim, >= 0
  Eigen::VectorXd kd;               // dim, >= 0
  std::vector<int> contact_frames;  // kContactForce / kContactVelocity: frames of the task's contacts
  bool full_force = false;          // kContactForce: 3 rows (world force) instead of the normal
  // Rest hold (frame_position, frame_orientation, com; 0 = off): while the target is at rest (zero
  // velocity and feed-forward), the rows ask for J v+ = 0 instead of the PD correction. It engages
  // when the error and the measured velocity over the weighted rows are within hold_error and
  // hold_velocity, and stays on until the error passes hold_release or the velocity passes
  // hold_release_velocity. Without it a resting target turns every micrometre of error and every
  // quantization step of a velocity reading into a requested motion, which a loaded contact can
  // only give by sliding.
  double hold_error = 0.0;             // [m] or [rad]
  double hold_release = 0.0;           // [m] or [rad], >= hold_error
  double hold_velocity = 0.0;          // [m/s] or [rad/s]
  double hold_release_velocity = 0.0;  // [m/s] or [rad/s], >= hold_velocity
  TaskTarget initial;                  // target given in the YAML (make_targets starts from it)
};

}  // namespace ciid::control
