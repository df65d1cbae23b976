// `ciid record --duration S --out FILE.csv`: the trace topic to CSV, one row per tick. Columns are
// fixed by the first sample's joint, task and contact counts (they are fixed at the daemon's
// configure time); ticks lost in transport are counted (sequence gaps) and reported.
//
// Which reader: a lockstep daemon writes its trace RELIABLE (KEEP_ALL), a real-time one BEST_EFFORT
// (docs/daemon.md). The writer's QoS decides: the recorder first offers a lossless reader
// (SubscriberOptions::lossless: RELIABLE, KEEP_ALL), which matches only a reliable writer; a
// best-effort writer reports it as incompatible, and the recorder then takes the best-effort
// stream reader instead (which would also match a reliable writer, but without flow control: a
// recorder that falls behind would lose ticks). When the lossless recorder falls behind, its
// listener waits for room in the queue, and the lockstep daemon waits for it in turn.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <thread>

#include "command_registry.hpp"
#include "transport_common.hpp"

namespace {

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
using namespace std::chrono_literals;

struct RecordArgs {
  ciid::cli::DdsOptions dds;
  double duration_s = 10.0;
  std::string out;
};

struct Shape {
  std::uint32_t joints = 0, tasks = 0, contacts = 0;
};

void write_header(std::ostream& o, const Shape& s) {
  o << "seq,stamp_ns,time,mode,solver_status,inner_iterations,outer_iterations,primal_residual,dual_residual,"
       "complementarity,solve_time_us,tick_duration_us,wakeup_latency_us";
  for (const char* v : {"q", "v", "tau"})
    for (std::uint32_t j = 0; j < s.joints; ++j) o << ',' << v << j;
  o << ",base_px,base_py,base_pz,base_qx,base_qy,base_qz,base_qw,base_vx,base_vy,base_vz,base_wx,base_wy,"
       "base_wz";
  for (std::uint32_t t = 0; t < s.tasks; ++t) {
    o << ",task" << t << "_kind";
    for (std::uint32_t k = 0; k < msg::TASK_VALUES; ++k) o << ",task" << t << "_target" << k;
    for (std::uint32_t k = 0; k < msg::TASK_VALUES; ++k) o << ",task" << t << "_measured" << k;
  }
  for (std::uint32_t c = 0; c < s.contacts; ++c) {
    o << ",contact" << c << "_mode";
    for (const char* ax : {"x", "y", "z"}) o << ",contact" << c << "_impulse_" << ax;
    for (const char* ax : {"x", "y", "z"}) o << ",contact" << c << "_force_" << ax;
    o << ",contact" << c << "_force_valid";
  }
  o << '\n';
}

// Full precision, and empty cells for NaN (plotting tools read those as missing).
void num(std::ostream& o, double v) {
  o << ',';
  if (std::isnan(v)) return;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  o << buf;
}

void write_row(std::ostream& o, const msg::Trace& t, const Shape& s) {
  o << t.header().seq() << ',' << t.header().stamp_ns();
  num(o, t.time());
  o << ',' << t.mode() << ',' << t.solver_status() << ',' << t.inner_iterations() << ','
    << t.outer_iterations();
  for (double v : {t.primal_residual(), t.dual_residual(), t.complementarity(), t.solve_time_us(),
                   t.tick_duration_us(), t.wakeup_latency_us()})
    num(o, v);
  for (const auto* a : {&t.q(), &t.v(), &t.tau()})
    for (std::uint32_t j = 0; j < s.joints; ++j) num(o, (*a)[j]);
  const auto& b = t.base();
  for (double v : b.position()) num(o, v);
  for (double v : b.orientation()) num(o, v);
  for (double v : b.linear_velocity()) num(o, v);
  for (double v : b.angular_velocity()) num(o, v);
  for (std::uint32_t k = 0; k < s.tasks; ++k) {
    o << ',' << static_cast<unsigned>(t.task_kind()[k]);
    for (double v : t.task_target()[k]) num(o, v);
    for (double v : t.task_measured()[k]) num(o, v);
  }
  for (std::uint32_t c = 0; c < s.contacts; ++c) {
    o << ',' << static_cast<unsigned>(t.contact_mode()[c]);
    for (double v : t.contact_impulse()[c]) num(o, v);
    const bool valid = t.measured_force_valid()[c] != 0;
    for (double v : t.measured_force()[c]) num(o, valid ? v : NAN);
    o << ',' << (valid ? 1 : 0);
  }
  o << '\n';
}

void run_record(const RecordArgs& a) {
  ciid::cli::install_interrupt_handler();
  std::ofstream out(a.out);
  if (!out) {
    std::cerr << "ciid record: cannot write " << a.out << "\n";
    throw ciid::cli::Exit{1};
  }
  auto participant = ciid::cli::make_participant(a.dds, "ciid-record");
  // Lossless first; the writer's answer (matched or incompatible) says which daemon this is.
  tr::SubscriberOptions<msg::Trace> o;
  o.queue = true;
  o.lossless = true;
  auto sub = std::make_unique<tr::Subscriber<msg::Trace>>(participant, o);
  const auto wait_end = std::chrono::steady_clock::now() + ciid::cli::wait_time(a.dds);
  while (sub->matched() == 0 && sub->counters().incompatible == 0 &&
         std::chrono::steady_clock::now() < wait_end)
    std::this_thread::sleep_for(1ms);
  const bool reliable = sub->matched() > 0;
  if (!reliable) {
    sub.reset();
    o.lossless = false;
    sub = std::make_unique<tr::Subscriber<msg::Trace>>(participant, o);
    const auto left = std::max(
        std::chrono::milliseconds(1),
        std::chrono::duration_cast<std::chrono::milliseconds>(wait_end - std::chrono::steady_clock::now()));
    if (!sub->wait_for_matched(1, left))
      ciid::cli::nobody_there("record", "publisher", sub->topic_name(), a.dds);
  }
  const std::string topic = sub->topic_name();
  msg::Trace t;
  Shape shape;
  std::uint64_t rows = 0, first_stamp = 0, shape_changes = 0;
  const auto give_up = std::chrono::steady_clock::now() + ciid::cli::wait_time(a.dds) + 1s;
  const auto duration_ns = static_cast<std::uint64_t>(a.duration_s * 1e9);
  bool done = false;
  while (!done && !ciid::cli::interrupted()) {
    if (!sub->pop(t)) {
      if (rows == 0 && std::chrono::steady_clock::now() > give_up) {
        std::cerr << "ciid record: a publisher is matched on " << topic << " but sent nothing\n";
        throw ciid::cli::Exit{1};
      }
      std::this_thread::sleep_for(1ms);
      continue;
    }
    if (rows == 0) {
      if (t.lockstep() != 0 && t.tick() != 0)
        std::cerr << "ciid record: warning: joined the lockstep run at tick " << t.tick() << ": ticks 0-"
                  << t.tick() - 1 << " are not in the file\n";
      shape = {t.n_joints(), t.n_tasks(), t.n_contacts()};
      first_stamp = t.header().stamp_ns();
      write_header(out, shape);
    } else if (t.n_joints() != shape.joints || t.n_tasks() != shape.tasks ||
               t.n_contacts() != shape.contacts) {
      ++shape_changes;  // columns follow the first sample; extra entries are not written
    }
    // The time span is measured on the trace's own stamps (the daemon's clock), not on arrival.
    if (t.header().stamp_ns() - first_stamp >= duration_ns) {
      done = true;
      break;
    }
    write_row(out, t, shape);
    ++rows;
  }
  out.flush();
  // Lossless: lost is only what the daemon itself dropped (a bounded wait for us expired).
  const tr::SubscriberCounters c = sub->counters();
  std::cout << "recorded " << rows << " ticks to " << a.out << " (" << c.lost << " lost in transport, "
            << c.queue_dropped << " dropped by the recorder, " << c.rejected << " invalid";
  if (shape_changes) std::cout << ", " << shape_changes << " rows with other counts than the first";
  std::cout << ") from a " << (reliable ? "reliable (lockstep)" : "best-effort (real-time)") << " trace\n";
}

void add_record_command(CLI::App& app) {
  auto args = std::make_shared<RecordArgs>();
  auto* cmd = app.add_subcommand("record", "Record the trace topic to CSV, one row per tick");
  cmd->add_option("--duration", args->duration_s, "Seconds of trace to record (default 10)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--out", args->out, "CSV file to write")->required();
  ciid::cli::add_dds_options(cmd, args->dds);
  cmd->callback([args] { run_record(*args); });
}
const ciid::cli::Registrar registrar{"record", &add_record_command};

}  // namespace
