#pragma once
// The controller: one tick of frictional contact-implicit inverse dynamics (paper eq. 8).
//
//   Controller c = Controller::from_yaml("configs/controllers/go2_standing.yaml");   // configure
//   Controller::Targets t = c.make_targets();  State s = c.make_state();  Command cmd = c.make_command();
//   each tick:  fill s, t;  c.step(s, t, cmd);  send cmd.tau if cmd.ok()
//
// step() is REAL-TIME SAFE: no allocation, no lock, no exception, no log. Everything it touches
// is sized at construction. Stages (each timed in Command::diagnostics):
//   kinematics  CRBA, bias b(q,v), joint Jacobians, frame placements, drift terms
//   collision   contact detection against the environment, contact Jacobians
//   assembly    Cholesky M = L L^T (once), Z = L^-1 [J_task^T J_a^T J_c^T], then
//               A = Z_t^T Z_a, B = Z_t^T Z_c, C = Z_c^T Z_a, D = Z_c^T Z_c (no explicit inverse),
//               v_fr = v - dt M^-1 b, b_task = J_task v_fr - r, g = J_c v_fr + (0, 0, c_N/dt)
//   solve       the QPCC (warm-started from the previous tick, contacts matched by id)
// Joint limits: enforced as high-weight velocity rows in a second solve. The first solve's v+ is
// checked against [v_lo, v_hi] = [max(-vmax, (q_min - q)/dt), min(vmax, (q_max - q)/dt)]; joints
// outside get a row W_lim^1/2 (v+_j - clamp(v+_j)) and the QPCC is solved again (warm).
#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "ciid/contact/contact_set.hpp"
#include "ciid/control/tasks.hpp"
#include "ciid/dynamics/data.hpp"
#include "ciid/dynamics/model.hpp"
#include "ciid/qpcc/qpcc.hpp"

namespace ciid::control {

enum class StepStatus : std::uint8_t {
  kOk,               // solver converged; torques valid
  kNotConverged,     // solver stopped at its iteration/time limit; torques are its best
                     // feasible iterate (within torque limits, finite)
  kInvalidInput,     // state or targets non-finite / wrong size: torques zero
  kNumericalFailure  // M not positive definite or the solver failed: torques zero
};
const char* to_string(StepStatus s) noexcept;

// How step() treats the measured state (docs/controller.md, "Measured state"). The defaults take it
// as exact and current (the simulator in process, the DDS lockstep): step() then uses it as is.
// Over CAN the joint state is the drivers' replies to the previous tick's frames (one tick old) and
// the MIT frames quantize it (16-bit position, 12-bit velocity over the motor's ranges).
struct MeasuredStateSettings {
  // 0 or 1: the state handed to step() is this many ticks old. With 1, step() moves it one tick
  // forward by the velocity change its previous step predicted for the torques it sent (the
  // QPCC's v+ − v, contact impulses included), so the torques are computed for the state they act on.
  int delay_ticks = 0;
  // [0, 1]: weight of the measured actuated-joint position / velocity against the controller's own
  // one-tick prediction of them (a fixed-gain observer; 1 takes the measurement as is). A floating
  // base's state is always taken as measured.
  double joint_position_gain = 1.0;
  double joint_velocity_gain = 1.0;
  // rad, rad/s per actuated joint (empty: none): the measurement's resolution (the encoder's or the
  // protocol's step, e.g. 25 rad / 65535 for MIT's 16-bit position over ±12.5 rad, divided by the
  // gear ratio). The estimate is then kept within ±step of the measurement: a quantized value only
  // says the true one lies in that cell, and inside it the prediction, which is consistent with
  // the contacts, is the better guess (with gain 0, the estimate is the prediction clamped to the
  // cell: no quantization error reaches a contact's gap while the prediction stays in it).
  Eigen::VectorXd joint_position_step, joint_velocity_step;
  // The estimate's velocity of each contact the previous step loaded is set to zero along its
  // normal (all three axes when it stuck), by the M-metric projection (the surface's impulse).
  bool project_contacts = false;
  [[nodiscard]] bool estimating() const noexcept {
    return delay_ticks != 0 || joint_position_gain != 1.0 || joint_velocity_gain != 1.0 || project_contacts ||
           joint_position_step.size() > 0 || joint_velocity_step.size() > 0;
  }
};

struct ControllerSettings {
  double dt = 1e-3;                     // control period [s]
  double torque_regularization = 1e-8;  // Wa on lambda_a
  bool regularize_to_gravity = false;   // lambda_a_ref = g_joints(q) dt instead of 0
  double contact_regularization = 0.0;  // Wc on lambda_c
  // lambda_c_ref: zero, or (floating base only) the minimum-norm contact impulses that hold the
  // robot still against gravity this tick, J_c,baseᵀ λ = g_base(q) dt over the contacts present: the
  // load shared by all feet, so unloading or sliding one foot costs, and at rest the reference is
  // exactly the equilibrium (no bias on the tasks).
  bool regularize_to_equilibrium = false;
  bool joint_limits = true;
  double joint_limit_weight = 1e4;
  // rad/s² (0: off): a joint nearer its position limit than its braking distance at this
  // deceleration has its velocity window cut to √(2 a (q_lim − q)), so it slows down before the
  // limit instead of being asked to stop within the last tick (more than its torque can give).
  double joint_limit_braking = 0.0;
  // β ∈ (0, 1]: gap stabilization of the contact rows (Baumgarte / ERP), σ_N = J_n v⁺ + β·gap/Δt:
  // a loaded contact closes β of its gap per tick. 1 is the paper's row (the gap closed in one
  // tick). A gap error e (e.g. the MIT position step, 0.1-0.2 mm at the Panda's pad) then asks
  // for a normal velocity β·e/Δt instead of e/Δt, i.e. ≈ m·β·e/Δt² of force instead of m·e/Δt².
  // Applies to gaps and penetrations alike (the measurement error has either sign); a smaller β
  // also makes the controller predict a load slightly before the touch (within Δt·|v_n|/β).
  double gap_stabilization = 1.0;
  // The gaps in the contact rows: false takes each contact's measured gap (the paper). true keeps
  // an estimate per contact (matched by id): last tick's estimate moved by its predicted normal
  // velocity, ĝ + Δt·J_n v⁺, held within ±c of the measured gap, c = Σ_j |J_n,j|·step_j the
  // largest gap error the joint readings' quantization (measured_state.joint_position_step, needed)
  // can make. A quantized reading only says the gap lies in that band; inside it the prediction,
  // which is consistent with the contact (a loaded contact's gap goes to (1 − β)·ĝ), is the
  // better guess. New contacts, the first tick and ticks after a reset or failure: the measured gap.
  bool gap_observer = false;
  MeasuredStateSettings measured_state{};
  // QPCC settings: qpcc's defaults, polish included (exact optimum of the identified mode piece;
  // a warm Go2 tick then needs no ALM iteration). The controller configs are tuned for it
  // (docs/controller.md, "Cost"); the YAML may turn it off.
  qpcc::Settings solver{};
};

struct State {
  Eigen::VectorXd q;  // nq
  Eigen::VectorXd v;  // nv
};

struct Diagnostics {
  StepStatus status = StepStatus::kInvalidInput;
  qpcc::Status solver_status = qpcc::Status::NotRun;
  contact::ContactStatus contact_status = contact::ContactStatus::kOk;
  int iterations = 0;  // inner iterations, both solves
  int outer_iterations = 0;
  int solves = 0;          // 1, or 2 when joint-limit rows were added
  int limited_joints = 0;  // joints that got a limit row
  bool polished = false;   // the last solve ended on the polish (exact optimum of its mode piece)
  double primal_residual = 0, dual_residual = 0, complementarity = 0;
  int contacts = 0, contacts_dropped = 0;
  double t_kinematics_us = 0, t_collision_us = 0, t_assembly_us = 0, t_solve_us = 0, t_total_us = 0;
};

struct Command {
  Eigen::VectorXd tau;     // na joint torques [N m] (actuated joints in model order)
  Eigen::VectorXd v_next;  // nv predicted velocity v+
  int num_contacts = 0;
  std::vector<contact::ContactId> contact_ids;  // capacity; first num_contacts valid
  std::vector<int> contact_frames;              // robot frame of each contact
  Eigen::VectorXd lambda_c;                     // 3 * capacity impulses (t1, t2, n) [N s]
  std::vector<qpcc::Mode> modes;                // capacity
  Diagnostics diagnostics;
  [[nodiscard]] bool ok() const noexcept {
    return diagnostics.status == StepStatus::kOk || diagnostics.status == StepStatus::kNotConverged;
  }
};

class Controller {
 public:
  // Configure time: reads the controller YAML (it names the URDF and the environment file,
  // relative to itself). Throws ConfigError(file, key, reason).
  static Controller from_yaml(const std::string& path);
  // Configure time, from parts already loaded.
  Controller(std::shared_ptr<const dynamics::Model> model, contact::Environment env,
             std::vector<TaskSpec> tasks, std::vector<std::string> contact_links,
             contact::ContactSettings contact_settings, ControllerSettings settings,
             Eigen::VectorXd torque_limit, const std::string& source = "");

  using Targets = std::vector<TaskTarget>;
  // Sized containers (configure time: they allocate).
  [[nodiscard]] Targets make_targets() const;
  [[nodiscard]] State make_state() const;
  [[nodiscard]] Command make_command() const;

  // Real-time safe. Sets every target of `targets` to the state's current values (positions,
  // orientations, CoM, posture; zero velocity, acceleration, force).
  void hold(const State& state, Targets& targets) noexcept;

  // Real-time safe: one control tick. `state` is the measured state (see MeasuredStateSettings:
  // with estimation on, the tick runs on estimated() and assumes each step's torques were applied
  // until the next step).
  StepStatus step(const State& state, const Targets& targets, Command& out) noexcept;

  // The next step starts the solver cold and the state estimate from the measurement alone.
  void reset_warm_start() noexcept;
  // The state the last step ran on (its measurement when estimation is off).
  [[nodiscard]] const State& estimated() const noexcept { return est_; }
  // Replaces the QPCC settings (tolerances, iteration/time budget). Not for the tick thread.
  void set_solver_settings(const qpcc::Settings& s) noexcept {
    settings_.solver = s;
    solver_.settings = s;
  }

  [[nodiscard]] const dynamics::Model& model() const noexcept { return *model_; }
  [[nodiscard]] const std::vector<TaskSpec>& tasks() const noexcept { return tasks_; }
  [[nodiscard]] int task_index(const std::string& name) const;  // -1 if absent
  [[nodiscard]] const ControllerSettings& settings() const noexcept { return settings_; }
  [[nodiscard]] const contact::ContactModel& contact_model() const noexcept { return *contact_model_; }
  // Contacts of the last step (with Jacobians).
  [[nodiscard]] const contact::ContactSet& contacts() const noexcept { return contacts_; }
  // Dynamics workspace of the last step (M, b, frames at the last state).
  [[nodiscard]] const dynamics::Data& data() const noexcept { return *data_; }
  [[nodiscard]] const qpcc::Problem& problem() const noexcept { return solver_.problem; }
  [[nodiscard]] const qpcc::Results& results() const noexcept { return solver_.results; }
  // The settings the solver runs with between steps (a step may change them for its second solve).
  [[nodiscard]] const qpcc::Settings& solver_settings() const noexcept { return solver_.settings; }
  [[nodiscard]] int na() const noexcept { return na_; }
  [[nodiscard]] const Eigen::VectorXd& torque_limit() const noexcept { return torque_limit_; }

 private:
  void build_tasks(const State& s, const Targets& t) noexcept;
  void build_contact_reference() noexcept;
  // Last tick's slot of contact `id` (by prev_ids_), or -1 when it is new.
  [[nodiscard]] int prev_slot(contact::ContactId id) const noexcept;
  void remap_warm_start() noexcept;
  bool limit_rows(const State& s) noexcept;
  const State& estimate(const State& measured) noexcept;
  void project_contact_velocity() noexcept;
  void estimate_gaps() noexcept;

  std::shared_ptr<const dynamics::Model> model_;
  std::unique_ptr<dynamics::Data> data_;
  std::unique_ptr<contact::ContactModel> contact_model_;
  contact::ContactSet contacts_;
  std::vector<TaskSpec> tasks_;
  ControllerSettings settings_;
  Eigen::VectorXd torque_limit_;  // na
  int nv_ = 0, na_ = 0, nc_ = 0, m_ = 0, m_limit_ = 0, m_task_ = 0;
  std::vector<int> task_row_;  // first row of each task
  std::vector<char> holding_;  // per task: its rest hold is on (TaskSpec::hold_*)
  std::vector<char> hold_ok_;  // per task, this tick: its own hold conditions are met

  // Workspace (sized in the constructor).
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::MatrixXd Jt_;      // m x nv task Jacobian rows (weighted)
  Eigen::VectorXd rt_;      // m weighted targets for J v+
  Eigen::MatrixXd Sc_;      // m x 3nc force-task selectors (weighted)
  Eigen::MatrixXd Z_;       // nv x (m + na + 3nc)
  Eigen::MatrixXd frameJ_;  // 6 x nv
  Eigen::VectorXd b_, vfr_, tmp_nv_, tmp_nv2_, q_;
  Eigen::VectorXd limit_lo_, limit_hi_;
  qpcc::Solver solver_;
  std::vector<contact::ContactId> prev_ids_;
  int prev_count_ = 0;
  int limited_ = 0;
  Eigen::VectorXd ws_xhat_, ws_y_, ws_shat_, ws_ys_;  // remap scratch
  // Measured-state estimate: the state of the last step, its predicted velocity change (v+ − v).
  State est_;
  Eigen::VectorXd est_dv_, est_q_tmp_;
  bool have_est_ = false;
  std::vector<std::uint8_t> loaded_;          // by slot of prev_ids_: the last step loaded that contact
  std::vector<std::uint8_t> stuck_;           //   ... and predicted it to stick
  Eigen::MatrixXd proj_J_, proj_Y_, proj_G_;  // contact projection scratch (3nc x nv, nv x 3nc, 3nc²)
  Eigen::VectorXd proj_r_;
  // Contact gaps used in the rows (by this tick's slot) and their one-tick prediction (by slot of
  // prev_ids_, for the next tick's gap_observer).
  Eigen::VectorXd gap_, gap_pred_;
  bool have_gap_pred_ = false;
  bool has_momentum_task_ = false;  // the kinematics stage then also computes data.Ag
};

}  // namespace ciid::control
