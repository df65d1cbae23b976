// Publisher<T> / Subscriber<T>: Fast DDS endpoints behind the lock-free handoffs of handoff.hpp.
#include "ciid/transport/endpoints.hpp"

#include <pthread.h>
#include <sched.h>
#include <semaphore.h>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>

#include <atomic>
#include <cerrno>
#include <exception>
#include <mutex>
#include <thread>

#include <ciid_msgsPubSubTypes.h>

#include "ciid/common/config_error.hpp"
#include "ciid/transport/handoff.hpp"
#include "ciid/transport/return_code.hpp"

namespace ciid::transport {

namespace dds = eprosima::fastdds::dds;

namespace {

// Set by CheckedType::deserialize when a payload could not be decoded; the listener clears it
// before each take and reads it right after (deserialization runs inside take_next_sample(), on
// the listener's own thread).
thread_local bool t_undecodable = false;

// The generated type support, with a decoder that never throws. Fast DDS calls deserialize()
// inside take_next_sample() on its listener threads. The generated code catches only a short
// payload (it returns false; take_next_sample() then fails and the sample has left the history);
// any other decoder exception (fastcdr throws BadParamException for a bad encapsulation header)
// leaves take_next_sample(), and the reader then delivered nothing more (most likely the sample
// stays at the head of the history; tests/transport/listener_exceptions_test.cpp). Here both
// become a false return flagged in t_undecodable, and the listener counts and skips them.
template <class Generated>
struct CheckedType final : Generated {
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    bool ok = false;
    try {
      ok = Generated::deserialize(payload, data);
    } catch (...) {
      ok = false;
    }
    if (!ok) t_undecodable = true;
    return ok;
  }
};

// Undecodable samples one on_data_available call takes at most before it returns.
constexpr std::size_t kMaxUndecodablePerCall = 64;

template <class T>
struct TypeOf;
#define CIID_TYPE(T)                                \
  template <>                                       \
  struct TypeOf<msg::T> {                           \
    using PubSub = CheckedType<msg::T##PubSubType>; \
  };
CIID_TYPE(RobotState)
CIID_TYPE(BaseStateStamped)
CIID_TYPE(MotorCommand)
CIID_TYPE(Trace)
CIID_TYPE(TaskTargets)
CIID_TYPE(ModeRequest)
CIID_TYPE(Diagnostics)
#undef CIID_TYPE

// QoS per topic class (docs/topics.md explains each choice).
const eprosima::fastrtps::Duration_t kStreamDeadline{0, 20'000'000};  // 20 ticks at 1 kHz
const eprosima::fastrtps::Duration_t kStreamLease{0, 500'000'000};
const eprosima::fastrtps::Duration_t kStreamAssert{0, 100'000'000};
const eprosima::fastrtps::Duration_t kSlowLease{2, 0};
const eprosima::fastrtps::Duration_t kSlowAssert{0, 500'000'000};
// Data-sharing delivers from the writer's history: with depth 1 a sample the reader has not yet
// taken is gone once the next one is written, and 0-32 of 10,000 were lost at 1 kHz here; depth 10
// lost none when idle (shared/docs/field-notes.md) but 2.6% with the machine loaded (the listener
// thread starved for more than 10 ms). Depth 100 gives the reader 100 ms of slack for ~0.4 MB of
// shared memory per Trace writer. Readers keep depth 1: the loop wants only the latest.
constexpr int kStreamWriterDepth = 100;
constexpr int kDiagnosticsDepth = 10;

void set_liveliness(dds::LivelinessQosPolicy& l, QosClass c) {
  l.kind = dds::AUTOMATIC_LIVELINESS_QOS;
  l.lease_duration = c == QosClass::stream ? kStreamLease : kSlowLease;
  l.announcement_period = c == QosClass::stream ? kStreamAssert : kSlowAssert;
}

// Writers and readers share every policy but the stream history depth.
template <class Qos>
Qos class_qos(Qos q, QosClass c, int stream_depth, bool data_sharing) {
  set_liveliness(q.liveliness(), c);
  q.history().kind = dds::KEEP_LAST_HISTORY_QOS;
  switch (c) {
    case QosClass::stream:
      q.reliability().kind = dds::BEST_EFFORT_RELIABILITY_QOS;
      q.durability().kind = dds::VOLATILE_DURABILITY_QOS;
      q.history().depth = stream_depth;
      q.deadline().period = kStreamDeadline;
      break;
    case QosClass::latched:
      q.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
      q.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
      q.history().depth = 1;
      break;
    case QosClass::diagnostics:
      q.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
      q.durability().kind = dds::VOLATILE_DURABILITY_QOS;
      q.history().depth = kDiagnosticsDepth;
      break;
    case QosClass::queued:
      q.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
      q.durability().kind = dds::TRANSIENT_LOCAL_DURABILITY_QOS;
      q.history().depth = kDiagnosticsDepth;
      break;
  }
  q.resource_limits().max_samples = q.history().depth;
  q.resource_limits().max_instances = 1;
  q.resource_limits().max_samples_per_instance = q.history().depth;
  if (!data_sharing) q.data_sharing().off();
  return q;
}

dds::DataWriterQos writer_qos(QosClass c, bool data_sharing) {
  return class_qos(dds::DATAWRITER_QOS_DEFAULT, c, kStreamWriterDepth, data_sharing);
}

dds::DataReaderQos reader_qos(QosClass c, bool data_sharing) {
  return class_qos(dds::DATAREADER_QOS_DEFAULT, c, 1, data_sharing);
}

// SubscriberOptions::lossless. No deadline or lease requested (the defaults, infinite): a lockstep
// writer runs at the pace of its slowest peer, and any writer's offer is compatible with them.
dds::DataReaderQos lossless_reader_qos(bool data_sharing) {
  dds::DataReaderQos q = dds::DATAREADER_QOS_DEFAULT;
  q.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
  q.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  q.history().kind = dds::KEEP_ALL_HISTORY_QOS;
  q.resource_limits().max_samples = kLosslessHistory;
  q.resource_limits().max_instances = 1;
  q.resource_limits().max_samples_per_instance = kLosslessHistory;
  if (!data_sharing) q.data_sharing().off();
  return q;
}

std::uint64_t load(const std::atomic<std::uint64_t>& a) noexcept { return a.load(std::memory_order_relaxed); }
void bump(std::atomic<std::uint64_t>& a, std::uint64_t n = 1) noexcept {
  a.fetch_add(n, std::memory_order_relaxed);
}

// Polls a condition from a non-RT thread; the waits in tests are on DDS status, not on time.
template <class F>
bool wait_until(F&& done, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (!done()) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------- Publisher

template <class T>
struct Publisher<T>::Impl : dds::DataWriterListener {
  Participant* participant = nullptr;
  dds::Publisher* publisher = nullptr;
  dds::DataWriter* writer = nullptr;
  std::mutex write_mutex;  // write() from tools may race with the publisher thread
  SpscRing<T, kPublishRingCapacity> ring;
  T scratch{};
  sem_t wake{};
  std::atomic<bool> stop{false};
  std::atomic<std::uint64_t> queued{0}, published{0}, dropped{0}, write_failed{0}, deadline_missed{0};
  std::atomic<std::uint32_t> matched{0};
  bool priority_granted = false;
  std::thread thread;

  bool write_locked(const T& s) {
    std::lock_guard lock(write_mutex);
    try {
      if (writer->write(const_cast<T*>(&s))) {  // the 2.9 API takes void*
        bump(published);
        return true;
      }
    } catch (const std::exception&) {
      // Fast DDS 2.9 delivering by data-sharing to a reader whose process died holding the
      // reader's notification mutex: boost::interprocess gives up after 1 s and throws
      // ("Interprocess mutex timeout ... owner died"; seen from ciidd's command writer after
      // ciid-sim's SIGKILL, docs/daemon.md). Uncaught it ends this thread and the process; caught,
      // it is a failed write, until the dead participant's lease expires and it is unmatched.
    }
    bump(write_failed);
    return false;
  }
  void run() {
    for (;;) {
      while (sem_wait(&wake) != 0 && errno == EINTR) {
      }
      // Drain fully before checking stop, so a destructor loses nothing that was queued.
      while (ring.pop(scratch)) {
        write_locked(scratch);
        queued.fetch_sub(1, std::memory_order_release);
      }
      if (stop.load(std::memory_order_acquire)) return;
    }
  }
  // Listener callbacks run on Fast DDS's threads, where an exception would end the process: the
  // status ones only store a number (noexcept), on_data_available catches.
  void on_publication_matched(dds::DataWriter*, const dds::PublicationMatchedStatus& s) noexcept override {
    matched.store(static_cast<std::uint32_t>(s.current_count), std::memory_order_relaxed);
  }
  void on_offered_deadline_missed(dds::DataWriter*,
                                  const dds::OfferedDeadlineMissedStatus& s) noexcept override {
    deadline_missed.store(static_cast<std::uint64_t>(s.total_count), std::memory_order_relaxed);
  }
};

template <class T>
Publisher<T>::Publisher(Participant& participant, const PublisherOptions& options)
    : impl_(std::make_unique<Impl>()) {
  auto& d = *impl_;
  const TopicSpec spec = options.topic.value_or(TopicOf<T>::spec);
  d.participant = &participant;
  dds::Topic* topic = participant.topic(spec, std::make_unique<typename TypeOf<T>::PubSub>());
  auto* native = participant.native();
  d.publisher = native->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  if (d.publisher == nullptr) throw ConfigError("<topics>", topic->get_name(), "could not create publisher");
  const auto qos = writer_qos(spec.qos, participant.options().data_sharing);
  d.writer = d.publisher->create_datawriter(topic, qos, &d, dds::StatusMask::all());
  if (d.writer == nullptr) {
    native->delete_publisher(d.publisher);
    throw ConfigError("<topics>", topic->get_name(), "could not create data writer (QoS rejected?)");
  }
  sem_init(&d.wake, 0, 0);
  d.thread = std::thread([&d] { d.run(); });
  if (options.rt_priority > 0) {
    sched_param param{};
    param.sched_priority = options.rt_priority;
    d.priority_granted = pthread_setschedparam(d.thread.native_handle(), SCHED_FIFO, &param) == 0;
  }
}

template <class T>
Publisher<T>::~Publisher() {
  auto& d = *impl_;
  d.stop.store(true, std::memory_order_release);
  sem_post(&d.wake);
  d.thread.join();
  sem_destroy(&d.wake);
  d.publisher->delete_datawriter(d.writer);
  d.participant->native()->delete_publisher(d.publisher);
}

template <class T>
bool Publisher<T>::publish(const T& sample) noexcept {
  auto& d = *impl_;
  d.queued.fetch_add(1, std::memory_order_relaxed);
  if (!d.ring.push(sample)) {
    d.queued.fetch_sub(1, std::memory_order_relaxed);
    bump(d.dropped);
    return false;
  }
  sem_post(&d.wake);  // async-signal-safe, never blocks: an atomic add plus a futex wake if needed
  return true;
}

template <class T>
bool Publisher<T>::write(const T& sample) {
  return impl_->write_locked(sample);
}

template <class T>
PublisherCounters Publisher<T>::counters() const noexcept {
  const auto& d = *impl_;
  PublisherCounters c;
  c.published = load(d.published);
  c.dropped = load(d.dropped);
  c.write_failed = load(d.write_failed);
  c.deadline_missed = load(d.deadline_missed);
  c.matched = d.matched.load(std::memory_order_relaxed);
  return c;
}

template <class T>
bool Publisher<T>::rt_priority_granted() const noexcept {
  return impl_->priority_granted;
}

template <class T>
std::uint32_t Publisher<T>::matched() const noexcept {
  return impl_->matched.load(std::memory_order_relaxed);
}

template <class T>
bool Publisher<T>::wait_for_matched(std::uint32_t n, std::chrono::milliseconds timeout) const {
  return wait_until([&] { return matched() >= n; }, timeout);
}

template <class T>
bool Publisher<T>::flush(std::chrono::milliseconds timeout) const {
  return wait_until([&] { return impl_->queued.load(std::memory_order_acquire) == 0; }, timeout);
}

template <class T>
bool Publisher<T>::wait_for_acknowledgments(std::chrono::milliseconds timeout) const {
  const auto ms = timeout.count();
  const eprosima::fastrtps::Duration_t d{static_cast<std::int32_t>(ms / 1000),
                                         static_cast<std::uint32_t>((ms % 1000) * 1'000'000)};
  return rc_ok(impl_->writer->wait_for_acknowledgments(d));
}

template <class T>
std::string Publisher<T>::topic_name() const {
  return impl_->writer->get_topic()->get_name();
}

// --------------------------------------------------------------------------------------- Subscriber

template <class T>
struct Subscriber<T>::Impl : dds::DataReaderListener {
  Participant* participant = nullptr;
  dds::Subscriber* subscriber = nullptr;
  dds::DataReader* reader = nullptr;
  SubscriberOptions<T> options;
  std::mutex listener_mutex;  // Fast DDS may call the listener from several transport threads
  T scratch{};
  TripleBuffer<T> latest;
  std::unique_ptr<SpscRing<T, kQueueCapacity>> queue;
  // Listener-side sequence tracking.
  bool have_seq = false;
  std::uint64_t last_seq = 0;
  dds::InstanceHandle_t last_writer{};

  std::atomic<std::uint64_t> received{0}, accepted{0}, lost{0}, restarts{0}, dds_lost{0}, queue_dropped{0},
      deadline_missed{0}, liveliness_lost{0}, incompatible{0}, undecodable{0}, listener_exceptions{0},
      last_accept_ns{0};
  std::atomic<std::uint64_t> rejected_by[kRejectKinds] = {};
  std::atomic<std::uint8_t> last_reject{0};
  std::atomic<std::uint32_t> matched{0}, alive{0};
  std::atomic<bool> any{false};
  std::atomic<bool> closing{false};  // the destructor runs: a lossless listener stops waiting

  // Runs on a Fast DDS thread: nothing may escape (it would terminate the process). A sample
  // whose handling throws (validator, on_sample, ...) is dropped and counted, and the next one is
  // taken; an exception from Fast DDS itself ends this call (counted) and the next call goes on.
  void on_data_available(dds::DataReader* r) noexcept override {
    try {
      std::lock_guard lock(listener_mutex);
      dds::SampleInfo info;
      // Bounded: should Fast DDS ever keep a sample it could not decode, this must not spin on it.
      for (std::size_t undecoded = 0; undecoded < kMaxUndecodablePerCall;) {
        t_undecodable = false;
        const bool took = rc_ok(r->take_next_sample(&scratch, &info));
        if (t_undecodable) {  // the take reports an error then; the sample has left the history
          bump(undecodable);
          ++undecoded;
          continue;
        }
        if (!took) break;
        if (!info.valid_data) continue;
        try {
          handle(info);
        } catch (...) {
          bump(listener_exceptions);
        }
      }
    } catch (...) {
      bump(listener_exceptions);
    }
  }
  void handle(const dds::SampleInfo& info) {
    bump(received);
    track_sequence(info.publication_handle, scratch.header().seq());
    const Reject why = options.validator ? options.validator(scratch) : validate(scratch, options.limits);
    if (why != Reject::none) {
      bump(rejected_by[static_cast<std::size_t>(why)]);
      last_reject.store(static_cast<std::uint8_t>(why), std::memory_order_relaxed);
      return;
    }
    latest.write(scratch);
    if (queue && !queue->push(scratch)) {
      // Lossless: wait for the consumer (this is the back-pressure), until the destructor.
      bool in = false;
      while (options.lossless && !closing.load(std::memory_order_acquire) && !(in = queue->push(scratch)))
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      if (!in) bump(queue_dropped);
    }
    last_accept_ns.store(monotonic_ns(), std::memory_order_relaxed);
    any.store(true, std::memory_order_release);
    bump(accepted);  // last: wait_for_accepted() then sees the sample in the buffers
    if (options.on_sample) options.on_sample(scratch);
  }
  void track_sequence(const dds::InstanceHandle_t& writer, std::uint64_t seq) {
    if (have_seq && writer == last_writer) {
      if (seq > last_seq + 1) bump(lost, seq - last_seq - 1);
      if (seq <= last_seq) bump(restarts);
    } else if (have_seq) {
      bump(restarts);
    }
    have_seq = true;
    last_seq = seq;
    last_writer = writer;
  }
  void on_subscription_matched(dds::DataReader*, const dds::SubscriptionMatchedStatus& s) noexcept override {
    matched.store(static_cast<std::uint32_t>(s.current_count), std::memory_order_relaxed);
  }
  void on_liveliness_changed(dds::DataReader*, const dds::LivelinessChangedStatus& s) noexcept override {
    alive.store(static_cast<std::uint32_t>(s.alive_count), std::memory_order_relaxed);
    if (s.not_alive_count_change > 0)
      bump(liveliness_lost, static_cast<std::uint64_t>(s.not_alive_count_change));
  }
  void on_requested_deadline_missed(dds::DataReader*,
                                    const dds::RequestedDeadlineMissedStatus& s) noexcept override {
    deadline_missed.store(static_cast<std::uint64_t>(s.total_count), std::memory_order_relaxed);
  }
  void on_sample_lost(dds::DataReader*, const dds::SampleLostStatus& s) noexcept override {
    dds_lost.store(static_cast<std::uint64_t>(s.total_count), std::memory_order_relaxed);
  }
  void on_requested_incompatible_qos(dds::DataReader*,
                                     const dds::RequestedIncompatibleQosStatus& s) noexcept override {
    incompatible.store(static_cast<std::uint64_t>(s.total_count), std::memory_order_relaxed);
  }
};

template <class T>
Subscriber<T>::Subscriber(Participant& participant, SubscriberOptions<T> options)
    : impl_(std::make_unique<Impl>()) {
  auto& d = *impl_;
  const TopicSpec spec = options.topic.value_or(TopicOf<T>::spec);
  d.options = std::move(options);
  d.participant = &participant;
  if (d.options.queue) d.queue = std::make_unique<SpscRing<T, kQueueCapacity>>();
  dds::Topic* topic = participant.topic(spec, std::make_unique<typename TypeOf<T>::PubSub>());
  auto* native = participant.native();
  d.subscriber = native->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (d.subscriber == nullptr)
    throw ConfigError("<topics>", topic->get_name(), "could not create subscriber");
  const bool ds = participant.options().data_sharing;
  const auto qos = d.options.lossless ? lossless_reader_qos(ds) : reader_qos(spec.qos, ds);
  d.reader = d.subscriber->create_datareader(topic, qos, &d, dds::StatusMask::all());
  if (d.reader == nullptr) {
    native->delete_subscriber(d.subscriber);
    throw ConfigError("<topics>", topic->get_name(), "could not create data reader (QoS rejected?)");
  }
}

template <class T>
Subscriber<T>::~Subscriber() {
  auto& d = *impl_;
  d.closing.store(true, std::memory_order_release);  // a lossless listener waiting for room gives up
  d.reader->set_listener(nullptr);
  {
    std::lock_guard lock(d.listener_mutex);  // a running callback finishes first
  }
  d.subscriber->delete_datareader(d.reader);
  d.participant->native()->delete_subscriber(d.subscriber);
}

template <class T>
bool Subscriber<T>::read_latest(T& out) noexcept {
  return impl_->latest.read(out);
}
template <class T>
bool Subscriber<T>::update() noexcept {
  return impl_->latest.update();
}
template <class T>
const T& Subscriber<T>::latest() const noexcept {
  return impl_->latest.front();
}
template <class T>
bool Subscriber<T>::has_sample() const noexcept {
  return impl_->any.load(std::memory_order_acquire);
}
template <class T>
std::uint64_t Subscriber<T>::last_accept_ns() const noexcept {
  return load(impl_->last_accept_ns);
}
template <class T>
bool Subscriber<T>::pop(T& out) noexcept {
  return impl_->queue && impl_->queue->pop(out);
}

template <class T>
SubscriberCounters Subscriber<T>::counters() const noexcept {
  const auto& d = *impl_;
  SubscriberCounters c;
  c.received = load(d.received);
  c.accepted = load(d.accepted);
  for (std::size_t i = 0; i < kRejectKinds; ++i) {
    c.rejected_by[i] = load(d.rejected_by[i]);
    c.rejected += c.rejected_by[i];
  }
  c.lost = load(d.lost);
  c.restarts = load(d.restarts);
  c.dds_lost = load(d.dds_lost);
  c.queue_dropped = load(d.queue_dropped);
  c.deadline_missed = load(d.deadline_missed);
  c.liveliness_lost = load(d.liveliness_lost);
  c.incompatible = load(d.incompatible);
  c.undecodable = load(d.undecodable);
  c.listener_exceptions = load(d.listener_exceptions);
  c.alive_writers = d.alive.load(std::memory_order_relaxed);
  c.matched = d.matched.load(std::memory_order_relaxed);
  c.last_reject = static_cast<Reject>(d.last_reject.load(std::memory_order_relaxed));
  return c;
}

template <class T>
std::uint32_t Subscriber<T>::matched() const noexcept {
  return impl_->matched.load(std::memory_order_relaxed);
}
template <class T>
std::uint32_t Subscriber<T>::alive_writers() const noexcept {
  return impl_->alive.load(std::memory_order_relaxed);
}
template <class T>
bool Subscriber<T>::wait_for_matched(std::uint32_t n, std::chrono::milliseconds timeout) const {
  return wait_until([&] { return matched() >= n; }, timeout);
}
template <class T>
bool Subscriber<T>::wait_for_accepted(std::uint64_t count, std::chrono::milliseconds timeout) const {
  return wait_until([&] { return load(impl_->accepted) >= count; }, timeout);
}

template <class T>
std::string Subscriber<T>::topic_name() const {
  return impl_->reader->get_topicdescription()->get_name();
}

#define CIID_TRANSPORT_DEFINE(T)    \
  template class Publisher<msg::T>; \
  template class Subscriber<msg::T>;
CIID_TRANSPORT_DEFINE(RobotState)
CIID_TRANSPORT_DEFINE(BaseStateStamped)
CIID_TRANSPORT_DEFINE(MotorCommand)
CIID_TRANSPORT_DEFINE(Trace)
CIID_TRANSPORT_DEFINE(TaskTargets)
CIID_TRANSPORT_DEFINE(ModeRequest)
CIID_TRANSPORT_DEFINE(Diagnostics)
#undef CIID_TRANSPORT_DEFINE

}  // namespace ciid::transport
