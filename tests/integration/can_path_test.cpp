// What the CAN path does to the data, without vcan: the daemon's tick (DaemonCore + the QPCC
// controller) closed over ciid_sim's Go2, with the joint state and the torques passed through the
// MIT encoding of the daemon's motor table (hw::mit pack/unpack, the joint maps) and the joint
// state taken, as with real drivers, from the replies to the previous tick's commands. Host-only
// and deterministic: it separates the effect of the data (quantization, lag, time alignment with
// the base state) from the effect of the vcan timing, which lockstep_can_test checks in the guest.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "ciid/daemon/can_io.hpp"
#include "ciid/daemon/config.hpp"
#include "ciid/daemon/core.hpp"
#include "ciid/daemon/qpcc_controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "ciid/hw/joint_map.hpp"
#include "ciid/hw/mit_protocol.hpp"
#include "ciid/scenario/scenario.hpp"
#include "ciid/sim/scene.hpp"
#include "go2_standing.hpp"
#include "test_paths.hpp"
#include "trace_csv.hpp"

using namespace ciid;
using namespace ciid::daemon;

namespace {

constexpr std::int64_t kPeriod = 1'000'000;

struct Variant {
  bool quantize = true;   // joint state and torques through the MIT frames
  bool joint_lag = true;  // joint state from the replies to the previous tick's frames
  bool base_lag = false;  // base state sampled with the joint state (the replies' instant)
};

// The robot side: the sim's state before a step is what the drivers put in their replies to the
// frames of that tick; the daemon reads those replies one tick later.
struct CanLikeIo final : RobotIo {
  sim::Simulator& sim;
  std::vector<hw::MotorConfig> motors;  // daemon motor order
  std::vector<int> motor_to_sim;
  Variant var;
  std::vector<JointCommand> last;
  bool enabled = false;
  Eigen::VectorXd tau;
  // The "replies" of the frames of the last tick: joint q, dq (after encoding) and the base.
  std::vector<double> rq, rdq;
  std::array<double, 7> rbq{};
  std::array<double, 6> rbv{};
  bool have_reply = false;

  CanLikeIo(sim::Simulator& s, std::vector<hw::MotorConfig> m, std::vector<int> map, Variant v)
      : sim(s),
        motors(std::move(m)),
        motor_to_sim(std::move(map)),
        var(v),
        last(motors.size()),
        tau(Eigen::VectorXd::Zero(s.model().nv - 6)),
        rq(motors.size()),
        rdq(motors.size()) {}

  // Encoder -> reply -> daemon, as hw's driver side and MitCanSystem do it.
  void sample(double q, double dq, const hw::MotorConfig& m, double& oq, double& odq) const {
    if (!var.quantize) {
      oq = q;
      odq = dq;
      return;
    }
    hw::mit::Reply rep;
    rep.motor_id = static_cast<std::uint8_t>(m.can_id);
    rep.p = hw::motor_position(m.map, q);
    rep.v = hw::motor_velocity(m.map, dq);
    hw::CanFrame f;
    hw::mit::pack_reply(m.model.ranges, false, m.model.reply_bytes, 0, rep, f);
    hw::mit::Reply back;
    EXPECT_EQ(hw::mit::unpack_reply(m.model.ranges, false, m.model.reply_bytes, f, back),
              hw::mit::DecodeStatus::ok);
    oq = hw::joint_position(m.map, back.p);
    odq = hw::joint_velocity(m.map, back.v);
  }
  // The drivers answer this tick's frames with the state now (before the step).
  void take_replies() {
    const Eigen::VectorXd& q = sim.q();
    const Eigen::VectorXd& v = sim.v();
    for (std::size_t i = 0; i < motors.size(); ++i)
      sample(q[7 + motor_to_sim[i]], v[6 + motor_to_sim[i]], motors[i], rq[i], rdq[i]);
    for (int k = 0; k < 7; ++k) rbq[static_cast<std::size_t>(k)] = q[k];
    for (int k = 0; k < 6; ++k) rbv[static_cast<std::size_t>(k)] = v[k];
    have_reply = true;
  }
  void read(std::int64_t now, RobotState& st) noexcept override {
    if (!var.joint_lag) take_replies();
    for (std::size_t i = 0; i < motors.size(); ++i) {
      st.replied[i] = have_reply ? 1 : 0;
      st.q[i] = rq[i];
      st.dq[i] = rdq[i];
      st.tau[i] = tau[motor_to_sim[i]];
    }
    const Eigen::VectorXd& q = sim.q();
    const Eigen::VectorXd& v = sim.v();
    for (int k = 0; k < 7; ++k) st.base_q[static_cast<std::size_t>(k)] = var.base_lag ? rbq[k] : q[k];
    for (int k = 0; k < 6; ++k) st.base_v[static_cast<std::size_t>(k)] = var.base_lag ? rbv[k] : v[k];
    st.base_valid = !var.base_lag || have_reply;
    st.stamp_ns = now;
  }
  void write(std::span<const JointCommand> c, bool enable, Mode) noexcept override {
    enabled = enable;
    for (std::size_t i = 0; i < c.size(); ++i) last[i] = c[i];
  }
  // The drivers: this tick's command (decoded from its frame), held for the step.
  void apply() {
    const Eigen::VectorXd& q = sim.q();
    const Eigen::VectorXd& v = sim.v();
    for (std::size_t i = 0; i < motors.size(); ++i) {
      const int j = motor_to_sim[i];
      const JointCommand& c = last[i];
      const hw::MotorConfig& m = motors[i];
      if (!enabled) {
        tau[j] = 0.0;
        continue;
      }
      if (!var.quantize) {
        tau[j] = c.tau + c.kp * (c.q - q[7 + j]) + c.kd * (c.dq - v[6 + j]);
        continue;
      }
      hw::mit::Command mc{hw::motor_position(m.map, c.q), hw::motor_velocity(m.map, c.dq),
                          hw::motor_gain(m.map, c.kp), hw::motor_gain(m.map, c.kd),
                          hw::motor_torque(m.map, c.tau)};
      hw::CanFrame f;
      hw::mit::pack_command(m.model.ranges, m.can_id, mc, f);
      hw::mit::Command d;
      EXPECT_EQ(hw::mit::unpack_command(m.model.ranges, f, d), hw::mit::DecodeStatus::ok);
      const double p = hw::motor_position(m.map, q[7 + j]), w = hw::motor_velocity(m.map, v[6 + j]);
      const double t = std::clamp(d.kp * (d.p - p) + d.kd * (d.v - w) + d.t, m.model.ranges.torque.min,
                                  m.model.ranges.torque.max);
      tau[j] = hw::joint_torque(m.map, t);
    }
    sim.set_torque(tau);
  }
};

struct Outcome {
  double min_z = 1e9, max_err_late = 0, max_tau_ratio = 0;
  int failures = 0, ticks = 0;
};

Outcome run(const Variant& var, int ticks) {
  const DaemonConfig cfg = load_config(test::config_path("daemon/go2_qpcc_lockstep_vcan.yaml"));
  std::unique_ptr<QpccController> ctrl = QpccController::from_config(cfg);
  const control::Controller& c = ctrl->controller();
  const dynamics::Model& m = c.model();
  double z0 = test::go2_standing_height(
      m, ctrl->targets()[static_cast<std::size_t>(c.task_index("posture"))].joints_q);
  if (const char* e = std::getenv("CIID_CAN_PATH_Z0")) z0 = std::atof(e);
  const std::vector<std::string> ov = {"control.mode=zero",
                                       "robot.initial.position=[0, 0, " + std::to_string(z0) + "]"};
  sim::Scene scene = sim::load_scene(test::source_dir() / "tests/integration/go2_stand_vcan.yaml", ov);
  std::unique_ptr<sim::Simulator> sim = sim::make_simulator(scene);
  const hw::HwConfig hc = hw_config(cfg);
  std::vector<hw::MotorConfig> motors;
  std::vector<int> map;
  for (const auto& mc : cfg.motors) {
    for (const auto& b : hc.buses)
      for (const auto& hm : b.motors)
        if (hm.joint == mc.joint) motors.push_back(hm);
    int j = -1;
    for (std::size_t k = 0; k < sim->model().joint_names.size(); ++k)
      if (sim->model().joint_names[k] == mc.joint) j = static_cast<int>(k);
    map.push_back(j);
  }
  CanLikeIo io(*sim, motors, map, var);
  DaemonCore core(make_core_settings(cfg), io, *ctrl);
  std::int64_t now = 0;
  Outcome r;
  for (int k = 0; k < ticks; ++k) {
    if (core.mode() == Mode::kConfigured) core.requests().post(Request::kActivate);
    core.step(now);
    now += kPeriod;
    if (var.joint_lag) io.take_replies();  // the drivers answer this tick's frames
    io.apply();
    EXPECT_NE(sim->step(), sim::StepStatus::kFailed);
    const double z = sim->q()[2];
    r.min_z = std::min(r.min_z, z);
    if (k >= ticks / 2) r.max_err_late = std::max(r.max_err_late, std::abs(z - 0.30));
    for (std::size_t i = 0; i < cfg.motors.size(); ++i)
      r.max_tau_ratio =
          std::max(r.max_tau_ratio, std::abs(core.last_command()[i].tau) / cfg.motors[i].command.tau_max);
    if (std::getenv("CIID_CAN_PATH_DEBUG") != nullptr && k < 3) {
      const RobotState& st = core.state();
      std::printf("tick %d mode %d q0 %.6f v0 %.6f v1 %.6f base z %.6f vz %.6f wy %.6f tau %.3f %.3f %.3f\n",
                  k, static_cast<int>(core.mode()), st.q[0], st.dq[0], st.dq[1], st.base_q[2], st.base_v[2],
                  st.base_v[4], core.last_command()[0].tau, core.last_command()[1].tau,
                  core.last_command()[2].tau);
    }
    ++r.ticks;
  }
  r.failures = static_cast<int>(core.diagnostics().controller_failures);
  return r;
}

void report(const char* name, const Outcome& r) {
  std::printf("%-36s %d ticks: min z %.4f, |z - 0.30| (2nd half) %.4f, max |tau|/tau_max %.3f, failures %d\n",
              name, r.ticks, r.min_z, r.max_err_late, r.max_tau_ratio, r.failures);
}

int ticks_from_env(int def) {
  const char* e = std::getenv("CIID_CAN_PATH_TICKS");
  return e != nullptr ? std::atoi(e) : def;
}

}  // namespace

// What ciidd does over CAN (CanDdsIo pairs the replies with the base read when their frames went
// out): a consistent state one tick old. It stands like the DDS path (exact, current state).
TEST(CanPath, Go2StandsOnTheAlignedOneTickOldQuantizedState) {
  const int n = ticks_from_env(1500);
  const Outcome dds = run({false, false, false}, n);
  const Outcome can = run({true, true, true}, n);
  report("DDS path (exact, current)", dds);
  report("CAN path (quantized, aligned lag)", can);
  for (const Outcome* r : {&dds, &can}) {
    EXPECT_EQ(r->failures, 0);
    EXPECT_GT(r->min_z, 0.295) << "sagged";
    EXPECT_LT(r->max_err_late, 3e-3);
    EXPECT_LT(r->max_tau_ratio, 0.5) << "no saturation (the Go2 stands on about a third of its torque)";
  }
}

// The cause of the fall seen over CAN before the alignment: a joint state one tick older than
// the base state. Quantization alone changes nothing; the exact joint state one tick late makes
// the Go2 sink (measured 0.30 -> 0.06 m, saturating torques). With the MIT quantization on top of
// the lag it stood here (0.30 m within 7 mm, 1500 and 4000 ticks) where the same path over vcan
// sank: reported, not asserted. Aligned, it stands (the previous test).
TEST(CanPath, JointStateOneTickOlderThanTheBaseMakesTheGo2Sink) {
  const int n = ticks_from_env(1500);
  const Outcome exact = run({false, false, false}, n);
  const Outcome quantized = run({true, false, false}, n);
  const Outcome lag = run({false, true, false}, n);
  report("exact, no lag", exact);
  report("quantized, no lag", quantized);
  report("exact, joint lag", lag);
  report("quantized, joint lag", run({true, true, false}, n));
  for (const Outcome* r : {&exact, &quantized}) {
    EXPECT_GT(r->min_z, 0.295);
    EXPECT_LT(r->max_err_late, 3e-3);
    EXPECT_EQ(r->failures, 0);
  }
  EXPECT_NEAR(quantized.min_z, exact.min_z, 1e-3) << "quantization alone changes nothing";
  EXPECT_LT(lag.min_z, 0.2) << "the lagged joint state makes it sink";
  EXPECT_GT(lag.max_tau_ratio, 0.9) << "with saturated torques";
}

// ---- the paper's scenarios on the CAN path, in process ------------------------------------------
// The scenario harness (ciid::scenario) with a Link that does to the state and the torques what the
// CAN path does (the daemon's vcan motor table: hw::mit pack/unpack, gear ratios, directions; the
// replies of the previous tick's frames, the base aligned with them as CanDdsIo does). Same
// controller, script and metrics as `ciid scenario NAME` and `--can`; no vcan timing.
namespace {

struct ScenarioLink final : scenario::Link {
  Variant var;
  std::vector<hw::MotorConfig> cfg_motors;
  std::vector<std::string> cfg_joints;
  std::vector<hw::MotorConfig> motor;  // per actuated joint, controller order
  int oq = 0, ov = 0;
  control::State reply;  // the replies to the last tick's frames
  bool have = false;

  int qmask = 7;  // what quantize does (measurement by hand): 1 position, 2 velocity, 4 torque
  ScenarioLink(const DaemonConfig& cfg, Variant v) : var(v) {
    if (const char* e = std::getenv("CIID_CAN_PATH_QMASK")) qmask = std::atoi(e);
    const hw::HwConfig hc = hw_config(cfg);
    for (const auto& b : hc.buses)
      for (const auto& hm : b.motors) {
        cfg_motors.push_back(hm);
        cfg_joints.push_back(hm.joint);
      }
  }
  void attach(const sim::Simulator& sim, const control::Controller& c) override {
    const dynamics::Model& m = c.model();
    oq = m.joint_q_offset();
    ov = m.joint_v_offset();
    motor.clear();
    for (int j = 0; j < c.na(); ++j) {
      const std::string& name = m.joint_names[static_cast<std::size_t>(j)];
      const auto it = std::find(cfg_joints.begin(), cfg_joints.end(), name);
      ASSERT_NE(it, cfg_joints.end()) << name;
      motor.push_back(cfg_motors[static_cast<std::size_t>(it - cfg_joints.begin())]);
    }
    reply = c.make_state();
    ctrl = &c;
    (void)sim;
  }
  const control::Controller* ctrl = nullptr;
  // Measurement by hand (CIID_CAN_PATH_ESTERR=1): the state the tick ran on against the simulator's.
  double est_err_q = 0, est_err_v = 0, meas_err_q = 0, meas_err_v = 0;
  long est_ticks = 0;
  void compare(const sim::Simulator& sim, const control::State& measured) {
    const auto& e = ctrl->estimated();
    const double eq = (e.q - sim.q()).tail(ctrl->na()).cwiseAbs().maxCoeff();
    const double ev = (e.v - sim.v()).cwiseAbs().maxCoeff();
    const double mq = (measured.q - sim.q()).tail(ctrl->na()).cwiseAbs().maxCoeff();
    const double mv = (measured.v - sim.v()).cwiseAbs().maxCoeff();
    est_err_q = std::max(est_err_q, eq);
    est_err_v = std::max(est_err_v, ev);
    meas_err_q = std::max(meas_err_q, mq);
    meas_err_v = std::max(meas_err_v, mv);
    if (++est_ticks % 100 == 0)
      std::printf("tick %ld: |q_est - q| %.2e |v_est - v| %.2e  |q_meas - q| %.2e |v_meas - v| %.2e\n",
                  est_ticks, eq, ev, mq, mv);
  }
  control::State last_measured;
  void sample(const sim::Simulator& sim, control::State& s) const {
    s.q = sim.q();
    s.v = sim.v();
    if (!var.quantize) return;
    for (std::size_t j = 0; j < motor.size(); ++j) {
      const hw::MotorConfig& m = motor[j];
      hw::mit::Reply rep;
      rep.motor_id = static_cast<std::uint8_t>(m.can_id);
      rep.p = hw::motor_position(m.map, s.q[oq + static_cast<int>(j)]);
      rep.v = hw::motor_velocity(m.map, s.v[ov + static_cast<int>(j)]);
      hw::CanFrame f;
      hw::mit::pack_reply(m.model.ranges, false, m.model.reply_bytes, 0, rep, f);
      hw::mit::Reply back;
      EXPECT_EQ(hw::mit::unpack_reply(m.model.ranges, false, m.model.reply_bytes, f, back),
                hw::mit::DecodeStatus::ok);
      if (qmask & 1) s.q[oq + static_cast<int>(j)] = hw::joint_position(m.map, back.p);
      if (qmask & 2) s.v[ov + static_cast<int>(j)] = hw::joint_velocity(m.map, back.v);
    }
  }
  void measure(const sim::Simulator& sim, control::State& st) override {
    if (!var.joint_lag) {
      sample(sim, st);
      return;
    }
    if (!have) sample(sim, reply);
    have = true;
    st.q = reply.q;
    st.v = reply.v;
    last_measured = st;
    sample(sim, reply);  // the drivers answer this tick's frames with the state before the step
  }
  // As ciidd over CAN: tick 0 has no reply to run on, so no controller and no torque.
  [[nodiscard]] bool commands_first_tick() const noexcept override {
    if (std::getenv("CIID_CAN_PATH_TICK0") != nullptr) return true;  // measurement by hand
    return !var.joint_lag;
  }
  void actuate(const sim::Simulator& sim, const Eigen::VectorXd& tau, Eigen::VectorXd& out) override {
    if (std::getenv("CIID_CAN_PATH_ESTERR") != nullptr && last_measured.q.size() > 0)
      compare(sim, last_measured);
    for (std::size_t j = 0; j < motor.size(); ++j) {
      const int i = static_cast<int>(j);
      if (!var.quantize || !(qmask & 4)) {
        out[i] = tau[i];
        continue;
      }
      // ciidd's qpcc controller sends τ_ff with kp = kd = 0 (the scenario daemon configs).
      const hw::MotorConfig& m = motor[j];
      hw::mit::Command mc{hw::motor_position(m.map, sim.q()[oq + i]), 0.0, 0.0, 0.0,
                          hw::motor_torque(m.map, tau[i])};
      hw::CanFrame f;
      hw::mit::pack_command(m.model.ranges, m.can_id, mc, f);
      hw::mit::Command d;
      EXPECT_EQ(hw::mit::unpack_command(m.model.ranges, f, d), hw::mit::DecodeStatus::ok);
      out[i] = hw::joint_torque(m.map, std::clamp(d.t, m.model.ranges.torque.min, m.model.ranges.torque.max));
    }
  }
};

const char* variant_name(const Variant& v) {
  if (v.quantize && v.joint_lag) return "quantize + lag";
  if (v.quantize) return "quantize";
  if (v.joint_lag) return "lag";
  return "exact";
}

struct ScenarioRun {
  nlohmann::json summary;
  scenario::Trace trace;
};

// Each bounded metric of a scenario summary within its bound (an unbounded one, reported only,
// has no "ok"), and the summary's verdict with them.
void expect_every_bound_met(const nlohmann::json& summary) {
  for (const auto& [name, m] : summary["metrics"].items())
    EXPECT_TRUE(!m["ok"].is_boolean() || m["ok"].get<bool>()) << name << ": " << m.dump();
  EXPECT_TRUE(summary["passed"].get<bool>());
}

// The scenario's daemon config over CAN: NAME_vcan.yaml next to its `daemon.file` (as --can).
ScenarioRun run_scenario(const std::string& name, std::vector<std::string> sets, const Variant& var,
                         bool can_set = false, bool summarize = true) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("ciid_can_path_" + name + "_" + std::to_string(::getpid()));
  if (const char* e = std::getenv("CIID_CAN_PATH_SET")) {  // measurement by hand: "k=v[ k=v...]"
    std::istringstream in(e);
    for (std::string kv; in >> kv;) sets.push_back(kv);
  }
  scenario::Scenario sc =
      scenario::load_scenario(test::config_path("scenarios/" + name + ".yaml"), sets, dir);
  // As `--can` runs it: the scenario's controller.can_set applied.
  if (can_set) sc.controller_file = sc.controller_can_file;
  std::filesystem::path dfile = sc.daemon_template;
  dfile.replace_filename(dfile.stem().string() + "_vcan.yaml");
  const DaemonConfig cfg = load_config(dfile);
  if (const char* e = std::getenv("CIID_CAN_PATH_MS")) {  // measurement by hand: "delay,kq,kv,project,steps"
    double d = 0, kq = 1, kv = 1, proj = 0, steps = 0;
    std::sscanf(e, "%lf,%lf,%lf,%lf,%lf", &d, &kq, &kv, &proj, &steps);
    YAML::Node c = YAML::LoadFile(sc.controller_file.string());
    c["measured_state"]["delay_ticks"] = static_cast<int>(d);
    c["measured_state"]["joint_position_gain"] = kq;
    c["measured_state"]["joint_velocity_gain"] = kv;
    c["measured_state"]["project_contacts"] = proj != 0;
    if (steps != 0) {
      const control::Controller ctrl = control::Controller::from_yaml(sc.controller_file.string());
      std::vector<double> ps, vs;
      for (int j = 0; j < ctrl.na(); ++j)
        for (const auto& mc : cfg.motors)
          if (mc.joint == ctrl.model().joint_names[static_cast<std::size_t>(j)]) {
            ps.push_back((mc.ranges.p_max - mc.ranges.p_min) / 65535.0 / mc.gear_ratio);
            vs.push_back(2.0 * mc.ranges.v_max / 4095.0 / mc.gear_ratio);
          }
      c["measured_state"]["joint_position_step"] = ps;
      c["measured_state"]["joint_velocity_step"] = vs;
    }
    std::ofstream(sc.controller_file) << YAML::Dump(c);
  }
  ScenarioLink link(cfg, var);
  scenario::Harness h(sc, &link);
  h.run();
  ScenarioRun r{summarize ? scenario::summarize(
                                sc, h.trace(), std::string("in-process, CAN-like link: ") + variant_name(var))
                          : nlohmann::json{},
                h.trace()};
  if (const char* e = std::getenv("CIID_CAN_PATH_TRACE")) h.trace().write_csv(e);
  std::filesystem::remove_all(dir);
  return r;
}

void report_scenario(const std::string& name, const Variant& v, const nlohmann::json& s) {
  const auto& it = s["solver"]["iterations"];
  std::printf("%s [%s]: passed %d; iterations p50 %s p99 %s max %s; not ok %s\n", name.c_str(),
              variant_name(v), s["passed"].get<bool>() ? 1 : 0, it["p50"].dump().c_str(),
              it["p99"].dump().c_str(), it["max"].dump().c_str(), s["solver"]["status"].dump().c_str());
  for (const auto& [k, m] : s["metrics"].items())
    std::printf("  %-30s %-12s %s\n", k.c_str(), m["value"].dump().c_str(),
                m["ok"].is_boolean() ? (m["ok"].get<bool>() ? "ok" : "MISSED") : "");
}

// The scenario on the CAN path (by default the full one: quantized, one tick old) with its
// controller.can_set, with one --set or none: reported, and every bound met.
ScenarioRun expect_within_bounds_with_can_set(const std::string& name, const std::vector<std::string>& sets,
                                              const Variant& can = {true, true, true}) {
  ScenarioRun run = run_scenario(name, sets, can, true);
  report_scenario(name + (sets.empty() ? " (can_set)" : " (can_set, " + sets[0] + ")"), can, run.summary);
  expect_every_bound_met(run.summary);
  return run;
}

std::vector<Variant> variants_from_env() {
  std::vector<Variant> all = {
      {false, false, true}, {true, false, true}, {false, true, true}, {true, true, true}};
  const char* e = std::getenv("CIID_CAN_PATH_VARIANTS");  // e.g. "0,3": indices into all
  if (e == nullptr) return all;
  std::vector<Variant> out;
  for (const char* p = e; *p != 0; ++p)
    if (*p >= '0' && *p <= '3') out.push_back(all[static_cast<std::size_t>(*p - '0')]);
  return out;
}

}  // namespace

// Measurement (by hand: CIID_CAN_PATH_MEASURE=1): the sanding and the jump under the four variants.
TEST(CanPathScenario, MeasureVariants) {
  if (std::getenv("CIID_CAN_PATH_MEASURE") == nullptr) GTEST_SKIP() << "set CIID_CAN_PATH_MEASURE=1";
  const char* which = std::getenv("CIID_CAN_PATH_SCENARIO");
  for (const std::string name : {"franka_sanding", "go2_jumping"}) {
    if (which != nullptr && name != which) continue;
    const bool can_set = std::getenv("CIID_CAN_PATH_CAN_SET") != nullptr;
    for (const Variant& v : variants_from_env())
      report_scenario(name, v, run_scenario(name, {}, v, can_set).summary);
  }
}

// Lowest base height over the last `window` seconds of a run: contacts_remade counts every
// simulator contact resting on the ground, so a robot lying on its base corners passes it (seen
// while measuring this, base at 0.06 m); standing is at 0.333 m.
namespace {
double final_base_height(const scenario::Trace& tr, double window) {
  const std::vector<double>& z = tr.col("base_z");
  const auto n = static_cast<std::size_t>(std::lround(window / 1e-3));
  return *std::min_element(z.end() - static_cast<std::ptrdiff_t>(std::min(n, z.size())), z.end());
}
}  // namespace

// The Go2 jump on the CAN path (MIT quantization and replies one tick old, as over vcan): with
// the scenario's controller.can_set (the estimate held in each position reading's cell, loaded
// feet without normal velocity) every bound is met, nominal, at jump_height 0.07 and at 0.11, and
// the robot stands at the end. The 0.08 run taking the readings as they are misses (measured:
// 3 feet broken by the controller, 2 re-made). Since session 15 (joint_limits.braking in
// go2_jumping.yaml) the nominal run on the raw readings passes too, and since session 16 (the
// push's angular-momentum task) the 0.11 one. Over 20 variations: 19 of 20 with can_set, 17 raw
// (16 before the momentum task, 10 before the braking).
// Since session 8 the scenario's `stance` contact_velocity task brings a foot within the margin
// down at kp * gap from touchdown on (docs/scenarios.md); without it the nominal run re-made 3.
TEST(CanPathScenario, Go2JumpWithinBoundsOnTheQuantizedOneTickOldState) {
  for (const std::vector<std::string>& sets :
       {std::vector<std::string>{}, std::vector<std::string>{"jump_height=0.07"},
        std::vector<std::string>{"jump_height=0.11"}}) {
    const ScenarioRun fixed = expect_within_bounds_with_can_set("go2_jumping", sets);
    EXPECT_GE(fixed.summary["metrics"]["contacts_broken_by_controller"]["value"].get<double>(), 4);
    EXPECT_EQ(fixed.summary["metrics"]["contacts_remade"]["value"].get<double>(), 4) << "the four feet";
    EXPECT_GT(final_base_height(fixed.trace, 0.2), 0.28) << "standing";
  }
  const Variant can{true, true, true};
  const ScenarioRun raw = run_scenario("go2_jumping", {"jump_height=0.08"}, can, false);
  report_scenario("go2_jumping (readings as they are, jump_height=0.08)", can, raw.summary);
  EXPECT_FALSE(raw.summary["passed"].get<bool>()) << "the case the estimate fixes";
}

// The sanding on the CAN path (MIT quantization and replies one tick old, as over vcan), the
// readings as they are: the one-tick contact row turns the 0.1-0.2 mm position step at the pad into
// hundreds of newtons and the pad stays on the table on a few ticks only (measured 0.5%, force RMS
// 165 N).
TEST(CanPathScenario, FrankaSandingOnTheRawReadingsLosesTheTable) {
  const ScenarioRun raw = run_scenario("franka_sanding", {}, {true, true, true}, false);
  report_scenario("franka_sanding (readings as they are)", {true, true, true}, raw.summary);
  EXPECT_LT(raw.summary["metrics"]["in_contact_fraction"]["value"].get<double>(), 0.1);
  EXPECT_GT(raw.summary["metrics"]["force_rms"]["value"].get<double>(), 50.0);
}

// The sanding on the one-tick-old, unquantized readings with the scenario's controller.can_set:
// every bound, nominal and at mu 0.3 / 0.6 and table height 0.25. Before session 11 (velocity gain 0:
// the estimate the prediction alone, held in its cell) 1 of 30 variations passed: the estimate
// drifted to the cell's edge, the pad hovered 0.5 mm above the table through the touch phase while
// the controller saw it resting there, and the real touch was a 92 N impulse (force prediction RMS
// 1.23 N, bound 1; touchdown_force_peak 92 N). Measured with gain 0.3 and delay_ticks 1: 28 of 30
// (force 28 and 30 miss the path bound by 0.04 and 0.7 mm), touchdown peak 20.0 N (the target).
TEST(CanPathScenario, FrankaSandingWithinBoundsOnTheOneTickOldState) {
  const Variant lag{false, true, true};
  for (const std::vector<std::string>& sets :
       {std::vector<std::string>{}, std::vector<std::string>{"mu=0.3"}, std::vector<std::string>{"mu=0.6"},
        std::vector<std::string>{"table_height=0.25"}}) {
    const ScenarioRun run = expect_within_bounds_with_can_set("franka_sanding", sets, lag);
    EXPECT_LT(run.summary["metrics"]["touchdown_force_peak"]["value"].get<double>(), 25.0) << "no hover";
  }
}

// The sanding on the CAN path (MIT quantization and replies one tick old, as over vcan) with the
// scenario's controller.can_set: every bound, nominal, at 30 N, and on four variations that missed
// the force max bound before the pad's face was domed (session 15; docs/robots.md). Measured on 60
// variations: 60 meet every bound (46 with a flat face, whose rim spheres sat at zero gap while the
// controller loaded one sphere, and a micro-radian tilt in the simulator touched one for a tick:
// 3-5 N spikes against the 3 N bound). The history of this test (disabled sessions 8-14: the touch
// phase, the stuck pad, the one-tick-old velocity) is in docs/scenarios.md, "Over CAN, in process".
TEST(CanPathScenario, FrankaSandingWithinBoundsOnTheQuantizedOneTickOldState) {
  for (const std::vector<std::string>& sets :
       {std::vector<std::string>{}, std::vector<std::string>{"force=30"},
        std::vector<std::string>{"force=16"}, std::vector<std::string>{"mu=0.55"},
        std::vector<std::string>{"speed=0.04"}, std::vector<std::string>{"table_height=0.35"}}) {
    const ScenarioRun fixed = expect_within_bounds_with_can_set("franka_sanding", sets);
    EXPECT_GE(fixed.summary["metrics"]["in_contact_fraction"]["value"].get<double>(), 0.99);
  }
}

// ---- the link against the processes over vcan (in the QEMU guest) --------------------------------

// The harness's CAN link is what ciidd and ciid-sim do over vcan: the sanding's first 0.9 s (settle,
// approach, touch; the MIT readings one tick old, the daemon's tick 0 without a reply or a torque)
// run by `ciid scenario --can` in the guest and by the link in process give the same torques to
// 1e-6 N·m on every tick. Measured (session 8): to 5e-9 (the CSV's digits) until tick 978, where
// the two diverge (last-bit floating-point differences between the processes' and this binary's
// arithmetic, amplified by the contact decisions; the 7.5 s runs then end differently). Needs vcan:
// CTest runs it in the guest (can_path_vm_fidelity); DISABLED_ on the host.
TEST(CanPathVcan, DISABLED_LinkMatchesCiiddAndCiidSimOverVcan) {
  const std::filesystem::path out =
      std::filesystem::temp_directory_path() / ("ciid_can_path_fidelity_" + std::to_string(::getpid()));
  std::filesystem::remove_all(out);
  const std::string cmd = std::string(CIID_CLI_PATH) +
                          " scenario franka_sanding --can --no-plot --quiet --set duration=0.9 --out " +
                          out.string() + " > " + out.string() + ".log 2>&1";
  // The summary's metrics select no tick in 0.9 s (exit status 2): the trace is what is compared.
  (void)std::system(cmd.c_str());
  // The daemon's trace (`ciid record`): one row per daemon tick, the motors' torques tau0.. in the
  // motor table's order (the Panda's joint order).
  const test::Csv daemon = test::read_csv((out / "daemon_trace.csv").string());
  const int col_t = daemon.col("time");
  std::vector<int> col_tau;
  for (int j = 0; j < 7; ++j) col_tau.push_back(daemon.col("tau" + std::to_string(j)));
  ASSERT_GE(col_t, 0);
  for (int c : col_tau) ASSERT_GE(c, 0);
  const ScenarioRun link = run_scenario("franka_sanding", {"duration=0.9"}, {true, true, true}, true, false);
  const scenario::Trace& tr = link.trace;
  std::vector<int> tau_cols;  // the controller's joint order: the Panda's motor table's
  for (std::size_t c = 0; c < tr.names().size(); ++c)
    if (tr.names()[c].rfind("tau_", 0) == 0) tau_cols.push_back(static_cast<int>(c));
  ASSERT_EQ(tau_cols.size(), 7u);
  // Daemon row 0 is tick 0 (no controller); the harness records from tick 1.
  ASSERT_GE(daemon.rows.size(), tr.rows() + 1) << "see " << out << ".log";
  ASSERT_EQ(tr.rows(), 899u);
  double worst = 0;
  std::size_t worst_row = 0;
  for (std::size_t k = 0; k < tr.rows(); ++k) {
    ASSERT_NEAR(daemon.num(k + 1, col_t), tr.col("t")[k], 1e-9);
    for (std::size_t j = 0; j < 7; ++j) {
      const double d = std::abs(daemon.num(k + 1, col_tau[j]) - tr.col(tau_cols[j])[k]);
      if (d > worst) {
        worst = d;
        worst_row = k;
      }
    }
  }
  std::printf("link vs processes over vcan: %zu ticks, largest torque difference %.3e N*m (tick %zu)\n",
              tr.rows(), worst, worst_row + 1);
  EXPECT_LT(worst, 1e-6);
  std::filesystem::remove_all(out);
}
