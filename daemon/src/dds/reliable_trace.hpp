#pragma once
// The lockstep trace writer (rt/[ns/]ciid/trace): RELIABLE, KEEP_ALL within kTraceHistory samples,
// so a recorder that falls behind slows the run down instead of losing ticks. Real time keeps the
// transport's best-effort stream writer (a slow reader there must never hold up the loop).
//
// Three stages, each bounded:
//   loop   → ring (kTraceRing samples): publish(); when the ring is full the loop waits for room,
//            at most block_ns, and only while the writer thread is not stalled;
//   thread → DDS: DataWriter::write(), which blocks (max_blocking_time = block_ns) while the
//            history is full of samples a reader has not acknowledged;
//   DDS history → reader: reliable repair; a reliable reader holds back its acknowledgments when
//            its own history is full, which is what turns a slow recorder into back-pressure.
// A write that times out drops that sample (counted) and marks the writer stalled: the loop then
// stops waiting (drops at once when the ring is full, counted) until a write succeeds again; a
// loop wait that expires does the same until the thread has moved on. A stuck recorder costs
// trace samples, never more than one bounded wait of the loop.
//
// The writer offers the stream class's deadline and liveliness, so best-effort stream readers
// (monitors, older recorders) still match it; they get what the network gives them.
#include <pthread.h>
#include <semaphore.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <thread>

#include "ciid/transport/handoff.hpp"
#include "ciid/transport/participant.hpp"
#include "ciid/transport/types.hpp"

namespace eprosima::fastdds::dds {
class Publisher;
class DataWriter;
}  // namespace eprosima::fastdds::dds

namespace ciid::daemon {

// About 1 s of 1 kHz traces (≈3.7 MB of shared memory at ≈3.7 KB a sample).
inline constexpr int kTraceHistory = 1024;
inline constexpr std::size_t kTraceRing = 256;

struct ReliableTraceCounters {
  std::uint64_t published = 0;   // written to DDS
  std::uint64_t dropped = 0;     // lost: ring still full after the wait, or a write timed out
  std::uint64_t loop_waits = 0;  // publish() calls that found the ring full and waited for room
};

class ReliableTraceWriter {
 public:
  // Configure time. Throws ciid::ConfigError. block_ns bounds both the loop's wait and a write.
  ReliableTraceWriter(transport::Participant& participant, std::int64_t block_ns);
  ~ReliableTraceWriter();  // writes what is queued (each write still bounded), then stops
  ReliableTraceWriter(const ReliableTraceWriter&) = delete;
  ReliableTraceWriter& operator=(const ReliableTraceWriter&) = delete;

  // Loop thread. Lockstep-safe: no allocation, no lock; waits on a futex at most block_ns, and
  // not at all while the writer is stalled. False (counted) when the sample was dropped.
  bool publish(const transport::msg::Trace& sample) noexcept;

  ReliableTraceCounters counters() const noexcept;  // any thread
  std::uint32_t matched() const noexcept;           // any thread
  // Not real-time safe.
  bool wait_for_matched(std::uint32_t n, std::chrono::milliseconds timeout) const;
  // Not real-time safe: until the ring is empty and every matched reader acknowledged.
  bool flush(std::chrono::milliseconds timeout) const;

 private:
  struct Listener;
  void run();
  bool write_caught() noexcept;  // writer thread: DataWriter::write, an exception as a failure

  transport::Participant& participant_;
  std::int64_t block_ns_;
  eprosima::fastdds::dds::Publisher* publisher_ = nullptr;
  eprosima::fastdds::dds::DataWriter* writer_ = nullptr;
  std::unique_ptr<Listener> listener_;
  std::unique_ptr<transport::SpscRing<transport::msg::Trace, kTraceRing>> ring_;
  std::unique_ptr<transport::msg::Trace> scratch_;
  sem_t wake_{};
  std::atomic<bool> stop_{false};
  std::atomic<bool> stalled_{false};
  std::atomic<std::uint32_t> popped_{0};  // futex word: bumped by the thread after each pop
  // Loop thread only: its last wait expired, with the thread's pop count then.
  bool gave_up_ = false;
  std::uint32_t popped_at_give_up_ = 0;
  std::atomic<std::uint64_t> queued_{0}, published_{0}, dropped_{0}, loop_waits_{0};
  std::thread thread_;
};

}  // namespace ciid::daemon
