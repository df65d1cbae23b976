// One full controller step (state in, torques out) for Go2 standing on 4 feet and the Panda
// sanding with its 5-sphere pad, with the per-stage breakdown the controller records.
// Goal (issue 4): Go2 p99 <= 150 us, median <= 50 us on one core.
// Counters: median / p99 / max of the total and of each stage, in microseconds; the solver's
// settings are the configs' (polish on, the controller default).
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"
#include "go2_standing.hpp"

namespace {

using namespace ciid;
using namespace ciid::control;

std::string cfg(const std::string& n) { return std::string(CIID_SOURCE_DIR) + "/configs/controllers/" + n; }

void go2_state(Controller& c, Controller::Targets& t, State& s) {
  const dynamics::Model& m = c.model();
  s = c.make_state();
  s.q.tail(c.na()) = t[static_cast<std::size_t>(c.task_index("posture"))].joints_q;
  s.q[2] = test::go2_standing_height(m, s.q.tail(c.na()));
  c.hold(s, t);
}

void panda_state(Controller& c, Controller::Targets& t, State& s) {
  const dynamics::Model& m = c.model();
  s = c.make_state();
  s.q << 0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785;
  const int pad = dynamics::find_frame(m, "sanding_pad");
  const Eigen::Matrix3d down = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  dynamics::Data d(m);
  Eigen::MatrixXd J(6, m.nv);
  for (int it = 0; it < 100; ++it) {
    dynamics::compute_joint_jacobians(m, d, s.q);
    dynamics::update_frame_placements(m, d);
    const dynamics::SE3& X = d.oMf[static_cast<std::size_t>(pad)];
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = Eigen::Vector3d(0.5, 0.0, 0.30) - X.p;
    const Eigen::AngleAxisd aa(Eigen::Matrix3d(down * X.R.transpose()));
    e.tail<3>() = aa.angle() * aa.axis();
    dynamics::frame_jacobian(m, d, pad, J);
    s.q += J.transpose() * (J * J.transpose() + 1e-12 * Eigen::MatrixXd::Identity(6, 6)).ldlt().solve(e);
  }
  dynamics::compute_joint_jacobians(m, d, s.q);
  dynamics::frame_jacobian(m, d, pad, J);
  Eigen::Matrix<double, 6, 1> tw = Eigen::Matrix<double, 6, 1>::Zero();
  tw[0] = 0.05;
  s.v = J.transpose() * (J * J.transpose()).ldlt().solve(tw);
  c.hold(s, t);
  t[static_cast<std::size_t>(c.task_index("pad_xy"))].velocity.head<3>() = Eigen::Vector3d(0.05, 0, 0);
  t[static_cast<std::size_t>(c.task_index("pad_force"))].force.z() = 20.0;
}

struct Stats {
  std::vector<double> v;
  void add(double x) { v.push_back(x); }
  void report(benchmark::State& st, const std::string& name) {
    if (v.empty()) return;
    std::sort(v.begin(), v.end());
    const auto at = [&](double q) {
      return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
    };
    st.counters[name + "_med_us"] = at(0.5);
    st.counters[name + "_p99_us"] = at(0.99);
    st.counters[name + "_max_us"] = v.back();
  }
};

// moving = false: the same state every tick, warm-started from the previous one (a robot holding
// still). moving = true: closed over the controller's own prediction (q, v integrated with v+), with
// a changing target: the Go2's base height follows 1 cm at 1 Hz, the Panda's pad slides at 5 cm/s
// along x; every tick is a new problem, warm-started.
void run(benchmark::State& st, const std::string& file, bool go2, bool moving) {
  Controller c = Controller::from_yaml(cfg(file));
  Controller::Targets t = c.make_targets();
  State s;
  if (go2)
    go2_state(c, t, s);
  else
    panda_state(c, t, s);
  Command cmd = c.make_command();
  for (int i = 0; i < 10; ++i) c.step(s, t, cmd);
  Stats total, kin, col, asmb, solve, iters;
  int solved = 0, polished = 0, n = 0;
  const double dt = c.settings().dt;
  const int task = go2 ? c.task_index("base") : c.task_index("pad_xy");
  TaskTarget& x = t[static_cast<std::size_t>(task)];
  const Eigen::Vector3d p0 = x.position;
  Eigen::VectorXd qn = s.q;
  for (auto _ : st) {
    if (moving) {
      const double time = n * dt;
      if (go2) {
        x.position.z() = p0.z() + 0.01 * std::sin(2.0 * M_PI * time);
        x.velocity[2] = 0.01 * 2.0 * M_PI * std::cos(2.0 * M_PI * time);
      } else {
        x.position.x() = p0.x() + 0.05 * time;
      }
    }
    c.step(s, t, cmd);
    benchmark::DoNotOptimize(cmd.tau.data());
    if (moving && cmd.ok()) {
      s.v = cmd.v_next;
      dynamics::integrate(c.model(), s.q, s.v, dt, qn);
      s.q = qn;
    }
    polished += cmd.diagnostics.polished;
    const Diagnostics& d = cmd.diagnostics;
    total.add(d.t_total_us);
    kin.add(d.t_kinematics_us);
    col.add(d.t_collision_us);
    asmb.add(d.t_assembly_us);
    solve.add(d.t_solve_us);
    iters.add(d.iterations);
    solved += d.status == StepStatus::kOk;
    ++n;
  }
  total.report(st, "total");
  kin.report(st, "kinematics");
  col.report(st, "collision");
  asmb.report(st, "assembly");
  solve.report(st, "solve");
  iters.report(st, "iter");
  st.counters["contacts"] = cmd.num_contacts;
  st.counters["solved_frac"] = n ? static_cast<double>(solved) / n : 0.0;
  st.counters["polished_frac"] = n ? static_cast<double>(polished) / n : 0.0;
}

void BM_Go2Standing(benchmark::State& st) { run(st, "go2_standing.yaml", true, false); }
void BM_Go2HeightSway(benchmark::State& st) { run(st, "go2_standing.yaml", true, true); }
void BM_PandaSanding(benchmark::State& st) { run(st, "panda_sanding.yaml", false, false); }
void BM_PandaSandingMoving(benchmark::State& st) { run(st, "panda_sanding.yaml", false, true); }
BENCHMARK(BM_Go2Standing)->Unit(benchmark::kMicrosecond)->Iterations(2000);
BENCHMARK(BM_Go2HeightSway)->Unit(benchmark::kMicrosecond)->Iterations(2000);
BENCHMARK(BM_PandaSanding)->Unit(benchmark::kMicrosecond)->Iterations(2000);
BENCHMARK(BM_PandaSandingMoving)->Unit(benchmark::kMicrosecond)->Iterations(2000);

}  // namespace

BENCHMARK_MAIN();
