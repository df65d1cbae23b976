// The trace (columns, CSV) and the metrics of a run against the scenario's bounds.
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "ciid/common/config_error.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/scenario/scenario.hpp"

namespace ciid::scenario {

// ---- Trace ----

int Trace::add_column(const std::string& name) {
  if (column(name) >= 0) throw ConfigError("trace", name, "duplicate column");
  names_.push_back(name);
  cols_.emplace_back(rows(), 0.0);
  row_.push_back(0.0);
  return static_cast<int>(names_.size()) - 1;
}

int Trace::column(const std::string& name) const {
  for (std::size_t i = 0; i < names_.size(); ++i)
    if (names_[i] == name) return static_cast<int>(i);
  return -1;
}

const std::vector<double>& Trace::col(const std::string& name) const {
  const int c = column(name);
  if (c < 0) throw ConfigError("trace", name, "no such column");
  return cols_[static_cast<std::size_t>(c)];
}

void Trace::reserve(std::size_t n) {
  for (auto& c : cols_) c.reserve(n);
}

void Trace::commit() {
  for (std::size_t i = 0; i < cols_.size(); ++i) cols_[i].push_back(row_[i]);
}

void Trace::write_csv(const std::filesystem::path& path) const {
  std::ofstream out(path);
  if (!out) throw ConfigError(path.string(), "", "cannot open for writing");
  out.precision(10);
  for (std::size_t i = 0; i < names_.size(); ++i) out << (i ? "," : "") << names_[i];
  out << '\n';
  for (std::size_t r = 0; r < rows(); ++r) {
    for (std::size_t i = 0; i < cols_.size(); ++i) {
      if (i) out << ',';
      out << cols_[i][r];
    }
    out << '\n';
  }
}

Trace Trace::read_csv(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path.string(), "", "cannot read file");
  Trace t;
  std::string line;
  if (!std::getline(in, line)) throw ConfigError(path.string(), "", "empty file");
  std::stringstream hs(line);
  for (std::string n; std::getline(hs, n, ',');) t.add_column(n);
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream ls(line);
    std::size_t i = 0;
    for (std::string v; std::getline(ls, v, ',') && i < t.row_.size(); ++i) t.row_[i] = std::stod(v);
    if (i != t.row_.size())
      throw ConfigError(path.string(), "row " + std::to_string(t.rows() + 2), "short row");
    t.commit();
  }
  return t;
}

// ---- metrics ----

namespace {

double percentile(std::vector<double> x, double p) {
  if (x.empty()) return 0.0;
  std::sort(x.begin(), x.end());
  const double pos = p * static_cast<double>(x.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double f = pos - static_cast<double>(i);
  return i + 1 < x.size() ? x[i] * (1.0 - f) + x[i + 1] * f : x[i];
}

nlohmann::json stats(const std::vector<double>& x) {
  double mx = 0.0;
  for (double v : x) mx = std::max(mx, v);
  return {{"p50", percentile(x, 0.5)}, {"p99", percentile(x, 0.99)}, {"max", mx}};
}

constexpr double kNoForce = 1e-3;  // N: a simulator contact force below this is no contact

// A metric needs a trace column the run did not record (process mode: no simulator forces).
struct MissingColumn {
  std::string name;
};

struct Ctx {
  const Scenario& sc;
  const Trace& tr;
  const MetricSpec& m;
  std::string file;
  std::size_t n;
  double dt;
  bool allow_missing;
  [[noreturn]] void fail(const std::string& why) const { throw ConfigError(file, "metrics." + m.name, why); }
  std::string str(const char* key) const {
    if (!m.params[key]) fail(std::string("needs '") + key + "'");
    return m.params[key].as<std::string>();
  }
  double num(const char* key, double dflt) const { return m.params[key] ? m.params[key].as<double>() : dflt; }
  const std::vector<double>& col(const std::string& name) const {
    if (tr.column(name) < 0) {
      if (allow_missing) throw MissingColumn{name};
      fail("the trace has no column '" + name + "'");
    }
    return tr.col(name);
  }
  // The script phase named `name` (its value in the trace's phase column; the last of that name).
  int phase_index(const std::string& name) const {
    int idx = -1;
    for (std::size_t k = 0; k < sc.phases.size(); ++k)
      if (sc.phases[k].name == name) idx = static_cast<int>(k);
    if (idx < 0) fail("no script phase '" + name + "'");
    return idx;
  }
  // Ticks in the metric's phases (all if none listed), minus the first `skip` s of each phase.
  std::vector<bool> selected() const {
    std::vector<bool> sel(n, true);
    const std::vector<double>& ph = tr.col("phase");
    const std::vector<double>& t = tr.col("t");
    std::set<int> want;
    if (const YAML::Node ps = m.params["phases"]) {
      for (const auto& p : ps) want.insert(phase_index(p.as<std::string>()));
    }
    const double skip = num("skip", 0.0);
    double t_enter = 0.0;
    for (std::size_t r = 0; r < n; ++r) {
      if (r == 0 || ph[r] != ph[r - 1]) t_enter = t[r];
      sel[r] = (want.empty() || want.count(static_cast<int>(ph[r]))) && t[r] - t_enter >= skip - 1e-9;
    }
    return sel;
  }
};

// Longest run of ticks without simulator contact force after the first contact: [begin, end).
std::pair<std::size_t, std::size_t> flight(const Trace& tr) {
  const std::vector<double>& f = tr.col("sim_fn");
  std::size_t best_b = 0, best_e = 0, b = 0;
  bool touched = false, in = false;
  for (std::size_t r = 0; r <= f.size(); ++r) {
    const bool air = r < f.size() && f[r] <= kNoForce;
    if (r < f.size() && !air) touched = true;
    if (air && touched && !in) {
      in = true;
      b = r;
    } else if (!air && in) {
      in = false;
      if (r - b > best_e - best_b) {
        best_b = b;
        best_e = r;
      }
    }
  }
  return {best_b, best_e};
}

double compute(const Ctx& c) {
  const std::string& k = c.m.kind;
  const Trace& tr = c.tr;
  const std::vector<bool> sel = c.selected();
  auto in_contact = [&](std::size_t r) { return c.col("sim_fn")[r] > kNoForce; };
  auto sim_fn_at = [&](std::size_t r) { return c.col("sim_fn")[r]; };
  if (k == "force_error_rms" || k == "force_error_max" || k == "force_prediction_rms" ||
      k == "force_prediction_max") {
    const bool pred = k.rfind("force_prediction", 0) == 0;
    const std::vector<double>& ref = pred ? c.col("ctrl_fn") : c.col("tgt_" + c.str("task") + "_f");
    double sq = 0.0, mx = 0.0;
    std::size_t cnt = 0;
    for (std::size_t r = 0; r < c.n; ++r) {
      if (!sel[r] || !in_contact(r)) continue;
      const double e = std::abs(sim_fn_at(r) - ref[r]);
      sq += e * e;
      mx = std::max(mx, e);
      ++cnt;
    }
    if (cnt == 0) return std::numeric_limits<double>::infinity();  // never in contact: fails
    return k.ends_with("_rms") ? std::sqrt(sq / static_cast<double>(cnt)) : mx;
  }
  if (k == "mode_fraction") {
    const std::string mode = c.str("mode");
    const std::vector<double>& st = c.col("n_stick");
    const std::vector<double>& sl = c.col("n_slide");
    std::size_t cnt = 0, good = 0;
    for (std::size_t r = 0; r < c.n; ++r) {
      if (!sel[r] || !in_contact(r)) continue;
      ++cnt;
      const double want = mode == "slide" ? sl[r] : st[r];
      const double other = mode == "slide" ? st[r] : sl[r];
      good += want >= 1 && other == 0;
    }
    return cnt ? static_cast<double>(good) / static_cast<double>(cnt) : 0.0;
  }
  if (k == "contact_fraction") {  // fraction of selected ticks with simulator contact force
    std::size_t cnt = 0, good = 0;
    for (std::size_t r = 0; r < c.n; ++r)
      if (sel[r]) {
        ++cnt;
        good += in_contact(r);
      }
    return cnt ? static_cast<double>(good) / static_cast<double>(cnt) : 0.0;
  }
  if (k == "path_error_rms" || k == "path_error_max") {
    // Tracked frame versus the task's position target: horizontal (axes: xy, the default: the
    // tangential error on a table) or 3D (axes: xyz).
    const std::string t = c.str("task");
    const bool xyz = c.m.params["axes"] && c.m.params["axes"].as<std::string>() == "xyz";
    const std::vector<double>&fx = c.col("frame_x"), &fy = c.col("frame_y"), &fz = c.col("frame_z");
    const std::vector<double>&tx = c.col("tgt_" + t + "_x"), &ty = c.col("tgt_" + t + "_y"),
          &tz = c.col("tgt_" + t + "_z");
    double sq = 0.0, mx = 0.0;
    std::size_t cnt = 0;
    for (std::size_t r = 0; r < c.n; ++r) {
      if (!sel[r]) continue;
      const double e = std::hypot(fx[r] - tx[r], fy[r] - ty[r], xyz ? fz[r] - tz[r] : 0.0);
      sq += e * e;
      mx = std::max(mx, e);
      ++cnt;
    }
    if (cnt == 0) c.fail("no tick selected");
    return k == "path_error_rms" ? std::sqrt(sq / static_cast<double>(cnt)) : mx;
  }
  if (k == "apex_height" || k == "apex_error") {
    const std::vector<double>& z = c.col("base_z");
    double mx = -std::numeric_limits<double>::infinity();
    for (std::size_t r = 0; r < c.n; ++r)
      if (sel[r]) mx = std::max(mx, z[r]);
    // Heights above the first tick's (the robot standing at rest).
    mx -= c.n ? z[0] : 0.0;
    if (k == "apex_height") return mx;
    if (!c.m.params["target"]) c.fail("needs 'target' (m, above the starting height)");
    return std::abs(mx - c.num("target", 0.0));
  }
  if (k == "max_of") {  // max of a column over the selected ticks
    const std::vector<double>& x = c.col(c.str("column"));
    double mx = -std::numeric_limits<double>::infinity();
    for (std::size_t r = 0; r < c.n; ++r)
      if (sel[r]) mx = std::max(mx, std::abs(x[r]));
    return mx;
  }
  if (k == "phase_duration") {  // how long the script stayed in one phase (an `until:` phase's end)
    const int idx = c.phase_index(c.str("phase"));
    const std::vector<double>& ph = tr.col("phase");
    const auto ticks = std::count(ph.begin(), ph.end(), static_cast<double>(idx));
    // A phase the run never reached has no duration: it fails a bound.
    return ticks > 0 ? static_cast<double>(ticks) * c.dt : std::numeric_limits<double>::infinity();
  }
  c.col("sim_fn");  // the remaining kinds need the simulator's forces
  const auto [fb, fe] = flight(tr);
  if (k == "flight_time") return static_cast<double>(fe - fb) * c.dt;
  if (k == "contacts_broken_by_controller") {
    // Distinct contact frames the controller predicted to break just before lift-off, while the
    // simulator still carried force on them: the controller chose to leave the ground.
    if (fe == fb) return 0.0;
    const std::size_t w = static_cast<std::size_t>(std::lround(c.num("window", 0.02) / c.dt));
    std::set<int> frames;
    for (std::size_t r = fb > w ? fb - w : 0; r <= fb && r < c.n; ++r)
      for (int s = 0; tr.column("mode" + std::to_string(s)) >= 0; ++s)
        if (tr.col("mode" + std::to_string(s))[r] == 1.0)
          frames.insert(static_cast<int>(tr.col("cframe" + std::to_string(s))[r]));
    return static_cast<double>(frames.size());
  }
  if (k == "contacts_remade" || k == "loaded_at_end" || k == "sticking_at_end") {
    // Over the final window, the fewest simulator contacts resting on the surface (gap <= 1 mm:
    // contacts_remade) or carrying load (>= 1 N: loaded_at_end), or the fewest the controller
    // predicts sticking (sticking_at_end): the robot stands again.
    const std::size_t w = static_cast<std::size_t>(std::lround(c.num("window", 0.1) / c.dt));
    const std::vector<double>& st = tr.col(k == "contacts_remade" ? "sim_touching"
                                           : k == "loaded_at_end" ? "sim_loaded"
                                                                  : "n_stick");
    double mn = std::numeric_limits<double>::infinity();
    for (std::size_t r = c.n > w ? c.n - w : 0; r < c.n; ++r) mn = std::min(mn, st[r]);
    return c.n ? mn : 0.0;
  }
  if (k == "landing_orientation_error") {
    if (fe == fb) return std::numeric_limits<double>::infinity();
    const std::vector<double>& e = c.col("ori_err_" + c.str("task"));
    const std::size_t w = static_cast<std::size_t>(std::lround(c.num("window", 0.5) / c.dt));
    double mx = 0.0;
    for (std::size_t r = fe; r < c.n && r < fe + w; ++r) mx = std::max(mx, e[r]);
    return mx;
  }
  c.fail("unknown metric kind '" + k + "'");
}

}  // namespace

nlohmann::json summarize(const Scenario& sc, const Trace& tr, const std::string& mode, bool allow_missing) {
  nlohmann::json j;
  j["scenario"] = sc.name;
  j["file"] = sc.file.string();
  j["mode"] = mode;
  j["ticks"] = tr.rows();
  const std::size_t n = tr.rows();
  const std::vector<double>& t = tr.col("t");
  const double dt = n > 1 ? t[1] - t[0] : 1e-3;
  j["duration_s"] = static_cast<double>(n) * dt;
  nlohmann::json params = nlohmann::json::object();
  if (const YAML::Node p = sc.root["parameters"])
    for (const auto& kv : p) {
      try {
        params[kv.first.as<std::string>()] = kv.second.as<double>();
      } catch (const YAML::Exception&) {
        params[kv.first.as<std::string>()] = kv.second.as<std::string>();
      }
    }
  j["parameters"] = params;

  // Solver and loop statistics (every scenario).
  std::map<std::string, int> status, solver_status;
  const std::vector<double>&cs = tr.col("ctrl_status"), &ss = tr.col("solver_status");
  int failures = 0, overruns = 0, sim_not_converged = 0;
  for (std::size_t r = 0; r < n; ++r) {
    const auto s = static_cast<control::StepStatus>(static_cast<int>(cs[r]));
    ++status[control::to_string(s)];
    ++solver_status[qpcc::to_string(static_cast<qpcc::Status>(static_cast<int>(ss[r])))];
    failures += s == control::StepStatus::kInvalidInput || s == control::StepStatus::kNumericalFailure;
    overruns += tr.col("step_us")[r] > sc.overrun_us;
    if (tr.column("sim_status") >= 0)
      sim_not_converged +=
          tr.col("sim_status")[r] == static_cast<double>(sim::StepStatus::kSolverNotConverged);
  }
  double max_pen = 0.0;
  if (tr.column("sim_penetration") >= 0)
    for (double p : tr.col("sim_penetration")) max_pen = std::max(max_pen, p);
  nlohmann::json solver;
  solver["status"] = status;
  solver["solver_status"] = solver_status;
  solver["iterations"] = stats(tr.col("iterations"));
  solver["solve_time_us"] = stats(tr.col("solve_us"));
  solver["step_time_us"] = stats(tr.col("step_us"));
  solver["primal_residual"] = stats(tr.col("primal_residual"));
  solver["dual_residual"] = stats(tr.col("dual_residual"));
  solver["ncp_complementarity"] = stats(tr.col("complementarity"));
  solver["overruns"] = overruns;
  solver["overrun_threshold_us"] = sc.overrun_us;
  j["solver"] = solver;
  j["simulator"] = {{"steps_not_converged", sim_not_converged}, {"max_penetration_m", max_pen}};
  const double not_ok = n ? 1.0 - static_cast<double>(status["ok"]) / static_cast<double>(n) : 0.0;
  const std::map<std::string, double> scalars = {{"failures", failures},
                                                 {"overruns", overruns},
                                                 {"not_converged_fraction", not_ok},
                                                 {"max_penetration", max_pen}};

  bool passed = true;
  nlohmann::json metrics = nlohmann::json::object();
  std::vector<std::string> unavailable;
  for (const MetricSpec& m : sc.metrics) {
    double v = 0.0;
    const bool sim_only = m.kind == "max_penetration" && tr.column("sim_penetration") < 0;
    try {
      if (sim_only) throw MissingColumn{"sim_penetration"};
      if (auto it = scalars.find(m.kind); it != scalars.end())
        v = it->second;
      else
        v = compute(Ctx{sc, tr, m, sc.file.string(), n, dt, allow_missing});
    } catch (const MissingColumn& miss) {
      // Not measurable in this run (e.g. simulator forces in process mode): listed, not passed.
      metrics[m.name] = {{"value", "unavailable"}, {"ok", nullptr}, {"missing_column", miss.name}};
      unavailable.push_back(m.name);
      continue;
    }
    bool ok = std::isfinite(v) || (!m.max && !m.min);
    if (m.max && !(v <= *m.max)) ok = false;
    if (m.min && !(v >= *m.min)) ok = false;
    nlohmann::json e = {{"value", std::isfinite(v) ? nlohmann::json(v) : nlohmann::json("inf")}, {"ok", ok}};
    if (m.max) e["max"] = *m.max;
    if (m.min) e["min"] = *m.min;
    if (m.params["unit"]) e["unit"] = m.params["unit"].as<std::string>();
    metrics[m.name] = e;
    passed = passed && ok;
  }
  j["metrics"] = metrics;
  if (!unavailable.empty()) j["unavailable_metrics"] = unavailable;
  j["passed"] = passed;
  return j;
}

}  // namespace ciid::scenario
