#pragma once
// Time stepping of one robot in a static environment with frictional contact.
//
// Each step of Δt is split into `substeps` sub-steps of h = Δt / substeps; each sub-step is the
// impulse-level semi-implicit Euler scheme of the controller's model:
//   M̃ = M(q) + diag(armature) + h·diag(damping)             (damping taken implicitly: stable)
//   v_free = v + M̃⁻¹ h (τ_sat − b(q, v) + J_pushᵀ F_push) + M̃⁻¹ λ_f (joint Coulomb friction,
//            |λ_f,j| <= friction_j h, resolved by projected Gauss–Seidel before the contacts)
//   σ = J_c v⁺ + γ,  v⁺ = v_free + M̃⁻¹ J_cᵀ λ,  λ solving the NCP (ciid::forward::solve)
//   q⁺ = q ⊕ h v⁺  (floating base on SE(3), quaternion renormalized)
// γ_N = gap/h for an open gap (the contact may close it exactly, no more) and
// baumgarte·gap/h for a penetration (a fraction of it is corrected per sub-step).
// Joint end stops (SimSettings::joint_limits): each revolute/prismatic joint with finite URDF
// limits near one of them adds a frictionless unilateral row to the same NCP (μ = 0, normal
// ±e_j in v, gap = q − lower or upper − q, γ as for a contact): the stop is rigid and inelastic,
// it never pulls, and it is solved jointly with the contacts (a foot impact cannot drive a knee
// through it). A sub-step that closes an open gap lands exactly on the limit.
//
// Configure-time: the constructor allocates everything (may throw ciid::ConfigError).
// Real-time safe: set_torque(), step(), the accessors. Not real-time: energy() (cheap, but it runs
// extra kinematics), the constructor.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "ciid/dynamics/data.hpp"
#include "ciid/dynamics/model.hpp"
#include "ciid/forward/contact_solver.hpp"

namespace ciid::sim {

// One contact point between the robot and the environment at the current q.
struct ContactPoint {
  dynamics::BodyIndex body = 0;                     // robot body carrying the point
  Eigen::Vector3d point = Eigen::Vector3d::Zero();  // world position of the point on the robot
  // Columns (t1, t2, n) in world axes; n points from the environment towards the robot.
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity();
  double gap = 0.0;  // signed distance along n (< 0: penetration)
  double mu = 0.0;
};

// Finds the contact candidates of configuration q (after forward kinematics in `data`), writing at
// most out.size() of them; returns how many it wrote. Must be real-time safe.
class ContactDetector {
 public:
  virtual ~ContactDetector() = default;
  virtual int detect(const dynamics::Model& model, const dynamics::Data& data, ContactPoint* out,
                     int capacity) noexcept = 0;
  virtual int max_contacts() const noexcept = 0;
  // Candidates left out by the last detect() for lack of slots.
  virtual int dropped() const noexcept { return 0; }
};

// A force applied to a frame origin (world axes) during [start, start + duration).
struct Push {
  dynamics::FrameIndex frame = 0;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();
  double start = 0.0;
  double duration = 0.0;
};

struct SimSettings {
  double dt = 1e-3;
  int substeps = 1;
  double baumgarte = 0.2;  // fraction of a penetration removed per sub-step, in [0, 1]
  // End stops at the URDF position limits of revolute and prismatic joints (scene sim.joint_limits).
  bool joint_limits = true;
  // Warm start on by default: consecutive sub-steps solve nearly the same contact problem (the
  // contact module keeps contacts in a stable order), so the previous impulses are a good guess.
  forward::Settings solver = [] {
    forward::Settings s;
    s.warm_start = true;
    return s;
  }();
};

// Per-joint actuation and passive properties, nv entries each (floating-base entries ignored).
struct JointProperties {
  Eigen::VectorXd armature;      // added to M's diagonal (rotor inertia)
  Eigen::VectorXd damping;       // viscous, N·m·s/rad
  Eigen::VectorXd friction;      // Coulomb, N·m
  Eigen::VectorXd effort_limit;  // |τ| saturation, N·m (+inf: none)
};

// Optional joint PD hold computed by the emulated motor drivers every sub-step:
// τ = kp (q_target − q) − kd v, added to the commanded torque before saturation.
struct PdHold {
  bool enabled = false;
  Eigen::VectorXd kp, kd, q_target;  // n_joints each (nv − 6 with a floating base)
};

enum class StepStatus : std::uint8_t {
  kOk,
  kSolverNotConverged,  // NCP solver hit its iteration limit; its last iterate was used
  kTooManyContacts,     // more candidates than capacity: the deepest ones were kept
  kFailed,              // non-finite state or solver failure: state left unchanged
};
const char* to_string(StepStatus s) noexcept;

// An end-stop row of the last sub-step: joint coordinate v[v_index] at its lower (side +1) or
// upper (side −1) limit; gap >= 0 until the limit is reached.
struct LimitRow {
  int v_index = 0;
  int q_index = 0;
  int side = 1;
  double gap = 0.0;
};

// What the last step did (aggregated over its sub-steps; contact data of the last sub-step).
struct StepInfo {
  StepStatus status = StepStatus::kOk;
  int num_contacts = 0;        // contacts of the last sub-step
  int num_limits = 0;          // end-stop rows of the last sub-step (after the contacts in the NCP)
  int solver_iterations = 0;   // max over sub-steps
  double solver_residual = 0;  // max over sub-steps
  double max_penetration = 0;  // max over sub-steps of −min(gap, 0), measured before the update
};

class Simulator {
 public:
  Simulator(std::shared_ptr<const dynamics::Model> model, std::unique_ptr<ContactDetector> detector,
            JointProperties joints, SimSettings settings);

  const dynamics::Model& model() const noexcept { return *model_; }
  const SimSettings& settings() const noexcept { return settings_; }

  // Real-time safe. q must be nq (quaternion normalized here), v nv.
  void set_state(const Eigen::Ref<const Eigen::VectorXd>& q,
                 const Eigen::Ref<const Eigen::VectorXd>& v) noexcept;
  // Commanded joint torques (n_joints), held until changed. Saturated at effort_limit.
  void set_torque(const Eigen::Ref<const Eigen::VectorXd>& tau) noexcept;
  void set_pd_hold(const PdHold& pd);         // configure time (copies)
  void set_pushes(std::vector<Push> pushes);  // configure time

  // Advances by settings().dt. Real-time safe.
  StepStatus step() noexcept;

  const Eigen::VectorXd& q() const noexcept { return q_; }
  const Eigen::VectorXd& v() const noexcept { return v_; }
  double time() const noexcept { return time_; }
  const StepInfo& last_step() const noexcept { return info_; }
  // Applied (saturated) joint torques of the last sub-step, n_joints.
  const Eigen::VectorXd& applied_torque() const noexcept { return tau_applied_; }
  // Contacts and their impulses (t1, t2, n) of the last sub-step; impulse() sums over sub-steps
  // is NOT done: each is the impulse of one sub-step h.
  int num_contacts() const noexcept { return info_.num_contacts; }
  const ContactPoint& contact(int i) const noexcept { return contacts_[static_cast<std::size_t>(i)]; }
  Eigen::Vector3d impulse(int i) const noexcept { return result_.lambda.segment<3>(3 * i); }
  int max_contacts() const noexcept { return nc_max_; }
  // End-stop rows of the last sub-step and their impulses (>= 0: pushes the joint off the limit;
  // N·m·s or N·s over one sub-step h).
  int num_limits() const noexcept { return info_.num_limits; }
  const LimitRow& limit(int i) const noexcept { return limits_[static_cast<std::size_t>(i)]; }
  double limit_impulse(int i) const noexcept { return result_.lambda(3 * (info_.num_contacts + i) + 2); }
  // Joints with finite limits (the most end-stop rows one sub-step can have).
  int max_limits() const noexcept { return nl_max_; }
  // The NCP of the last sub-step, for cross-checks: contacts, then end stops (n = nc + nl rows of
  // 3): G = J M̃⁻¹ Jᵀ (3n x 3n), g = J v_free + γ (3n), μ (n); and the solver's result for it.
  Eigen::Block<const Eigen::MatrixXd> last_delassus() const noexcept {
    return G_.topLeftCorner(3 * rows(), 3 * rows());
  }
  Eigen::VectorBlock<const Eigen::VectorXd> last_drift() const noexcept { return g_.head(3 * rows()); }
  Eigen::VectorBlock<const Eigen::VectorXd> last_mu() const noexcept { return mu_.head(rows()); }
  const forward::Result& last_result() const noexcept { return result_; }

  // Kinetic + potential energy of the current state (J). Not on the RT path.
  double energy();
  double kinetic_energy();
  // Total momentum of the robot about the world origin (linear, angular), world axes. Not RT.
  Eigen::Matrix<double, 6, 1> momentum();

 private:
  bool substep(double h) noexcept;
  int rows() const noexcept { return info_.num_contacts + info_.num_limits; }

  std::shared_ptr<const dynamics::Model> model_;
  std::unique_ptr<ContactDetector> detector_;
  JointProperties joints_;
  SimSettings settings_;
  PdHold pd_;
  std::vector<Push> pushes_;
  int nq_, nv_, nj_, joff_, nc_max_, nl_max_;

  dynamics::Data data_;
  Eigen::VectorXd q_, v_, tau_cmd_, tau_applied_;
  double time_ = 0.0;
  StepInfo info_;

  // Scratch (sized at construction).
  Eigen::MatrixXd M_;  // nv x nv, M̃
  Eigen::MatrixXd L_;  // nv x nv, its Cholesky factor
  Eigen::VectorXd rhs_, vfree_, vnext_, qnext_, minv_diag_, unit_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6_;
  Eigen::MatrixXd Jc_;      // 3N x nv
  Eigen::MatrixXd MinvJt_;  // nv x 3N
  Eigen::MatrixXd G_;       // 3N x 3N
  Eigen::VectorXd g_, mu_;  // 3N, N
  Eigen::MatrixXd W_;       // nv x nv, M̃⁻¹ (joint friction only)
  Eigen::VectorXd lam_f_;   // nv, joint friction impulses
  bool any_friction_ = false;
  std::vector<ContactPoint> contacts_;
  std::vector<ContactPoint> candidates_;
  struct Stop {
    int q_index = 0, v_index = 0;
    double lower = 0.0, upper = 0.0;
  };
  std::vector<Stop> stops_;       // every joint with finite limits (empty: joint_limits off)
  std::vector<LimitRow> limits_;  // rows of the current sub-step
  forward::Workspace ws_;
  forward::Result result_;
};

}  // namespace ciid::sim
