#pragma once
// Publisher<T> and Subscriber<T>: typed endpoints on one topic, with a real-time side for the
// 1 kHz loop. Each method says whether it is real-time safe (RT-safe: no allocation, no lock, no
// blocking system call, bounded time). Construction and destruction are configure-time only.
//
// Loop side, typical use (daemon):
//   Subscriber<msg::RobotState> state{participant, {.limits = limits}};
//   Publisher<msg::MotorCommand> command{participant};
//   ... in the tick:
//   if (state.read_latest(s)) { ... }           // RT-safe, false when nothing new
//   command.publish(cmd);                       // RT-safe, hands off to the publisher thread
//
// T is one of the ciid_msgs types of types.hpp (explicitly instantiated in the library).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "ciid/transport/participant.hpp"
#include "ciid/transport/types.hpp"
#include "ciid/transport/validate.hpp"

namespace ciid::transport {

// Snapshots of counters kept with relaxed atomics; reading one is RT-safe.
struct PublisherCounters {
  std::uint64_t published = 0;        // samples handed to DDS (write() returned OK)
  std::uint64_t dropped = 0;          // publish() found the handoff ring full (publisher thread late)
  std::uint64_t write_failed = 0;     // DDS write() returned an error
  std::uint64_t deadline_missed = 0;  // offered deadline missed (stream topics)
  std::uint32_t matched = 0;          // subscribers currently matched
};

struct SubscriberCounters {
  std::uint64_t received = 0;                    // valid-data samples taken from DDS
  std::uint64_t accepted = 0;                    // passed validation, written to the loop-side buffer
  std::uint64_t rejected = 0;                    // failed validation (sum of rejected_by)
  std::uint64_t rejected_by[kRejectKinds] = {};  // indexed by Reject
  std::uint64_t lost = 0;                        // header.seq gaps (samples never seen)
  std::uint64_t restarts = 0;                    // header.seq went backwards or the writer changed
  std::uint64_t dds_lost = 0;                    // Fast DDS's own sample-lost count
  std::uint64_t queue_dropped = 0;               // queue enabled and full
  std::uint64_t deadline_missed = 0;             // requested deadline missed (stream topics)
  std::uint64_t liveliness_lost = 0;             // times a matched writer stopped asserting liveliness
  std::uint64_t incompatible = 0;                // writers found whose QoS this reader cannot match
  std::uint64_t undecodable = 0;                 // payloads the CDR decoder refused: dropped
  std::uint64_t listener_exceptions = 0;         // exceptions caught on the listener thread
  std::uint32_t alive_writers = 0;               // writers currently alive
  std::uint32_t matched = 0;                     // writers currently matched
  Reject last_reject = Reject::none;
};

struct PublisherOptions {
  std::optional<TopicSpec> topic{};  // default: TopicOf<T>::spec
  // SCHED_FIFO priority of the publisher thread (0: inherit the creator's policy). The daemon
  // gives it one below the loop so a busy machine does not starve it and fill the ring.
  int rt_priority = 0;
};

template <class T>
struct SubscriberOptions {
  std::optional<TopicSpec> topic{};  // default: TopicOf<T>::spec
  Limits limits{};                   // for the default validator
  // Replaces validate(sample, limits). Runs on the listener thread (need not be RT-safe). If it
  // throws, the sample is dropped and counted (counters().listener_exceptions).
  std::function<Reject(const T&)> validator{};
  // Also keep every accepted sample in a FIFO of kQueueCapacity for pop() (recording tools).
  bool queue = false;
  // Called on the listener thread with each accepted sample (tools; not for the loop). If it
  // throws, that is counted (counters().listener_exceptions); the sample is in the buffers already.
  std::function<void(const T&)> on_sample{};
  // Every sample of a reliable writer, in order, none lost to a slow consumer (recorders of the
  // lockstep trace): a RELIABLE, KEEP_ALL reader (kLosslessHistory), and with `queue` the
  // listener waits for room in the FIFO instead of dropping. A consumer that falls behind (a full
  // queue, a slow on_sample) holds up the listener, the reader stops acknowledging, and the
  // writer is held back in turn. Such a reader matches only RELIABLE writers: a best-effort one
  // (the real-time trace) shows up in counters().incompatible and delivers nothing. counters()
  // .lost then counts only what the writer itself dropped (header.seq gaps).
  bool lossless = false;
};

inline constexpr std::size_t kPublishRingCapacity = 256;  // 256 ms of 1 kHz samples
inline constexpr std::size_t kQueueCapacity = 4096;       // 4 s of 1 kHz samples
inline constexpr int kLosslessHistory = 1024;             // reader history of a lossless Subscriber

template <class T>
class Publisher {
 public:
  // Creates the DataWriter and the publisher thread. Throws ConfigError. Not RT-safe.
  explicit Publisher(Participant& participant, const PublisherOptions& options = {});
  ~Publisher();  // stops the thread after it has written what was queued. Not RT-safe.
  Publisher(const Publisher&) = delete;
  Publisher& operator=(const Publisher&) = delete;

  // RT-safe. Copies sample into a preallocated ring slot and wakes the publisher thread (sem_post,
  // which never blocks); the DDS write happens there. False (and counted) when the ring is full.
  bool publish(const T& sample) noexcept;

  // Not RT-safe: writes from the calling thread (Fast DDS locks and may block). For tools, tests
  // and benchmarks. False when DDS refused the sample.
  bool write(const T& sample);

  // RT-safe.
  PublisherCounters counters() const noexcept;
  // Whether the rt_priority asked for was granted (false when the system refused it).
  bool rt_priority_granted() const noexcept;
  std::uint32_t matched() const noexcept;

  // Not RT-safe: waits until at least n subscribers are matched; false on timeout.
  bool wait_for_matched(std::uint32_t n, std::chrono::milliseconds timeout) const;
  // Not RT-safe: waits until everything queued by publish() has been written (tests, shutdown).
  bool flush(std::chrono::milliseconds timeout) const;
  // Not RT-safe: reliable topics only; waits until every matched subscriber acknowledged what was
  // written (a tool exiting right after a write would otherwise take the sample with it).
  bool wait_for_acknowledgments(std::chrono::milliseconds timeout) const;
  // Full DDS topic name, e.g. "rt/ciid/targets".
  std::string topic_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

template <class T>
class Subscriber {
 public:
  // Creates the DataReader and its listener. Throws ConfigError. Not RT-safe.
  explicit Subscriber(Participant& participant, SubscriberOptions<T> options = {});
  ~Subscriber();  // Not RT-safe.
  Subscriber(const Subscriber&) = delete;
  Subscriber& operator=(const Subscriber&) = delete;

  // RT-safe (one loop thread). Copies the latest accepted sample into out and returns true when
  // one arrived since the previous call; false and out untouched otherwise. Never torn, never a
  // rejected sample.
  bool read_latest(T& out) noexcept;
  // RT-safe zero-copy form (same thread as read_latest): update() takes the latest sample if there
  // is a new one (returns whether there was); latest() refers to it until the next update().
  // latest() is a default-constructed sample until the first accepted one.
  bool update() noexcept;
  const T& latest() const noexcept;
  // RT-safe. Whether any sample has been accepted, and the CLOCK_MONOTONIC time of the last one.
  bool has_sample() const noexcept;
  std::uint64_t last_accept_ns() const noexcept;

  // RT-safe (one consumer thread). FIFO of accepted samples when options.queue; false if empty.
  // With options.lossless a popped slot lets a waiting listener go on.
  bool pop(T& out) noexcept;

  // RT-safe.
  SubscriberCounters counters() const noexcept;
  std::uint32_t matched() const noexcept;
  std::uint32_t alive_writers() const noexcept;

  // Not RT-safe: waits until at least n writers are matched; false on timeout.
  bool wait_for_matched(std::uint32_t n, std::chrono::milliseconds timeout) const;
  // Not RT-safe: waits until at least count samples have been accepted in total; false on timeout.
  bool wait_for_accepted(std::uint64_t count, std::chrono::milliseconds timeout) const;
  // Full DDS topic name, e.g. "rt/ciid/state".
  std::string topic_name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The library instantiates the endpoints for every topic type.
#define CIID_TRANSPORT_DECLARE(T)          \
  extern template class Publisher<msg::T>; \
  extern template class Subscriber<msg::T>;
CIID_TRANSPORT_DECLARE(RobotState)
CIID_TRANSPORT_DECLARE(BaseStateStamped)
CIID_TRANSPORT_DECLARE(MotorCommand)
CIID_TRANSPORT_DECLARE(Trace)
CIID_TRANSPORT_DECLARE(TaskTargets)
CIID_TRANSPORT_DECLARE(ModeRequest)
CIID_TRANSPORT_DECLARE(Diagnostics)
#undef CIID_TRANSPORT_DECLARE

}  // namespace ciid::transport
