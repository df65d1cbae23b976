#include "reliable_trace.hpp"

#include <time.h>
#include <unistd.h>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/DataWriterListener.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/topic/Topic.hpp>

#include <algorithm>
#include <cerrno>
#include <exception>

#include <ciid_msgsPubSubTypes.h>

#include "ciid/common/config_error.hpp"
#include "ciid/transport/futex.hpp"
#include "ciid/transport/return_code.hpp"

namespace ciid::daemon {

namespace dds = eprosima::fastdds::dds;
namespace msg = ciid::transport::msg;

namespace {

std::int64_t now_ns() noexcept { return static_cast<std::int64_t>(ciid::transport::monotonic_ns()); }

eprosima::fastrtps::Duration_t duration(std::int64_t ns) {
  return {static_cast<std::int32_t>(ns / 1'000'000'000), static_cast<std::uint32_t>(ns % 1'000'000'000)};
}

dds::DataWriterQos trace_qos(std::int64_t block_ns) {
  dds::DataWriterQos q = dds::DATAWRITER_QOS_DEFAULT;
  q.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
  q.reliability().max_blocking_time = duration(block_ns);
  q.durability().kind = dds::VOLATILE_DURABILITY_QOS;
  q.history().kind = dds::KEEP_ALL_HISTORY_QOS;
  q.resource_limits().max_samples = kTraceHistory;
  q.resource_limits().max_instances = 1;
  q.resource_limits().max_samples_per_instance = kTraceHistory;
  // What the stream class offers (transport/src/endpoints.cpp), so its best-effort readers match:
  // a reader's requested deadline and lease must not be shorter than the writer's offer.
  q.deadline().period = {0, 20'000'000};
  q.liveliness().kind = dds::AUTOMATIC_LIVELINESS_QOS;
  q.liveliness().lease_duration = {0, 500'000'000};
  q.liveliness().announcement_period = {0, 100'000'000};
  // A writer blocked on a full history waits for acknowledgments; the default 3 s heartbeat
  // would make each such wait about 3 s (a reader answers heartbeats).
  q.reliable_writer_qos().times.heartbeatPeriod = {0, 10'000'000};
  // Data-sharing off: with it (Fast DDS 2.9), a reader whose callback was held up hung the
  // writer for good in tests/daemon/reliable_trace_test.cpp; over the SHM transport the same reader is
  // flow-controlled as it should be. At lockstep rates the copy costs nothing that matters.
  q.data_sharing().off();
  return q;
}

using ciid::transport::futex_wait;
using ciid::transport::futex_wake;

// Teardown: how long the destructor waits for the readers to acknowledge what the history holds
// (a full history of 1,024 samples is about 0.5 s for a reader taking 2 ms per 4 samples). ciidd's
// teardown watchdog (daemon/main.cpp) allows more than this.
constexpr std::int64_t kTeardownAckWaitNs = 2'000'000'000;

}  // namespace

struct ReliableTraceWriter::Listener : dds::DataWriterListener {
  std::atomic<std::uint32_t> matched{0};
  // Runs on a Fast DDS thread: stores a number, nothing can throw.
  void on_publication_matched(dds::DataWriter*, const dds::PublicationMatchedStatus& s) noexcept override {
    matched.store(static_cast<std::uint32_t>(s.current_count), std::memory_order_relaxed);
  }
};

ReliableTraceWriter::ReliableTraceWriter(transport::Participant& participant, std::int64_t block_ns)
    : participant_(participant),
      block_ns_(std::max<std::int64_t>(block_ns, 1'000'000)),
      listener_(std::make_unique<Listener>()),
      ring_(std::make_unique<transport::SpscRing<msg::Trace, kTraceRing>>()),
      scratch_(std::make_unique<msg::Trace>()) {
  dds::Topic* topic =
      participant.topic(transport::TopicOf<msg::Trace>::spec, std::make_unique<msg::TracePubSubType>());
  auto* native = participant.native();
  publisher_ = native->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  if (publisher_ == nullptr) throw ConfigError("<topics>", topic->get_name(), "could not create publisher");
  writer_ = publisher_->create_datawriter(topic, trace_qos(block_ns_), listener_.get(),
                                          dds::StatusMask::publication_matched());
  if (writer_ == nullptr) {
    native->delete_publisher(publisher_);
    throw ConfigError("<topics>", topic->get_name(),
                      "could not create the reliable trace writer (QoS rejected?)");
  }
  sem_init(&wake_, 0, 0);
  thread_ = std::thread([this] { run(); });
  pthread_setname_np(thread_.native_handle(), "ciid-trace");
}

ReliableTraceWriter::~ReliableTraceWriter() {
  stop_.store(true, std::memory_order_release);
  sem_post(&wake_);
  thread_.join();
  sem_destroy(&wake_);
  // Fast DDS 2.9 (upstream PR 4076, not backported to 2.9): delete_datawriter releases the samples
  // still in the history without the writer's lock while the event thread's heartbeat may be
  // walking them (StatefulWriter::add_gaps_for_holes_in_history_), which can spin there for good.
  // Acknowledged samples leave a volatile writer's history, so once every matched reader has
  // acknowledged, the history is empty and there is nothing left to race on. Bounded: a reader
  // that never acknowledges (stuck, or gone without unmatching) leaves the old risk, no more.
  writer_->wait_for_acknowledgments(duration(kTeardownAckWaitNs));
  publisher_->delete_datawriter(writer_);
  participant_.native()->delete_publisher(publisher_);
}

void ReliableTraceWriter::run() {
  for (;;) {
    while (sem_wait(&wake_) != 0 && errno == EINTR) {
    }
    // Drain fully before checking stop, so nothing queued is lost at shutdown.
    while (ring_->pop(*scratch_)) {
      popped_.fetch_add(1, std::memory_order_release);
      futex_wake(popped_);  // a loop waiting for room (lockstep only; cheap when nobody waits)
      // Stopping with a stuck reader: drop the rest rather than wait block_ns for each.
      if (stop_.load(std::memory_order_acquire) && stalled_.load(std::memory_order_acquire)) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        queued_.fetch_sub(1, std::memory_order_release);
        continue;
      }
      // Blocks at most block_ns while the history is full of unacknowledged samples.
      if (write_caught()) {
        published_.fetch_add(1, std::memory_order_relaxed);
        stalled_.store(false, std::memory_order_release);
      } else {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        stalled_.store(true, std::memory_order_release);
      }
      queued_.fetch_sub(1, std::memory_order_release);
    }
    if (stop_.load(std::memory_order_acquire)) return;
  }
}

bool ReliableTraceWriter::write_caught() noexcept {
  // Fast DDS 2.9 can throw from write() when a peer died holding a shared-memory mutex
  // (boost::interprocess's 1 s lock timeout, docs/daemon.md): a failed write, not the process.
  try {
    return writer_->write(scratch_.get());
  } catch (const std::exception&) {
    return false;
  }
}

bool ReliableTraceWriter::publish(const msg::Trace& sample) noexcept {
  queued_.fetch_add(1, std::memory_order_relaxed);
  if (ring_->push(sample)) {
    sem_post(&wake_);
    return true;
  }
  // Full: the thread is blocked in a write, i.e. a reader is behind. Wait for it (bounded),
  // unless the writer already gave up on one (a write timed out), or this loop gave up waiting
  // and the thread has not moved since (a write that does not return: a reader stuck in a
  // callback Fast DDS runs inside write(), as it does within one process).
  const bool no_progress = gave_up_ && popped_.load(std::memory_order_acquire) == popped_at_give_up_;
  if (!stalled_.load(std::memory_order_acquire) && !no_progress) {
    gave_up_ = false;
    loop_waits_.fetch_add(1, std::memory_order_relaxed);
    const std::int64_t deadline = now_ns() + block_ns_;
    for (;;) {
      const std::uint32_t seen = popped_.load(std::memory_order_acquire);
      if (ring_->push(sample)) {
        sem_post(&wake_);
        return true;
      }
      const std::int64_t now = now_ns();
      if (stalled_.load(std::memory_order_acquire)) break;
      if (now >= deadline) {
        gave_up_ = true;
        popped_at_give_up_ = seen;
        break;
      }
      futex_wait(popped_, seen, std::min<std::int64_t>(deadline - now, 10'000'000));
    }
  }
  queued_.fetch_sub(1, std::memory_order_relaxed);
  dropped_.fetch_add(1, std::memory_order_relaxed);
  return false;
}

ReliableTraceCounters ReliableTraceWriter::counters() const noexcept {
  return {published_.load(std::memory_order_relaxed), dropped_.load(std::memory_order_relaxed),
          loop_waits_.load(std::memory_order_relaxed)};
}

std::uint32_t ReliableTraceWriter::matched() const noexcept {
  return listener_->matched.load(std::memory_order_relaxed);
}

bool ReliableTraceWriter::wait_for_matched(std::uint32_t n, std::chrono::milliseconds timeout) const {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (matched() < n) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return true;
}

bool ReliableTraceWriter::flush(std::chrono::milliseconds timeout) const {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (queued_.load(std::memory_order_acquire) != 0) {
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(end - std::chrono::steady_clock::now());
  const auto ms = std::max<std::int64_t>(left.count(), 0);
  return transport::rc_ok(writer_->wait_for_acknowledgments(duration(ms * 1'000'000)));
}

}  // namespace ciid::daemon
