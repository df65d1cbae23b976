// `ciid target`: sets task targets, from options, from a YAML file, or streamed from a YAML file of
// timed waypoints. A TaskTargets sample updates the tasks it names (docs/topics.md).
//
//   ciid target --task ee --kind position --position 0.5,0,0.3
//   ciid target --file targets.yaml [--at-tick N]
//   ciid target --waypoints jump.yaml
//
// YAML: a target is a map {name, kind, position, orientation, velocity, angular_velocity, force,
// joints, kp, kd, weight, active}; --file takes {tasks: [target, ...]}; --waypoints takes
// {waypoints: [{t: seconds, tasks: [target, ...]}, ...]} with t increasing, streamed in time, or
// {waypoints: [{tick: N, tasks: [...]}, ...]} with tick increasing: sent at once on
// rt/ciid/target_schedule, each applied by the daemon at its tick (Trace.tick; exact in lockstep).
// --at-tick does the same for --task or --file.
#include <unistd.h>
#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <optional>
#include <thread>

#include "ciid/common/config_error.hpp"
#include "ciid/common/yaml_read.hpp"
#include "command_registry.hpp"
#include "transport_common.hpp"

namespace {

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace std::chrono_literals;

const std::map<std::string, std::uint32_t>& kinds() {
  static const std::map<std::string, std::uint32_t> k = {{"position", msg::TASK_FRAME_POSITION},
                                                         {"orientation", msg::TASK_FRAME_ORIENTATION},
                                                         {"pose", msg::TASK_FRAME_POSE},
                                                         {"base-pose", msg::TASK_BASE_POSE},
                                                         {"com", msg::TASK_COM},
                                                         {"posture", msg::TASK_POSTURE},
                                                         {"force", msg::TASK_CONTACT_FORCE},
                                                         {"contact-velocity", msg::TASK_CONTACT_VELOCITY},
                                                         {"angular-momentum", msg::TASK_ANGULAR_MOMENTUM}};
  return k;
}

// One task target as given on the command line or in YAML, before it becomes a TaskTarget.
struct TargetSpec {
  std::string name, kind = "position";
  std::string position, orientation, velocity, angular_velocity, force, joints;  // CSV on the command line
  double kp = NAN, kd = NAN, weight = NAN;
  bool inactive = false;
};

struct TargetArgs {
  ciid::cli::DdsOptions dds;
  TargetSpec one;
  std::string file, waypoints;
  std::optional<std::uint64_t> at_tick;  // --at-tick: scheduled, not immediate
};

// One sample to send: when (seconds from start, for time-stamped waypoints) or at which daemon
// tick (scheduled targets), and what.
struct Scheduled {
  double time = 0;
  std::optional<std::uint64_t> tick;
  msg::TaskTargets targets;
};

// Fewer than the schedule topic's KEEP_LAST 10 samples unacknowledged at a time: a reliable
// KEEP_LAST writer would otherwise overwrite a sample a reader has not yet received.
constexpr std::uint64_t kScheduleInFlight = 8;

template <std::size_t N>
void set_fixed(std::array<double, N>& dst, const std::vector<double>& v, const std::string& file,
               const std::string& key) {
  if (v.size() != N)
    throw ciid::ConfigError(file, key,
                            "expected " + std::to_string(N) + " numbers, got " + std::to_string(v.size()));
  std::copy(v.begin(), v.end(), dst.begin());
}

std::uint32_t kind_of(const std::string& kind, const std::string& file, const std::string& key) {
  const auto it = kinds().find(kind);
  if (it == kinds().end())
    throw ciid::ConfigError(
        file, key,
        "unknown task kind '" + kind +
            "' (position, orientation, pose, base-pose, com, posture, force, contact-velocity, "
            "angular-momentum)");
  return it->second;
}

void apply_gains(msg::TaskTarget& t, double kp, double kd, double weight, const std::string& file,
                 const std::string& key) {
  const int given = !std::isnan(kp) + !std::isnan(kd) + !std::isnan(weight);
  if (given == 0) return;
  // An override replaces all three, so all three must be given.
  if (given != 3) throw ciid::ConfigError(file, key, "a gain override needs kp, kd and weight together");
  t.gains_override(1);
  t.kp(kp);
  t.kd(kd);
  t.weight(weight);
}

msg::TaskTarget from_spec(const TargetSpec& s) {
  msg::TaskTarget t;
  t.orientation()[3] = 1.0;
  tr::set_name(t.name(), s.name);
  t.kind(kind_of(s.kind, "<command line>", "--kind"));
  t.active(s.inactive ? 0 : 1);
  auto csv = [](const std::string& opt, const std::string& v) { return ciid::cli::parse_csv(opt, v); };
  if (!s.position.empty())
    set_fixed(t.position(), csv("--position", s.position), "<command line>", "--position");
  if (!s.orientation.empty())
    set_fixed(t.orientation(), csv("--orientation", s.orientation), "<command line>", "--orientation");
  if (!s.velocity.empty())
    set_fixed(t.linear_velocity(), csv("--velocity", s.velocity), "<command line>", "--velocity");
  if (!s.angular_velocity.empty())
    set_fixed(t.angular_velocity(), csv("--angular-velocity", s.angular_velocity), "<command line>",
              "--angular-velocity");
  if (!s.force.empty()) set_fixed(t.force(), csv("--force", s.force), "<command line>", "--force");
  if (!s.joints.empty()) {
    const auto q = csv("--joints", s.joints);
    if (q.size() > msg::MAX_JOINTS)
      throw ciid::ConfigError("<command line>", "--joints", "more than 32 joints");
    std::copy(q.begin(), q.end(), t.joint_positions().begin());
  }
  apply_gains(t, s.kp, s.kd, s.weight, "<command line>", "--kp/--kd/--weight");
  return t;
}

template <std::size_t N>
void yaml_fixed(std::array<double, N>& dst, const YAML::Node& n, const std::string& file,
                const std::string& key) {
  if (!n) return;
  if (!n.IsSequence())
    throw ciid::ConfigError(file, key, "expected a list of " + std::to_string(N) + " numbers");
  std::vector<double> v;
  for (const auto& x : n) v.push_back(x.as<double>());
  set_fixed(dst, v, file, key);
}

msg::TaskTarget from_yaml(const YAML::Node& n, const std::string& file, const std::string& key) {
  msg::TaskTarget t;
  t.orientation()[3] = 1.0;
  try {
    if (!n["name"]) throw ciid::ConfigError(file, key + ".name", "missing");
    const auto name = n["name"].as<std::string>();
    if (name.empty() || name.size() >= msg::NAME_LEN)
      throw ciid::ConfigError(file, key + ".name", "must be 1 to 31 bytes");
    tr::set_name(t.name(), name);
    t.kind(kind_of(n["kind"] ? n["kind"].as<std::string>() : "position", file, key + ".kind"));
    t.active(n["active"] && !n["active"].as<bool>() ? 0 : 1);
    yaml_fixed(t.position(), n["position"], file, key + ".position");
    yaml_fixed(t.orientation(), n["orientation"], file, key + ".orientation");
    yaml_fixed(t.linear_velocity(), n["velocity"], file, key + ".velocity");
    yaml_fixed(t.angular_velocity(), n["angular_velocity"], file, key + ".angular_velocity");
    yaml_fixed(t.force(), n["force"], file, key + ".force");
    if (const auto q = n["joints"]) {
      if (!q.IsSequence() || q.size() > msg::MAX_JOINTS)
        throw ciid::ConfigError(file, key + ".joints", "expected a list of at most 32 numbers");
      for (std::size_t i = 0; i < q.size(); ++i) t.joint_positions()[i] = q[i].as<double>();
    }
    auto num = [&](const char* k) { return n[k] ? n[k].as<double>() : NAN; };
    apply_gains(t, num("kp"), num("kd"), num("weight"), file, key + ".kp/kd/weight");
  } catch (const YAML::Exception& e) {
    throw ciid::ConfigError(file, key, std::string("bad value: ") + e.what());
  }
  return t;
}

msg::TaskTargets targets_from_yaml(const YAML::Node& list, const std::string& file, const std::string& key) {
  if (!list || !list.IsSequence() || list.size() == 0)
    throw ciid::ConfigError(file, key, "expected a non-empty list of targets");
  if (list.size() > msg::MAX_TASKS) throw ciid::ConfigError(file, key, "more than 16 targets");
  msg::TaskTargets out;
  out.n(static_cast<std::uint32_t>(list.size()));
  for (std::size_t i = 0; i < list.size(); ++i)
    out.tasks()[i] = from_yaml(list[i], file, key + "[" + std::to_string(i) + "]");
  return out;
}

YAML::Node load(const std::string& file) { return ciid::detail::load_yaml_file(file); }

void check(const msg::TaskTargets& t, const std::string& source) {
  if (const auto why = tr::validate(t, tr::Limits{}); why != tr::Reject::none)
    throw ciid::ConfigError(source, "tasks",
                            std::string("targets would be rejected by the daemon: ") + tr::reject_name(why));
}

// Waypoints: all stamped with a time `t` (streamed in time) or all with a daemon `tick` (scheduled).
std::vector<Scheduled> waypoints_from_yaml(const std::string& file) {
  const auto root = load(file);
  const auto wps = root["waypoints"];
  if (!wps || !wps.IsSequence() || wps.size() == 0)
    throw ciid::ConfigError(file, "waypoints", "expected a non-empty list of {t, tasks} or {tick, tasks}");
  const bool by_tick = static_cast<bool>(wps[0]["tick"]);
  const char* stamp = by_tick ? "tick" : "t";
  std::vector<Scheduled> out;
  for (std::size_t i = 0; i < wps.size(); ++i) {
    const std::string key = "waypoints[" + std::to_string(i) + "]";
    if (wps[i]["t"] && wps[i]["tick"])
      throw ciid::ConfigError(file, key, "give t (seconds) or tick (daemon tick), not both");
    if (!wps[i][stamp])
      throw ciid::ConfigError(file, key + "." + stamp,
                              std::string("missing (") + (i == 0 ? "" : "waypoints[0] has it; ") +
                                  "every waypoint gives t, or every waypoint gives tick)");
    Scheduled s;
    try {
      if (by_tick)
        s.tick = wps[i]["tick"].as<std::uint64_t>();
      else
        s.time = wps[i]["t"].as<double>();
    } catch (const YAML::Exception&) {
      throw ciid::ConfigError(file, key + "." + stamp,
                              by_tick ? "expected a tick number (0 or more)" : "expected seconds");
    }
    if (!out.empty() && (by_tick ? !(*s.tick > *out.back().tick) : !(s.time > out.back().time)))
      throw ciid::ConfigError(file, key + "." + stamp,
                              by_tick ? "ticks must increase" : "times must increase");
    s.targets = targets_from_yaml(wps[i]["tasks"], file, key + ".tasks");
    out.push_back(s);
  }
  return out;
}

void run_target(const TargetArgs& a) {
  std::vector<Scheduled> schedule;
  if (!a.waypoints.empty()) {
    schedule = waypoints_from_yaml(a.waypoints);
  } else if (!a.file.empty()) {
    schedule.push_back({0.0, a.at_tick, targets_from_yaml(load(a.file)["tasks"], a.file, "tasks")});
  } else {
    if (a.one.name.empty()) {
      std::cerr << "ciid target: give --task NAME (with --kind and values), --file or --waypoints\n";
      throw ciid::cli::Exit{2};
    }
    msg::TaskTargets t;
    t.n(1);
    t.tasks()[0] = from_spec(a.one);
    schedule.push_back({0.0, a.at_tick, t});
  }
  for (const auto& s : schedule)
    check(s.targets, a.waypoints.empty() ? (a.file.empty() ? "<command line>" : a.file) : a.waypoints);

  // Scheduled targets go on their own topic (every sample kept, in order); the daemon queues them
  // until their tick. Immediate ones on rt/ciid/targets (latched: the freshest wins).
  const bool scheduled = schedule.front().tick.has_value();
  auto participant = ciid::cli::make_participant(a.dds, "ciid-target");
  tr::PublisherOptions po;
  if (scheduled) po.topic = tr::kTargetScheduleTopic;
  tr::Publisher<msg::TaskTargets> pub(participant, po);
  if (!pub.wait_for_matched(1, ciid::cli::wait_time(a.dds)))
    ciid::cli::nobody_there("target", "subscriber", pub.topic_name(), a.dds);
  ciid::cli::install_interrupt_handler();
  const auto start = std::chrono::steady_clock::now();
  std::uint64_t seq = 0;
  for (auto [time, tick, t] : schedule) {
    const auto due = start + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                 std::chrono::duration<double>(time));
    while (std::chrono::steady_clock::now() < due) {
      if (ciid::cli::interrupted()) return;
      std::this_thread::sleep_until(std::min(due, std::chrono::steady_clock::now() + 50ms));
    }
    if (scheduled && seq > 0 && seq % kScheduleInFlight == 0 &&
        !pub.wait_for_acknowledgments(ciid::cli::wait_time(a.dds))) {
      std::cerr << "ciid target: scheduled targets not acknowledged by every subscriber\n";
      throw ciid::cli::Exit{1};
    }
    t.apply_at_tick(tick.value_or(0));
    t.header().seq(++seq);
    t.header().stamp_ns(tr::monotonic_ns());
    if (!pub.write(t)) {
      std::cerr << "ciid target: DDS refused the targets\n";
      throw ciid::cli::Exit{1};
    }
  }
  if (!pub.wait_for_acknowledgments(ciid::cli::wait_time(a.dds))) {
    std::cerr << "ciid target: sent but not acknowledged by every subscriber\n";
    throw ciid::cli::Exit{1};
  }
  std::cout << "sent " << seq << " target update" << (seq == 1 ? "" : "s") << " to " << pub.matched()
            << " subscriber" << (pub.matched() == 1 ? "" : "s") << "\n";
}

void add_target_command(CLI::App& app) {
  auto args = std::make_shared<TargetArgs>();
  auto* cmd = app.add_subcommand("target", "Set task targets (options, YAML file, or timed waypoints)");
  auto& s = args->one;
  cmd->add_option("--task", s.name, "Task name (from the controller config)");
  std::vector<std::string> kind_names;
  for (const auto& [k, v] : kinds()) kind_names.push_back(k);
  cmd->add_option("--kind", s.kind,
                  "position, orientation, pose, base-pose, com, posture, force, contact-velocity or "
                  "angular-momentum (its target momentum in --angular-velocity, N m s)")
      ->check(CLI::IsMember(kind_names));
  cmd->add_option("--position", s.position, "x,y,z (m, world)");
  cmd->add_option("--orientation", s.orientation, "quaternion x,y,z,w");
  cmd->add_option("--velocity", s.velocity, "vx,vy,vz (m/s)");
  cmd->add_option("--angular-velocity", s.angular_velocity,
                  "wx,wy,wz (rad/s; for angular-momentum the momentum, N m s)");
  cmd->add_option("--force", s.force, "fx,fy,fz (N, world)");
  cmd->add_option("--joints", s.joints, "posture q1,q2,... (rad)");
  cmd->add_option("--kp", s.kp, "Gain override (with --kd and --weight)");
  cmd->add_option("--kd", s.kd, "Gain override");
  cmd->add_option("--weight", s.weight, "Weight override");
  cmd->add_flag("--inactive", s.inactive, "Switch the task off");
  auto* file = cmd->add_option("--file", args->file, "YAML file {tasks: [...]}")->check(CLI::ExistingFile);
  auto* waypoints = cmd->add_option("--waypoints", args->waypoints,
                                    "YAML file {waypoints: [{t, tasks}, ...]} streamed in time, or "
                                    "[{tick, tasks}, ...] scheduled at daemon ticks")
                        ->check(CLI::ExistingFile)
                        ->excludes(file);
  // CLI11 would wrap "-3" to a tick no run ever reaches.
  const CLI::Validator not_negative(
      [](const std::string& v) {
        return v.starts_with('-') ? "a daemon tick is >= 0, not " + v : std::string();
      },
      "TICK");
  cmd->add_option("--at-tick", args->at_tick,
                  "Apply at this daemon tick (Trace.tick; held in the daemon's target queue until then)")
      ->check(not_negative)
      ->excludes(waypoints);
  ciid::cli::add_dds_options(cmd, args->dds);
  cmd->callback([args] { run_target(*args); });
}
const ciid::cli::Registrar registrar{"target", &add_target_command};

}  // namespace
