#pragma once
// Scenarios: a controller config, a simulator scene and a target script run together in closed
// loop, with metrics and bounds (configs/scenarios/, docs/scenarios.md).
//
//   Scenario sc = load_scenario("configs/scenarios/franka_sanding.yaml", {"force=30"}, "out/x");
//   Harness h(sc);  h.run();            // in-process lockstep: controller tick, then one sim step
//   nlohmann::json summary = summarize(sc, h.trace());   // metrics against the scenario's bounds
//   h.trace().write_csv("out/x/trace.csv");
//
// Everything here is configure-time or offline code (it allocates and may throw ConfigError),
// except what Harness::tick() calls on the controller and the simulator, which are real-time safe
// themselves. The harness is the test bench of the product's controller, not part of the daemon.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "ciid/control/controller.hpp"
#include "ciid/sim/scene.hpp"
#include "ciid/sim/simulator.hpp"

namespace ciid::scenario {

// ---- target script ------------------------------------------------------------------------

enum class Profile { kSmooth, kLinear };  // smooth: quintic (zero velocity/acceleration at ends)

// What one phase does to one task's target. Each field present moves from its value at the phase
// start to the given end value over `ramp` seconds.
struct TaskChange {
  std::string task;
  int task_index = -1;
  std::optional<Eigen::Vector3d> position;  // absolute end position (world)
  std::optional<Eigen::Vector3d> move;      // end position relative to the phase start
  std::optional<Eigen::Vector3d> velocity;  // end velocity; the position is integrated from it
  std::optional<Eigen::Matrix3d> rotation;  // end orientation (from `rpy`)
  std::optional<double> force;              // end normal force target [N]
  std::optional<double> weight;             // end weight_scale
  double ramp = 0.0;                        // s (0: the value is set at once)
  Profile profile = Profile::kSmooth;
};

// Expected contact mode of in-contact ticks during a phase (for the mode metrics).
enum class Expect { kAny, kStick, kSlide, kBreak };

// The event an `until:` phase ends on, from the controller's predicted normal force (Σ over its
// contacts): `contact` once it is at or above the threshold, `lift_off` once it is below.
enum class Until { kDuration, kContact, kLiftOff };

struct Phase {
  std::string name;
  double duration = 0.0;           // s; with `until`, the earliest end
  Until until = Until::kDuration;  // the event that ends the phase (kDuration: none)
  double contact_threshold = 1.0;  // N, the event held for contact_ticks consecutive ticks
  int contact_ticks = 5;
  double timeout = 0.0;  // s, with an event (0: none)
  Expect expect = Expect::kAny;
  std::vector<TaskChange> changes;

  // Whether a tick with this prediction counts toward the phase's event (ok: the step succeeded).
  [[nodiscard]] bool event_tick(bool ok, double normal_force) const noexcept {
    if (!ok) return false;
    if (until == Until::kContact) return normal_force >= contact_threshold;
    if (until == Until::kLiftOff) return normal_force < contact_threshold;
    return false;
  }
};

// ---- the scenario ---------------------------------------------------------------------------

struct MetricSpec {
  std::string name;  // key in the summary (also selects the computation, see docs/scenarios.md)
  std::string kind;  // computation; defaults to name
  YAML::Node params;
  std::optional<double> min, max;
};

struct Scenario {
  std::filesystem::path file;      // the scenario YAML
  std::filesystem::path work_dir;  // generated controller.yaml and scene.yaml land here
  std::string name, description, plot;
  double duration = 1.0;
  YAML::Node root;                        // after --set overrides and parameter substitution
  std::filesystem::path controller_file;  // generated (environment and overrides applied)
  std::filesystem::path
      controller_can_file;           // the same with `controller.can_set` (= controller_file without)
  std::filesystem::path scene_file;  // generated (environment, initial state applied)
  std::string track_frame;           // frame recorded in the trace ("" = none)
  std::vector<Phase> phases;
  std::vector<MetricSpec> metrics;
  double overrun_us = 1000.0;             // controller step time counted as an overrun
  std::filesystem::path daemon_template;  // `daemon.file`: ciidd lockstep config for process mode
};

// Loads a scenario: applies `overrides` ("key=value": a parameter name, else a dotted path into the
// scenario document), substitutes $name and ${expression} values, writes the controller config and
// the scene into work_dir (created) and resolves the initial state. Throws ConfigError.
Scenario load_scenario(const std::filesystem::path& file, const std::vector<std::string>& overrides,
                       const std::filesystem::path& work_dir);

// Scenario files shipped in configs/scenarios (name → path), for `ciid scenario NAME`.
std::filesystem::path find_scenario(const std::string& name_or_path,
                                    const std::filesystem::path& configs_dir);

// Evaluates "${...}" arithmetic (+ - * / parentheses, numbers, parameter names). Exposed for tests.
double evaluate(const std::string& expression, const YAML::Node& parameters, const std::string& file,
                const std::string& key);

// ---- the trace ------------------------------------------------------------------------------

// Column-wise record of a run, one row per control tick (see docs/scenarios.md for the columns).
class Trace {
 public:
  int add_column(const std::string& name);                  // configure time
  [[nodiscard]] int column(const std::string& name) const;  // -1 if absent
  [[nodiscard]] const std::vector<std::string>& names() const noexcept { return names_; }
  [[nodiscard]] std::size_t rows() const noexcept { return cols_.empty() ? 0 : cols_[0].size(); }
  [[nodiscard]] const std::vector<double>& col(const std::string& name) const;  // throws if absent
  [[nodiscard]] const std::vector<double>& col(int i) const { return cols_[static_cast<std::size_t>(i)]; }
  void reserve(std::size_t n);
  // Row assembly: set() into the pending row, then commit().
  void set(int c, double v) noexcept { row_[static_cast<std::size_t>(c)] = v; }
  void commit();
  void write_csv(const std::filesystem::path& path) const;
  static Trace read_csv(const std::filesystem::path& path);

 private:
  std::vector<std::string> names_;
  std::vector<std::vector<double>> cols_;
  std::vector<double> row_;
};

// ---- the script's targets, tick by tick ------------------------------------------------------

// Turns the phases into task targets, one update per tick. The same code drives the in-process
// harness and the targets `ciid scenario --processes` sends to ciidd, so both run one script.
// The only feedback is the `until:` events: observe() each tick's predicted normal force.
class TargetScript {
 public:
  TargetScript(const Scenario& scenario, control::Controller& controller);

  // Tick `tick` at time t (s): the first call holds the controller at `state` (the initial state)
  // with the config's force targets and weights, then phase transitions and ramps.
  void update(long tick, double t, const control::State& state);
  // What the controller predicted at `tick` (Σ normal force, N; ok: the step succeeded). In tick
  // order; ticks before the current phase started are ignored (they cannot end it).
  void observe(long tick, bool ok, double normal_force) noexcept;
  // Whether the next update() depends on observe() of every tick before it: the current phase
  // ends on an event.
  [[nodiscard]] bool needs_observations() const noexcept;
  // Consecutive observed ticks of the current phase with its event (Phase::event_tick); the phase
  // can end once it reaches contact_ticks.
  [[nodiscard]] int event_streak() const noexcept { return contact_streak_; }

  [[nodiscard]] const control::Controller::Targets& targets() const noexcept { return targets_; }
  [[nodiscard]] int phase() const noexcept { return phase_; }

 private:
  void start_phase(int p, long tick, double t);
  // Writes the phase's task changes at `el` seconds into it; a ramp within 1e-9 s of its end
  // counts as ended. `integrate`: velocity targets move the position targets one tick.
  void apply_changes(const Phase& p, double el, bool integrate);

  const Scenario& sc_;
  control::Controller& ctrl_;
  control::Controller::Targets targets_, phase_start_;
  int phase_ = -1;
  long phase_tick_ = 0;  // tick the current phase started at
  double phase_t0_ = 0.0;
  std::vector<bool> vel_mode_;  // per task: the position target integrates the velocity target
  int contact_streak_ = 0;
};

// ---- the in-process lockstep harness --------------------------------------------------------

// What lies between the simulator and the controller in the harness. Without one the controller
// sees the simulator's exact state before each step and its torques drive that step. A test puts a
// model of a hardware path here (e.g. the CAN motors' quantization and their replies one tick old:
// tests/integration/can_path_test.cpp) to measure what that path does to a scenario in process.
class Link {
 public:
  virtual ~Link() = default;
  // Configure time, once, before the first tick.
  virtual void attach(const sim::Simulator& sim, const control::Controller& controller) = 0;
  // Each tick, before the step: the state the controller sees (sized as make_state()).
  virtual void measure(const sim::Simulator& sim, control::State& state) = 0;
  // Each tick: the actuated joints' torques the step applies for the controller's `tau` (na).
  virtual void actuate(const sim::Simulator& sim, const Eigen::VectorXd& tau, Eigen::VectorXd& applied) = 0;
  // False for a path whose first tick has no state yet and sends no torque (ciidd over CAN: tick 0
  // has no motor reply, so no controller; the drivers' replies to its frames carry the state the
  // controller first runs on at tick 1). The harness then steps tick 0 at zero torque without the
  // controller and records no row for it, as the daemon's trace over CAN leaves tick 0 out.
  [[nodiscard]] virtual bool commands_first_tick() const noexcept { return true; }
};

class Harness {
 public:
  // `link` (optional, not owned, outlives the harness): see Link.
  explicit Harness(const Scenario& scenario, Link* link = nullptr);
  ~Harness();
  Harness(const Harness&) = delete;
  Harness& operator=(const Harness&) = delete;

  // Runs `duration` seconds (default: the scenario's) of ticks.
  void run(std::optional<double> duration = std::nullopt);
  // The same ticks paced at the simulator's step on CLOCK_MONOTONIC deadlines (tick k starts no
  // earlier than k steps after the first). Returns how many ticks ended after their deadline (a
  // late tick is not skipped: the next ones start at once until the schedule is caught up).
  long run_realtime(std::optional<double> duration = std::nullopt);
  // One tick: script → controller step at the simulator's state → torques → one simulator step.
  void tick();

  [[nodiscard]] const Trace& trace() const noexcept { return trace_; }
  [[nodiscard]] control::Controller& controller() noexcept { return *ctrl_; }
  [[nodiscard]] sim::Simulator& simulator() noexcept { return *sim_; }
  [[nodiscard]] const control::Command& last_command() const noexcept { return cmd_; }
  [[nodiscard]] int phase() const noexcept { return script_->phase(); }
  [[nodiscard]] double wall_time_s() const noexcept { return wall_s_; }

 private:
  void setup_trace();
  void record(double t);

  const Scenario& sc_;
  std::unique_ptr<control::Controller> ctrl_;
  sim::Scene scene_;
  std::unique_ptr<sim::Simulator> sim_;
  std::unique_ptr<TargetScript> script_;
  Link* link_ = nullptr;
  control::State state_;
  control::State initial_;  // the simulator's state at tick 0, for the script's first hold
  control::Command cmd_;
  Eigen::VectorXd applied_;  // na: torques through the link
  Trace trace_;
  long tick_ = 0;
  double ctrl_fn_ = 0.0;  // last tick's predicted normal force sum [N]
  double wall_s_ = 0.0;
  int na_ = 0;
  // Trace column indices.
  struct Cols;
  std::unique_ptr<Cols> c_;
};

// ---- metrics --------------------------------------------------------------------------------

// Computes every metric of the scenario on the trace and the solver statistics; "passed" is true
// when each bounded metric is within its bound. `mode` labels how the run was made. With
// allow_missing, a metric whose trace column is absent (a process-mode trace has no simulator
// forces) is reported "unavailable" (ok: null) instead of being a configuration error.
nlohmann::json summarize(const Scenario& scenario, const Trace& trace, const std::string& mode,
                         bool allow_missing = false);

}  // namespace ciid::scenario
