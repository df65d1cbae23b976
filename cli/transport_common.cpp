#include "transport_common.hpp"

#include <csignal>
#include <cstdlib>
#include <iostream>

#include "command_registry.hpp"

namespace ciid::cli {

namespace msg = transport::msg;
using nlohmann::json;

void add_dds_options(CLI::App* cmd, DdsOptions& o) {
  o.domain = transport::default_domain();
  cmd->add_option("--domain", o.domain, "DDS domain id (default $CIID_DDS_DOMAIN or 0)")
      ->check(CLI::Range(0, 232));
  cmd->add_option("--profile", o.profile, "Fast DDS XML profile (default: built-in, SHM + 127.0.0.1 only)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--namespace", o.ns, "Topic namespace: rt/<namespace>/ciid/...");
  cmd->add_option("--wait", o.wait_s, "Seconds to wait for the other side (default 3)")
      ->check(CLI::NonNegativeNumber);
}

transport::Participant make_participant(const DdsOptions& o, const std::string& name) {
  transport::ParticipantOptions p;
  p.domain = o.domain;
  p.profile_file = o.profile;
  p.ns = o.ns;
  p.name = name;
  return transport::Participant(p);
}

std::chrono::milliseconds wait_time(const DdsOptions& o) {
  return std::chrono::milliseconds(static_cast<long long>(o.wait_s * 1000.0));
}

void nobody_there(const std::string& cmd, const std::string& role, const std::string& topic,
                  const DdsOptions& o) {
  std::cerr << "ciid " << cmd << ": no " << role << " on " << topic << " (domain " << o.domain
            << (o.profile.empty() ? ", built-in profile" : ", profile " + o.profile) << ") after " << o.wait_s
            << " s. Is " << (role == "publisher" ? "ciidd (or ciid-sim) running" : "ciidd running")
            << " with the same --domain and --namespace?\n";
  throw Exit{1};
}

namespace {
volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_interrupt(int) { g_interrupted = 1; }
}  // namespace

void install_interrupt_handler() {
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
}
bool interrupted() { return g_interrupted != 0; }

std::vector<double> parse_csv(const std::string& option, const std::string& text) {
  std::vector<double> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = text.find(',', start);
    const std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != 0)
      throw CLI::ValidationError(option, "'" + item + "' is not a number (expected comma-separated numbers)");
    out.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

namespace {

template <class A>
json first(const A& a, std::size_t n) {
  json j = json::array();
  for (std::size_t i = 0; i < n && i < a.size(); ++i) j.push_back(a[i]);
  return j;
}
template <class A>
json all(const A& a) {
  return first(a, a.size());
}
template <class A>
json rows(const A& a, std::size_t n) {
  json j = json::array();
  for (std::size_t i = 0; i < n && i < a.size(); ++i) j.push_back(all(a[i]));
  return j;
}
json header(const msg::MsgHeader& h) { return {{"seq", h.seq()}, {"stamp_ns", h.stamp_ns()}}; }
json base(const msg::BaseState& b) {
  return {{"position", all(b.position())},
          {"orientation_xyzw", all(b.orientation())},
          {"linear_velocity", all(b.linear_velocity())},
          {"angular_velocity", all(b.angular_velocity())}};
}
const char* mode_str(std::uint32_t m) {
  const char* s = transport::mode_name(m);
  return s ? s : "unknown";
}

}  // namespace

json to_json(const msg::RobotState& s) {
  const auto& j = s.joints();
  json out = {{"header", header(s.header())},
              {"n", j.n()},
              {"position", first(j.position(), j.n())},
              {"velocity", first(j.velocity(), j.n())},
              {"effort", first(j.effort(), j.n())}};
  if (s.has_base()) out["base"] = base(s.base());
  return out;
}
json to_json(const msg::BaseStateStamped& s) {
  return {{"header", header(s.header())}, {"base", base(s.base())}};
}
json to_json(const msg::MotorCommand& s) {
  return {{"header", header(s.header())},     {"n", s.n()},
          {"mode", mode_str(s.mode())},       {"tau_ff", first(s.tau_ff(), s.n())},
          {"q_des", first(s.q_des(), s.n())}, {"v_des", first(s.v_des(), s.n())},
          {"kp", first(s.kp(), s.n())},       {"kd", first(s.kd(), s.n())}};
}
json to_json(const msg::TaskTargets& s) {
  json tasks = json::array();
  for (std::uint32_t i = 0; i < s.n() && i < msg::MAX_TASKS; ++i) {
    const auto& t = s.tasks()[i];
    json tj = {{"name", std::string(transport::get_name(t.name()))},
               {"kind", t.kind()},
               {"active", t.active() != 0},
               {"position", all(t.position())},
               {"orientation_xyzw", all(t.orientation())},
               {"linear_velocity", all(t.linear_velocity())},
               {"angular_velocity", all(t.angular_velocity())},
               {"force", all(t.force())}};
    if (t.gains_override()) tj["gains"] = {{"kp", t.kp()}, {"kd", t.kd()}, {"weight", t.weight()}};
    tasks.push_back(tj);
  }
  return {{"header", header(s.header())}, {"tasks", tasks}};
}
json to_json(const msg::ModeRequest& s) {
  return {{"header", header(s.header())},
          {"mode", mode_str(s.mode())},
          {"source", std::string(transport::get_name(s.source()))}};
}
json to_json(const msg::Diagnostics& s) {
  const std::size_t nc = std::min<std::size_t>(s.n_contacts(), msg::MAX_CONTACTS);
  return {{"header", header(s.header())},
          {"mode", mode_str(s.mode())},
          {"ticks", s.ticks()},
          {"overruns", s.overruns()},
          {"samples_rejected", s.samples_rejected()},
          {"samples_lost", s.samples_lost()},
          {"listener_exceptions", s.listener_exceptions()},
          {"rate_hz", s.rate_hz()},
          {"period_us",
           {{"mean", s.period_mean_us()},
            {"min", s.period_min_us()},
            {"max", s.period_max_us()},
            {"jitter", s.period_jitter_us()}}},
          {"wakeup_latency_us",
           {{"p50", s.wakeup_latency_p50_us()},
            {"p99", s.wakeup_latency_p99_us()},
            {"max", s.wakeup_latency_max_us()}}},
          {"tick_duration_us",
           {{"p50", s.tick_duration_p50_us()},
            {"p99", s.tick_duration_p99_us()},
            {"max", s.tick_duration_max_us()}}},
          {"solve_time_us",
           {{"p50", s.solve_time_p50_us()}, {"p99", s.solve_time_p99_us()}, {"max", s.solve_time_max_us()}}},
          {"solver_status", s.solver_status()},
          {"iterations", {{"inner", s.inner_iterations()}, {"outer", s.outer_iterations()}}},
          {"residuals",
           {{"primal", s.primal_residual()},
            {"dual", s.dual_residual()},
            {"complementarity", s.complementarity()}}},
          {"contact_mode", first(s.contact_mode(), nc)},
          {"contact_force", rows(s.contact_force(), nc)}};
}
json to_json(const msg::Trace& s) {
  const std::size_t nj = std::min<std::size_t>(s.n_joints(), msg::MAX_JOINTS);
  const std::size_t nt = std::min<std::size_t>(s.n_tasks(), msg::MAX_TASKS);
  const std::size_t nc = std::min<std::size_t>(s.n_contacts(), msg::MAX_CONTACTS);
  return {{"header", header(s.header())},
          {"time", s.time()},
          {"mode", mode_str(s.mode())},
          {"q", first(s.q(), nj)},
          {"v", first(s.v(), nj)},
          {"tau", first(s.tau(), nj)},
          {"base", base(s.base())},
          {"task_kind", first(s.task_kind(), nt)},
          {"task_target", rows(s.task_target(), nt)},
          {"task_measured", rows(s.task_measured(), nt)},
          {"contact_mode", first(s.contact_mode(), nc)},
          {"contact_impulse", rows(s.contact_impulse(), nc)},
          {"measured_force", rows(s.measured_force(), nc)},
          {"measured_force_valid", first(s.measured_force_valid(), nc)},
          {"solver_status", s.solver_status()},
          {"iterations", {{"inner", s.inner_iterations()}, {"outer", s.outer_iterations()}}},
          {"residuals",
           {{"primal", s.primal_residual()},
            {"dual", s.dual_residual()},
            {"complementarity", s.complementarity()}}},
          {"solve_time_us", s.solve_time_us()},
          {"tick_duration_us", s.tick_duration_us()},
          {"wakeup_latency_us", s.wakeup_latency_us()}};
}

}  // namespace ciid::cli
