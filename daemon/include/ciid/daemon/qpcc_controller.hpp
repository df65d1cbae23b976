#pragma once
// `controller.type: qpcc`: the contact-implicit controller of ciid::control driven by the tick.
//   controller: {type: qpcc, file: ../controllers/go2_standing.yaml, kp: 0, kd: 0}
// `file` (relative to the daemon config) is the controller YAML (tasks, gains, solver, URDF,
// environment). Every motor's joint must be an actuated joint of that model. Each tick the joint
// state (motor order) and the base state are packed into the model's q, v; step() runs; its
// torques go out as τ_ff with kp/kd (default 0, per motor or one value) around the measured q.
// Targets start as the controller YAML's own; TaskTargets received over DDS (offer_targets) update
// the tasks they name from the next update() on (freshest sample wins; a sample naming an unknown
// task, a kind that is not the task's, gains_override, or non-finite values is dropped whole and
// counted). Hold freezes them: targets that arrive in hold are discarded.
// `not_converged: use | hold` (default use): what a step whose solve stopped at its iteration or
// time limit sends. use: its torques (the solver's last iterate, within the torque box and the
// cones, finite). hold: none; the tick counts as a failed solve, so the command filter holds the
// last safe command and the fault monitor goes to damping after safety.thresholds.solver_failure_ticks
// such ticks in a row.
// `dump_problems: {dir: DIR, max_files: 100, ring: 8}` (optional): the problem of every solve that
// did not end Solved goes to DIR/problem-<run>-<tick>.json for `ciid solve` (problem_dump.hpp).
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <memory>
#include <vector>

#include "ciid/control/controller.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/daemon/problem_dump.hpp"

namespace ciid::daemon {

class QpccController final : public Controller {
 public:
  // Configure time. Throws ConfigError naming the daemon file or the controller file and the key.
  static std::unique_ptr<QpccController> from_config(const DaemonConfig& cfg);
  QpccController(std::unique_ptr<control::Controller> controller, std::vector<int> motor_to_joint,
                 std::vector<double> kp, std::vector<double> kd, bool hold_not_converged = false,
                 std::unique_ptr<ProblemDump> dump = nullptr);

  void activate(const RobotState& state) noexcept override;
  void set_tick(std::uint64_t tick, std::int64_t now_ns) noexcept override {
    tick_ = tick;
    now_ns_ = now_ns;
  }
  bool update(const RobotState& state, bool freeze_targets, std::span<JointCommand> out) noexcept override;
  std::span<const double> target_values() const noexcept override { return target_values_; }
  void offer_targets(const TargetsInput& in, std::int64_t now_ns) noexcept override;
  const ControllerReport* report() const noexcept override { return &report_; }
  std::uint64_t targets_accepted() const noexcept override { return targets_accepted_; }
  std::uint64_t targets_rejected() const noexcept override { return targets_rejected_; }
  // Time of the last accepted target sample (0: none yet): the target-lost fault's input
  // (safety.target_timeout_ms; 0 turns it off for a user who sends targets once, latched). A
  // rejected sample does not count: a stream of malformed targets is a lost stream.
  std::int64_t last_target_ns() const noexcept override { return last_target_ns_; }

  // Loop thread / tests: the last tick's controller output (torques, contacts, solver diagnostics).
  const control::Command& last_command() const noexcept { return cmd_; }
  control::Controller& controller() noexcept { return *ctrl_; }
  // Targets used by the next tick (loop thread only; tests write them between ticks).
  control::Controller::Targets& targets() noexcept { return targets_; }
  std::uint64_t failures() const noexcept { return failures_; }
  // Steps at the solver's limit whose torques were not sent (not_converged: hold); also in failures().
  std::uint64_t not_converged_held() const noexcept { return not_converged_held_; }
  // controller.dump_problems (nullptr when not configured): its counters.
  const ProblemDump* problem_dump() const noexcept { return dump_.get(); }
  ProblemDump* problem_dump() noexcept { return dump_.get(); }

 private:
  void pack(const RobotState& s) noexcept;
  bool convert(const TaskTargetInput& in, std::size_t task, control::TaskTarget& out) const noexcept;
  void fill_report() noexcept;
  // Held by pointer: built in place (no move of its internal workspaces).
  std::unique_ptr<control::Controller> ctrl_;
  std::vector<int> motor_to_joint_;  // motor i → actuated joint index in the model
  std::vector<double> kp_, kd_;
  bool hold_not_converged_ = false;  // not_converged: hold
  control::Controller::Targets targets_;
  control::State state_;
  control::Command cmd_;
  std::vector<double> target_values_;  // flattened base/position targets for the finite check
  std::uint64_t failures_ = 0;
  std::uint64_t not_converged_held_ = 0;
  control::Controller::Targets pending_;                 // accepted, applied at the next unfrozen update()
  control::Controller::Targets scratch_;                 // a sample being checked
  std::vector<std::uint8_t> pending_set_, scratch_set_;  // per task: named by the sample
  bool has_pending_ = false;
  std::int64_t last_target_ns_ = 0;
  std::uint64_t targets_accepted_ = 0, targets_rejected_ = 0;
  ControllerReport report_{};
  std::uint64_t tick_ = 0;  // of the current update (set_tick), names a dumped problem
  std::int64_t now_ns_ = 0;
  std::unique_ptr<ProblemDump> dump_;
};

// Builds the controller named by cfg.controller.type (joint_hold or qpcc). Configure time.
std::unique_ptr<Controller> make_controller(const DaemonConfig& cfg);

}  // namespace ciid::daemon
