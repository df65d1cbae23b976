// `ciid record --duration S --out FILE.csv`: the trace topic to CSV, one row per tick. Columns are
// fixed by the first sample's joint, task and contact counts (they are fixed at the daemon's
// configure time); ticks lost in transport are counted (sequence gaps) and reported.
//
// Which reader: a lockstep daemon writes its trace RELIABLE (KEEP_ALL), a real-time one BEST_EFFORT
// (docs/daemon.md). The writer's QoS decides: the recorder first offers a reliable reader, which
// matches only a reliable writer; a best-effort writer reports it as incompatible, and the
// recorder then takes the best-effort stream reader instead (which would also match a reliable
// writer, but without flow control: a recorder that falls behind would lose ticks). When the
// reliable recorder falls behind it stops taking delivery, and the lockstep daemon waits for it
// (ReliableTraceReader).
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <thread>

#include <ciid_msgsPubSubTypes.h>

#include "ciid/transport/handoff.hpp"
#include "command_registry.hpp"
#include "transport_common.hpp"

namespace {

namespace tr = ciid::transport;
namespace msg = ciid::transport::msg;
namespace dds = eprosima::fastdds::dds;
using namespace std::chrono_literals;

bool rc_ok(const eprosima::fastrtps::types::ReturnCode_t& rc) {
  return rc() == static_cast<std::uint32_t>(eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK);
}

// The trace over a RELIABLE, KEEP_ALL reader (the lockstep daemon's writer). Its listener moves
// each sample into a queue the recording thread pops; when that queue is full the listener waits
// for room instead of dropping. Waiting there holds up the thread that delivers, so nothing more
// arrives and the daemon's writer, left with unacknowledged samples, holds the lockstep run back:
// a recorder that falls behind slows the run, it does not lose ticks. (Leaving samples in the
// reader's own history instead does not work with Fast DDS 2.9: once that history was full the
// reader got nothing more, tests/daemon/reliable_trace_test.cpp.)
class ReliableTraceReader : dds::DataReaderListener {
 public:
  static constexpr int kHistory = 1024;

  explicit ReliableTraceReader(tr::Participant& p)
      : participant_(p), queue_(std::make_unique<tr::SpscRing<msg::Trace, tr::kQueueCapacity>>()) {
    dds::Topic* topic = p.topic(tr::TopicOf<msg::Trace>::spec, std::make_unique<msg::TracePubSubType>());
    subscriber_ = p.native()->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
    dds::DataReaderQos q = dds::DATAREADER_QOS_DEFAULT;
    q.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
    q.durability().kind = dds::VOLATILE_DURABILITY_QOS;
    q.history().kind = dds::KEEP_ALL_HISTORY_QOS;
    q.resource_limits().max_samples = kHistory;
    q.resource_limits().max_instances = 1;
    q.resource_limits().max_samples_per_instance = kHistory;
    if (!p.options().data_sharing) q.data_sharing().off();
    if (subscriber_ != nullptr)
      reader_ = subscriber_->create_datareader(topic, q, this, dds::StatusMask::data_available());
    if (reader_ == nullptr) {
      std::cerr << "ciid record: could not create a reliable reader on " << topic->get_name() << "\n";
      throw ciid::cli::Exit{1};
    }
  }
  ~ReliableTraceReader() override {
    closing_ = true;  // a listener waiting for room gives up
    reader_->set_listener(nullptr);
    {
      std::lock_guard lock(listener_mutex_);  // a running callback finishes first
    }
    subscriber_->delete_datareader(reader_);
    participant_.native()->delete_subscriber(subscriber_);
  }
  ReliableTraceReader(const ReliableTraceReader&) = delete;
  ReliableTraceReader& operator=(const ReliableTraceReader&) = delete;

  bool matched() const {
    dds::SubscriptionMatchedStatus s;
    return rc_ok(reader_->get_subscription_matched_status(s)) && s.current_count > 0;
  }
  // A writer was found whose QoS this reader cannot match: a best-effort (real-time) trace.
  bool incompatible() const {
    dds::RequestedIncompatibleQosStatus s;
    return rc_ok(reader_->get_requested_incompatible_qos_status(s)) && s.total_count > 0;
  }
  // Recording thread: the next valid sample, false when none is waiting.
  bool pop(msg::Trace& t) { return queue_->pop(t); }
  std::uint64_t lost() const { return lost_.load(); }
  std::uint64_t invalid() const { return invalid_.load(); }

 private:
  void on_data_available(dds::DataReader* r) override {
    std::lock_guard lock(listener_mutex_);
    dds::SampleInfo info;
    while (rc_ok(r->take_next_sample(&scratch_, &info))) {
      if (!info.valid_data) continue;
      // Sequence gaps: samples the daemon itself dropped (a bounded wait for us expired).
      if (seen_ && scratch_.header().seq() > last_seq_ + 1) lost_ += scratch_.header().seq() - last_seq_ - 1;
      seen_ = true;
      last_seq_ = scratch_.header().seq();
      if (tr::validate(scratch_, tr::Limits{}) != tr::Reject::none) {
        ++invalid_;
        continue;
      }
      while (!queue_->push(scratch_) && !closing_) std::this_thread::sleep_for(1ms);
    }
  }

  tr::Participant& participant_;
  dds::Subscriber* subscriber_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  std::unique_ptr<tr::SpscRing<msg::Trace, tr::kQueueCapacity>> queue_;
  std::mutex listener_mutex_;  // Fast DDS may call the listener from more than one thread
  msg::Trace scratch_{};
  bool seen_ = false;
  std::uint64_t last_seq_ = 0;
  std::atomic<std::uint64_t> lost_{0}, invalid_{0};
  std::atomic<bool> closing_{false};
};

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
  // Reliable first; the writer's answer (matched or incompatible) says which daemon this is.
  auto reliable = std::make_unique<ReliableTraceReader>(participant);
  const auto wait_end = std::chrono::steady_clock::now() + ciid::cli::wait_time(a.dds);
  while (!reliable->matched() && !reliable->incompatible() && std::chrono::steady_clock::now() < wait_end)
    std::this_thread::sleep_for(1ms);
  std::unique_ptr<tr::Subscriber<msg::Trace>> stream;
  if (!reliable->matched()) {
    reliable.reset();
    tr::SubscriberOptions<msg::Trace> o;
    o.queue = true;
    stream = std::make_unique<tr::Subscriber<msg::Trace>>(participant, o);
    const auto left = std::max(
        std::chrono::milliseconds(1),
        std::chrono::duration_cast<std::chrono::milliseconds>(wait_end - std::chrono::steady_clock::now()));
    if (!stream->wait_for_matched(1, left))
      ciid::cli::nobody_there("record", "publisher", stream->topic_name(), a.dds);
  }
  auto next = [&](msg::Trace& sample) { return reliable ? reliable->pop(sample) : stream->pop(sample); };
  const std::string topic =
      reliable ? tr::full_topic_name(a.dds.ns, tr::TopicOf<msg::Trace>::spec.name) : stream->topic_name();
  msg::Trace t;
  Shape shape;
  std::uint64_t rows = 0, first_stamp = 0, shape_changes = 0;
  const auto give_up = std::chrono::steady_clock::now() + ciid::cli::wait_time(a.dds) + 1s;
  const auto duration_ns = static_cast<std::uint64_t>(a.duration_s * 1e9);
  bool done = false;
  while (!done && !ciid::cli::interrupted()) {
    if (!next(t)) {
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
  std::uint64_t lost = 0, dropped = 0, invalid = 0;
  if (reliable) {
    lost = reliable->lost();  // only what the daemon itself dropped (a bounded wait expired)
    invalid = reliable->invalid();
  } else {
    const auto c = stream->counters();
    lost = c.lost;
    dropped = c.queue_dropped;
    invalid = c.rejected;
  }
  std::cout << "recorded " << rows << " ticks to " << a.out << " (" << lost << " lost in transport, "
            << dropped << " dropped by the recorder, " << invalid << " invalid";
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
