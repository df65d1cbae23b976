#include "ciid/daemon/dds_io.hpp"

#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <thread>

#include "ciid/daemon/target_queue.hpp"
#include "ciid/transport/endpoints.hpp"
#include "ciid/transport/futex.hpp"
#include "ciid/transport/handoff.hpp"
#include "ciid/transport/participant.hpp"
#include "reliable_trace.hpp"

namespace ciid::daemon {

namespace msg = ciid::transport::msg;
namespace tr = ciid::transport;
using ciid::transport::Participant;
using ciid::transport::Publisher;
using ciid::transport::Subscriber;

DdsIoOptions dds_io_options(const DaemonConfig& c) {
  DdsIoOptions o;
  o.domain = static_cast<std::uint32_t>(c.dds.domain);
  o.profile_file = c.dds.profile.string();
  o.ns = c.dds.ns;
  o.data_sharing = c.dds.data_sharing;
  o.joints = c.motors.size();
  for (const auto& m : c.motors) o.limits.push_back(m.command);
  o.joint_io = c.io != IoMode::kCan;
  o.lockstep = c.lockstep.enabled;
  o.base_deadline_ns = c.safety.thresholds.state_deadline_ns;
  o.period_ns = c.loop.period_ns;
  o.target_queue = c.targets.queue;
  o.wait_for_targets = c.lockstep.enabled && c.lockstep.wait_for_targets;
  o.trace_block_ns = c.lockstep.timeout_ns;
  return o;
}

namespace {
std::uint32_t mode_code(Mode m) noexcept {
  switch (m) {
    case Mode::kConfigured:
      return msg::MODE_NONE;
    case Mode::kActive:
      return msg::MODE_ACTIVATE;
    case Mode::kHold:
      return msg::MODE_HOLD;
    case Mode::kDamping:
      return msg::MODE_DAMP;
    case Mode::kFault:
      return msg::MODE_FAULT;
  }
  return msg::MODE_NONE;
}
Request request_of(std::uint32_t mode) noexcept {
  switch (mode) {
    case msg::MODE_ACTIVATE:
      return Request::kActivate;  // in hold: resume
    case msg::MODE_HOLD:
      return Request::kHold;
    case msg::MODE_DAMP:
      return Request::kDamp;
    case msg::MODE_ESTOP:
      return Request::kEStop;
    case msg::MODE_RESET:
      return Request::kReset;
    default:
      return Request::kNone;
  }
}
double us(std::int64_t ns) { return static_cast<double>(ns) * 1e-3; }

// Lockstep state and command are reliable: in strict alternation one lost sample would stall the
// pair until the bounded wait expires. KEEP_LAST 10 never overwrites (one sample is in flight).
constexpr tr::TopicSpec kLockstepState{"ciid/state", tr::QosClass::diagnostics};
constexpr tr::TopicSpec kLockstepBase{"ciid/base_state", tr::QosClass::diagnostics};
constexpr tr::TopicSpec kLockstepCommand{"ciid/command", tr::QosClass::diagnostics};
// Listener → loop handoff of schedule samples; the loop drains it every tick (and while waiting
// in lockstep), so it holds what arrives within one tick. Full: dropped and counted.
constexpr std::size_t kScheduleHandoff = 32;
// While waiting, the last command is sent again this often: a sample written before the
// simulator's reader matched is gone (volatile), and the simulator ignores a command it has.
constexpr std::int64_t kResendNs = 100'000'000;
// Longest single futex sleep, so a stop request is seen promptly.
constexpr std::int64_t kMaxSleepNs = 10'000'000;

using ciid::transport::futex_wait;
using ciid::transport::futex_wake;
static_assert(sizeof(std::atomic<std::uint32_t>) == sizeof(std::uint32_t));

template <class T>
tr::SubscriberOptions<T> sync_options(const DdsIoOptions& o, std::atomic<std::uint32_t>* arrivals,
                                      const tr::TopicSpec& lockstep_spec) {
  tr::SubscriberOptions<T> s;
  s.limits.joints = static_cast<std::uint32_t>(o.joints);
  if (o.lockstep) {
    s.topic = lockstep_spec;
    // Listener thread, after the sample is in the loop-side buffer: wake the waiting loop.
    s.on_sample = [arrivals](const T&) {
      arrivals->fetch_add(1, std::memory_order_release);
      futex_wake(*arrivals);
    };
  }
  return s;
}

void to_input(const msg::TaskTargets& m, TargetsInput& out) noexcept {
  out.n = std::min<std::uint32_t>(m.n(), static_cast<std::uint32_t>(kMaxTasks));
  for (std::size_t i = 0; i < out.n; ++i) {
    const msg::TaskTarget& t = m.tasks()[i];
    TaskTargetInput& e = out.tasks[i];
    for (std::size_t k = 0; k < kNameLen; ++k) e.name[k] = static_cast<char>(t.name()[k]);
    e.name[kNameLen - 1] = 0;
    e.kind = static_cast<TaskKind>(t.kind());
    e.active = t.active() != 0;
    e.gains_override = t.gains_override() != 0;
    for (std::size_t k = 0; k < 3; ++k) {
      e.position[k] = t.position()[k];
      e.linear_velocity[k] = t.linear_velocity()[k];
      e.angular_velocity[k] = t.angular_velocity()[k];
      e.force[k] = t.force()[k];
      e.linear_acceleration[k] = t.linear_acceleration()[k];
      e.angular_acceleration[k] = t.angular_acceleration()[k];
    }
    for (std::size_t k = 0; k < 4; ++k) e.orientation[k] = t.orientation()[k];
    for (std::size_t k = 0; k < kMaxJoints; ++k) e.joint_positions[k] = t.joint_positions()[k];
    e.kp = t.kp();
    e.kd = t.kd();
    e.weight = t.weight();
    // 0 is "not set" (senders from before the field existed): the configured weight.
    e.weight_scale = t.weight_scale() == 0.0 ? 1.0 : t.weight_scale();
  }
}
}  // namespace

struct DdsIo::Impl {
  explicit Impl(const DdsIoOptions& o)
      : opt(o),
        participant(make_participant(o)),
        mode(participant),
        targets(participant),
        diagnostics(participant),
        start_ns(static_cast<std::int64_t>(ciid::transport::monotonic_ns())),
        period_ns(o.period_ns),
        queue(o.target_queue) {
    tr::SubscriberOptions<msg::TaskTargets> so;
    so.topic = tr::kTargetScheduleTopic;
    // Listener thread: every accepted sample into the handoff (the triple buffer behind
    // update() would skip samples), then wake a loop waiting for it in lockstep.
    so.on_sample = [this](const msg::TaskTargets& m) {
      if (!schedule_ring.push(m)) handoff_dropped.fetch_add(1, std::memory_order_relaxed);
      arrivals.fetch_add(1, std::memory_order_release);
      futex_wake(arrivals);
    };
    schedule = std::make_unique<Subscriber<msg::TaskTargets>>(participant, so);
    if (o.joint_io) {
      state = std::make_unique<Subscriber<msg::RobotState>>(
          participant, sync_options<msg::RobotState>(o, &arrivals, kLockstepState));
    } else {
      base = std::make_unique<Subscriber<msg::BaseStateStamped>>(
          participant, sync_options<msg::BaseStateStamped>(o, &arrivals, kLockstepBase));
    }
    // can mode in lockstep: the command goes to the motors over CAN and, as the tick marker the
    // simulator steps on, over DDS too.
    if (o.joint_io || o.lockstep) {
      tr::PublisherOptions po;
      if (o.lockstep) po.topic = kLockstepCommand;
      command = std::make_unique<Publisher<msg::MotorCommand>>(participant, po);
    }
    if (o.lockstep)
      reliable_trace = std::make_unique<ReliableTraceWriter>(participant, o.trace_block_ns);
    else
      trace = std::make_unique<Publisher<msg::Trace>>(participant);
  }

  // The schedule listener writes into members declared after it: stop it first.
  ~Impl() { schedule.reset(); }

  static ciid::transport::ParticipantOptions make_participant(const DdsIoOptions& o) {
    ciid::transport::ParticipantOptions p;
    p.domain = o.domain;
    p.profile_file = o.profile_file;
    p.ns = o.ns;
    p.data_sharing = o.data_sharing;
    p.name = "ciidd";
    return p;
  }

  // The tick the sync topic's latest sample is for.
  std::uint64_t latest_tick() const noexcept {
    return state ? state->latest().tick() : base->latest().tick();
  }
  bool update_sync() noexcept { return state ? state->update() : base->update(); }

  DdsIoOptions opt;
  Participant participant;
  std::atomic<std::uint32_t> arrivals{0};  // futex word: bumped per accepted sync sample
  std::unique_ptr<Subscriber<msg::RobotState>> state;
  std::unique_ptr<Subscriber<msg::BaseStateStamped>> base;
  Subscriber<msg::ModeRequest> mode;
  Subscriber<msg::TaskTargets> targets;
  std::unique_ptr<Subscriber<msg::TaskTargets>> schedule;
  std::unique_ptr<Publisher<msg::MotorCommand>> command;
  // One of the two: best effort in real time (a slow reader never holds the loop), reliable in
  // lockstep (a slow recorder slows the run, loses nothing; reliable_trace.hpp).
  std::unique_ptr<Publisher<msg::Trace>> trace;
  std::unique_ptr<ReliableTraceWriter> reliable_trace;
  Publisher<msg::Diagnostics> diagnostics;
  std::int64_t start_ns;
  std::int64_t period_ns;
  // Loop-thread state, preallocated.
  msg::MotorCommand cmd{};
  msg::Trace tr{};
  msg::ModeRequest req{};
  msg::TaskTargets tgt{};
  std::uint64_t cmd_seq = 0, trace_seq = 0;
  msg::TaskTargets sched{};  // drain buffer
  TargetsInput scratch{};
  TargetQueue queue;
  tr::SpscRing<msg::TaskTargets, kScheduleHandoff> schedule_ring;
  std::atomic<std::uint64_t> handoff_dropped{0};
  bool schedule_any = false;  // a schedule sample arrived
  bool schedule_live = true;
  std::uint64_t schedule_seq = 0, schedule_stamp = 0;  // of the last schedule sample taken  // lockstep waits
                                                       // for it (false after it went silent)
  std::uint64_t schedule_horizon = 0;                  // the latest tick a schedule sample was for
  bool latched_now = false;                            // tgt holds an rt/ciid/targets sample due this tick
  std::atomic<std::uint64_t> late{0}, dropped{0}, wait_timeouts{0};
  std::atomic<std::size_t> high_water{0};
  // Measured contacts of the latest state (RobotState.measured_*), for the trace.
  MeasuredContacts measured;

  // Loop thread. Moves the schedule samples that arrived into the queue; "now" (0) means `tick`.
  void drain_schedule(std::uint64_t now_tick) noexcept {
    while (schedule_ring.pop(sched)) {
      // A sender may repeat a sample until it sees it used (a sample written before this
      // reader matched is lost): the same seq and stamp again is that copy, not a new target.
      if (sched.header().seq() == schedule_seq && sched.header().stamp_ns() == schedule_stamp) continue;
      schedule_seq = sched.header().seq();
      schedule_stamp = sched.header().stamp_ns();
      const std::uint64_t at = sched.apply_at_tick() == 0 ? now_tick : sched.apply_at_tick();
      schedule_any = true;
      schedule_live = true;
      schedule_horizon = std::max(schedule_horizon, at);
      to_input(sched, scratch);
      queue.push(at, scratch);
    }
    publish_counters();
  }
  void publish_counters() noexcept {
    dropped.store(queue.dropped() + handoff_dropped.load(std::memory_order_relaxed),
                  std::memory_order_relaxed);
    late.store(queue.late(), std::memory_order_relaxed);
    high_water.store(queue.high_water(), std::memory_order_relaxed);
  }
  std::uint64_t tick = 0;       // the tick being run (read() counts them)
  bool reads = false;           // read() ran at least once
  bool lockstep_fresh = false;  // wait_for_tick() found this tick's state
  bool command_sent = false;
  // Supervisor-thread buffer.
  msg::Diagnostics diag{};
  std::uint64_t diag_seq = 0;
};

DdsIo::DdsIo(const DdsIoOptions& options) : impl_(std::make_unique<Impl>(options)) {}
DdsIo::~DdsIo() = default;

bool DdsIo::wait_for_tick(std::uint64_t tick, std::int64_t deadline_ns,
                          const std::atomic<bool>& stop) noexcept {
  Impl& d = *impl_;
  std::int64_t next_resend = static_cast<std::int64_t>(tr::monotonic_ns()) + kResendNs;
  bool state = false;
  for (;;) {
    // Read the word before looking: a sample landing after the look changes it, so the futex
    // wait below returns at once instead of missing the wake-up.
    const std::uint32_t seen = d.arrivals.load(std::memory_order_acquire);
    // Older ticks (a state sent again while we were already past it) are skipped.
    if (!state && d.update_sync() && d.latest_tick() == tick) state = true;
    // Reliable, in-order delivery from one writer: once a sample for tick >= k is here, every
    // earlier one is too, so the targets of tick k are complete.
    bool targets = true;
    if (d.opt.wait_for_targets) {
      d.drain_schedule(tick);
      targets = !d.schedule_live || (d.schedule_any && d.schedule_horizon >= tick);
    }
    if (state && targets) {
      d.lockstep_fresh = true;
      return true;
    }
    const auto now = static_cast<std::int64_t>(tr::monotonic_ns());
    if (now >= deadline_ns || stop.load(std::memory_order_relaxed)) {
      if (!state) return false;
      // The state came, the targets did not: run the tick on the state (counted; the run is no
      // longer the script's). A source that had been sending is taken to have finished (its
      // script ended, or it died): later ticks no longer wait, until it sends again.
      d.wait_timeouts.fetch_add(1, std::memory_order_relaxed);
      if (d.schedule_any) d.schedule_live = false;
      d.lockstep_fresh = true;
      return true;
    }
    if (now >= next_resend) {
      if (d.command && d.command_sent) d.command->publish(d.cmd);
      next_resend = now + kResendNs;
    }
    futex_wait(d.arrivals, seen, std::min({deadline_ns, next_resend, now + kMaxSleepNs}) - now);
  }
}

bool DdsIo::wait_for_peers(std::uint32_t trace_readers, std::chrono::milliseconds timeout) const {
  const Impl& d = *impl_;
  const auto end = std::chrono::steady_clock::now() + timeout;
  auto left = [&] {
    return std::max(std::chrono::milliseconds(1), std::chrono::duration_cast<std::chrono::milliseconds>(
                                                      end - std::chrono::steady_clock::now()));
  };
  if (d.state && !d.state->wait_for_matched(1, left())) return false;
  if (d.base && !d.base->wait_for_matched(1, left())) return false;
  if (d.command && !d.command->wait_for_matched(1, left())) return false;
  if (trace_readers > 0 && !(d.reliable_trace ? d.reliable_trace->wait_for_matched(trace_readers, left())
                                              : d.trace->wait_for_matched(trace_readers, left())))
    return false;
  // The script's writer too, so tick 0 does not run before its first targets can arrive.
  if (d.opt.wait_for_targets && !d.schedule->wait_for_matched(1, left())) return false;
  return true;
}

namespace {
void copy_base(const msg::BaseState& b, RobotState& s) noexcept {
  for (std::size_t k = 0; k < 3; ++k) {
    s.base_q[k] = b.position()[k];
    s.base_v[k] = b.linear_velocity()[k];
    s.base_v[3 + k] = b.angular_velocity()[k];
  }
  for (std::size_t k = 0; k < 4; ++k) s.base_q[3 + k] = b.orientation()[k];
}
// RobotState or BaseStateStamped: both carry the measured contacts the same way.
template <class Sample>
void copy_measured(const Sample& m, MeasuredContacts& out) noexcept {
  out.n = std::min<std::uint32_t>(m.n_measured_contacts(), static_cast<std::uint32_t>(kMaxContacts));
  for (std::size_t c = 0; c < out.n; ++c) {
    for (std::size_t k = 0; k < 3; ++k) out.force[c][k] = m.measured_force()[c][k];
    out.gap[c] = m.measured_gap()[c];
  }
}
}  // namespace

void DdsIo::read(std::int64_t now_ns, RobotState& s) noexcept {
  Impl& d = *impl_;
  if (d.reads) ++d.tick;
  d.reads = true;
  if (!d.state) {
    read_base(now_ns, s);
    return;
  }
  // Lockstep: wait_for_tick() already took this tick's sample (or found none in time).
  const bool fresh = d.opt.lockstep ? std::exchange(d.lockstep_fresh, false) : d.state->update();
  const std::size_t n = s.q.size();
  if (fresh) {
    const msg::RobotState& m = d.state->latest();
    const auto& j = m.joints();
    for (std::size_t i = 0; i < n; ++i) {
      s.q[i] = j.position()[i];
      s.dq[i] = j.velocity()[i];
      s.tau[i] = j.effort()[i];
    }
    // Lockstep: the state is exactly this tick's, on the lockstep clock.
    s.stamp_ns = d.opt.lockstep ? now_ns : static_cast<std::int64_t>(m.header().stamp_ns());
    s.base_valid = m.has_base() == 1;
    if (s.base_valid) copy_base(m.base(), s);
    copy_measured(m, d.measured);
  } else {
    d.measured.n = 0;  // no state this tick: nothing measured to claim
  }
  std::fill(s.replied.begin(), s.replied.end(), static_cast<std::uint8_t>(fresh ? 1 : 0));
  s.bus_off = false;
  s.bus_error_passive = false;
}

void DdsIo::read_base(std::int64_t now_ns, RobotState& s) noexcept {
  Impl& d = *impl_;
  if (!d.base) return;
  if (d.opt.lockstep) {
    if (std::exchange(d.lockstep_fresh, false)) {
      copy_base(d.base->latest().base(), s);
      copy_measured(d.base->latest(), d.measured);
      s.base_valid = true;
    } else {
      s.base_valid = false;  // no base for this tick: the controller must not run on an old one
      d.measured.n = 0;
    }
    return;
  }
  if (d.base->update()) {
    copy_base(d.base->latest().base(), s);
    copy_measured(d.base->latest(), d.measured);
  } else {
    d.measured.n = 0;  // measured with an earlier base sample, already traced
  }
  // An estimator that stopped publishing gives no base: the controller then fails (→ damp).
  const auto age =
      static_cast<std::int64_t>(tr::monotonic_ns()) - static_cast<std::int64_t>(d.base->last_accept_ns());
  s.base_valid = d.base->has_sample() && age <= d.opt.base_deadline_ns;
  (void)now_ns;
}

Request DdsIo::poll_request() noexcept {
  Impl& d = *impl_;
  if (!d.mode.read_latest(d.req)) return Request::kNone;
  // The mode topic is latched (transient-local): a request from before this daemon started is
  // history, never a fresh "activate".
  if (static_cast<std::int64_t>(d.req.header().stamp_ns()) < d.start_ns) {
    ++stale_requests_;
    return Request::kNone;
  }
  return request_of(d.req.mode());
}

bool DdsIo::poll_targets(TargetsInput& out) noexcept {
  Impl& d = *impl_;
  // Take what arrived; park what is for a later tick.
  d.drain_schedule(d.tick);
  if (d.targets.read_latest(d.tgt)) {
    if (d.tgt.apply_at_tick() > d.tick) {
      to_input(d.tgt, d.scratch);
      d.queue.push(d.tgt.apply_at_tick(), d.scratch);
      d.publish_counters();
    } else {
      d.latched_now = true;
    }
  }
  // Due scheduled entries first (earliest first), the freshest "now" sample last: it wins.
  if (d.queue.pop_due(d.tick, out)) {
    d.publish_counters();
    return true;
  }
  if (std::exchange(d.latched_now, false)) {
    to_input(d.tgt, out);
    return true;
  }
  return false;
}

void DdsIo::write(std::span<const JointCommand> c, bool enable, Mode mode) noexcept {
  Impl& d = *impl_;
  if (!d.command) return;
  msg::MotorCommand& m = d.cmd;
  m.header().stamp_ns(ciid::transport::monotonic_ns());
  m.header().seq(++d.cmd_seq);
  m.tick(d.tick);
  m.n(static_cast<std::uint32_t>(c.size()));
  m.mode(mode_code(mode));
  for (std::size_t i = 0; i < c.size(); ++i) {
    // Disabled: all zero, which the receiving driver applies as no torque.
    const JointCommand z = enable ? c[i] : JointCommand{};
    m.tau_ff()[i] = z.tau;
    m.q_des()[i] = z.q;
    m.v_des()[i] = z.dq;
    m.kp()[i] = z.kp;
    m.kd()[i] = z.kd;
  }
  d.command->publish(m);
  d.command_sent = true;
}

void DdsIo::trace(const TraceInput& t) noexcept {
  Impl& d = *impl_;
  msg::Trace& m = d.tr;
  m.header().stamp_ns(static_cast<std::uint64_t>(t.now_ns));
  m.header().seq(++d.trace_seq);
  m.tick(t.tick);
  m.lockstep(t.lockstep ? 1u : 0u);
  // Lockstep: time on the lockstep clock, so it is the same every run.
  const std::int64_t origin = t.lockstep ? kLockstepEpochNs : d.start_ns;
  m.time(static_cast<double>(t.now_ns - origin) * 1e-9);
  const std::size_t n = t.command.size();
  m.n_joints(static_cast<std::uint32_t>(n));
  for (std::size_t i = 0; i < n; ++i) {
    m.q()[i] = t.state->q[i];
    m.v()[i] = t.state->dq[i];
    m.tau()[i] = t.enabled ? t.command[i].tau : 0.0;
  }
  const RobotState& s = *t.state;
  for (std::size_t k = 0; k < 3; ++k) {
    m.base().position()[k] = s.base_q[k];
    m.base().linear_velocity()[k] = s.base_v[k];
    m.base().angular_velocity()[k] = s.base_v[3 + k];
  }
  for (std::size_t k = 0; k < 4; ++k) m.base().orientation()[k] = s.base_q[3 + k];
  for (std::size_t c = 0; c < kMaxContacts; ++c) {
    const bool valid = c < d.measured.n;
    m.measured_force_valid()[c] = valid ? 1 : 0;
    for (std::size_t k = 0; k < 3; ++k) m.measured_force()[c][k] = valid ? d.measured.force[c][k] : 0.0;
    m.measured_gap()[c] = valid ? d.measured.gap[c] : 0.0;
  }
  m.mode(mode_code(t.mode));
  m.tick_duration_us(us(t.tick_duration_ns));
  m.wakeup_latency_us(us(t.wake_latency_ns));
  const ControllerReport* r = t.report;
  if (r != nullptr && r->valid) {
    m.solver_status(r->solver_status);
    m.inner_iterations(r->inner_iterations);
    m.outer_iterations(r->outer_iterations);
    m.primal_residual(r->primal_residual);
    m.dual_residual(r->dual_residual);
    m.complementarity(r->complementarity);
    m.solve_time_us(r->solve_time_us);
    m.n_contacts(r->n_contacts);
    for (std::size_t c = 0; c < kMaxContacts; ++c) {
      m.contact_mode()[c] = static_cast<std::uint8_t>(r->contact_mode[c]);
      for (std::size_t k = 0; k < 3; ++k) m.contact_impulse()[c][k] = r->contact_impulse[c][k];
    }
    m.n_tasks(r->n_tasks);
    for (std::size_t k = 0; k < kMaxTasks; ++k) {
      m.task_kind()[k] = static_cast<std::uint8_t>(r->task_kind[k]);
      for (std::size_t v = 0; v < kTaskValues; ++v) {
        m.task_target()[k][v] = r->task_target[k][v];
        m.task_measured()[k][v] = r->task_measured[k][v];
      }
    }
  } else {
    // No solve this tick (not active, or a controller without a report): nothing to claim.
    m.solver_status(0);
    m.inner_iterations(0);
    m.outer_iterations(0);
    const double nan = std::nan("");
    m.primal_residual(nan);
    m.dual_residual(nan);
    m.complementarity(nan);
    m.solve_time_us(nan);
    m.n_contacts(0);
    m.n_tasks(0);
  }
  if (d.reliable_trace)
    d.reliable_trace->publish(m);
  else
    d.trace->publish(m);
}

void DdsIo::publish_diagnostics(const DiagnosticsInput& in) noexcept {
  Impl& d = *impl_;
  msg::Diagnostics& m = d.diag;
  m.header().stamp_ns(ciid::transport::monotonic_ns());
  m.header().seq(++d.diag_seq);
  m.ticks(in.ticks);
  m.overruns(in.overruns);
  const auto sc = d.state ? d.state->counters() : d.base->counters();
  const auto tc = d.targets.counters();
  const auto sched = d.schedule->counters();
  const auto mc = d.mode.counters();
  m.samples_rejected(sc.rejected + tc.rejected + sched.rejected + sc.undecodable + tc.undecodable +
                     sched.undecodable + mc.undecodable);
  m.samples_lost(sc.lost);
  m.controller_failures(in.core.controller_failures);
  m.targets_accepted(in.core.targets_accepted);
  m.targets_rejected(in.core.targets_rejected + tc.rejected + sched.rejected);
  m.lockstep_timeouts(in.lockstep_timeouts + d.wait_timeouts.load(std::memory_order_relaxed));
  m.targets_dropped(d.dropped.load(std::memory_order_relaxed));
  m.targets_late(d.late.load(std::memory_order_relaxed));
  m.listener_exceptions(sc.listener_exceptions + tc.listener_exceptions + sched.listener_exceptions +
                        mc.listener_exceptions);
  m.lockstep(in.lockstep ? 1u : 0u);
  m.rate_hz(in.rate_hz);
  m.wakeup_latency_p50_us(us(in.wake.p50_ns));
  m.wakeup_latency_p99_us(us(in.wake.p99_ns));
  m.wakeup_latency_max_us(us(in.wake.max_ns));
  m.tick_duration_p50_us(us(in.tick.p50_ns));
  m.tick_duration_p99_us(us(in.tick.p99_ns));
  m.tick_duration_max_us(us(in.tick.max_ns));
  const SolverSummary& s = in.core.solver;
  const double nan = std::nan("");
  const bool solved = s.valid && in.core.solve_time.count > 0;
  m.solve_time_p50_us(solved ? us(in.core.solve_time.p50_ns) : nan);
  m.solve_time_p99_us(solved ? us(in.core.solve_time.p99_ns) : nan);
  m.solve_time_max_us(solved ? us(in.core.solve_time.max_ns) : nan);
  m.primal_residual(s.valid ? s.primal_residual : nan);
  m.dual_residual(s.valid ? s.dual_residual : nan);
  m.complementarity(s.valid ? s.complementarity : nan);
  m.solver_status(s.solver_status);
  m.inner_iterations(s.inner_iterations);
  m.outer_iterations(s.outer_iterations);
  m.n_contacts(s.n_contacts);
  // Contact force over the last tick: the predicted impulse divided by the tick period.
  const double inv_dt = d.period_ns > 0 ? 1e9 / static_cast<double>(d.period_ns) : 0.0;
  for (std::size_t c = 0; c < kMaxContacts; ++c) {
    m.contact_mode()[c] = s.contact_mode[c];
    for (std::size_t k = 0; k < 3; ++k) m.contact_force()[c][k] = s.contact_impulse[c][k] * inv_dt;
  }
  m.mode(mode_code(in.mode));
  d.diagnostics.publish(m);
}

std::uint32_t DdsIo::state_writers_matched() const noexcept {
  return impl_->state ? impl_->state->matched() : impl_->base->matched();
}
DdsMatched DdsIo::matched() const noexcept {
  const Impl& d = *impl_;
  DdsMatched m;
  m.state = d.state ? d.state->matched() : 0;
  m.base = d.base ? d.base->matched() : 0;
  m.mode = d.mode.matched();
  m.targets = d.targets.matched();
  m.schedule = d.schedule->matched();
  m.command = d.command ? d.command->matched() : 0;
  m.trace = d.reliable_trace ? d.reliable_trace->matched() : d.trace->matched();
  m.diagnostics = d.diagnostics.matched();
  return m;
}
std::uint32_t DdsIo::command_readers_matched() const noexcept {
  return impl_->command ? impl_->command->matched() : 0;
}
std::uint64_t DdsIo::samples_rejected() const noexcept {
  return impl_->state ? impl_->state->counters().rejected : impl_->base->counters().rejected;
}
std::uint64_t DdsIo::listener_exceptions() const noexcept {
  const Impl& d = *impl_;
  const auto sync = d.state ? d.state->counters() : d.base->counters();
  return sync.listener_exceptions + d.mode.counters().listener_exceptions +
         d.targets.counters().listener_exceptions + d.schedule->counters().listener_exceptions;
}
std::uint64_t DdsIo::targets_rejected_by_transport() const noexcept {
  return impl_->targets.counters().rejected + impl_->schedule->counters().rejected;
}
std::uint64_t DdsIo::targets_dropped() const noexcept {
  return impl_->dropped.load(std::memory_order_relaxed);
}
std::uint64_t DdsIo::targets_late() const noexcept { return impl_->late.load(std::memory_order_relaxed); }
std::uint64_t DdsIo::target_wait_timeouts() const noexcept {
  return impl_->wait_timeouts.load(std::memory_order_relaxed);
}
TraceCounters DdsIo::trace_counters() const noexcept {
  const Impl& d = *impl_;
  TraceCounters t;
  t.reliable = d.reliable_trace != nullptr;
  if (d.reliable_trace) {
    const auto c = d.reliable_trace->counters();
    t.published = c.published;
    t.dropped = c.dropped;
    t.loop_waits = c.loop_waits;
  } else {
    const auto c = d.trace->counters();
    t.published = c.published;
    t.dropped = c.dropped + c.write_failed;
  }
  return t;
}
bool DdsIo::flush_trace(std::chrono::milliseconds timeout) const {
  const Impl& d = *impl_;
  return d.reliable_trace ? d.reliable_trace->flush(timeout) : d.trace->flush(timeout);
}
MeasuredContacts& DdsIo::measured_contacts() noexcept { return impl_->measured; }
std::size_t DdsIo::target_queue_high_water() const noexcept {
  return impl_->high_water.load(std::memory_order_relaxed);
}

}  // namespace ciid::daemon
