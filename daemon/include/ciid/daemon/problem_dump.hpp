#pragma once
// `controller.dump_problems`: the QPCC problems of ticks whose solve did not end Solved, written as
// `ciid solve` files (DIR/problem-<run>-<tick>.json, qpcc::write_problem_json with its "meta") so a user
// can replay them. The tick only copies the problem into a preallocated ring slot: no allocation,
// no lock, no system call (a file write can take milliseconds). A writer thread drains the ring to
// files. Single producer (the tick), single consumer (the writer): each slot's state is an atomic,
// stored with release after its contents, loaded with acquire before them.
// Ring full: the problem is dropped (counted). After max_files problems taken: skipped (counted).
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "ciid/qpcc/problem_json.hpp"

namespace ciid::daemon {

struct ProblemDumpSettings {
  std::filesystem::path dir;      // absolute; exists and is writable (checked at configure time)
  std::uint64_t max_files = 100;  // problems taken over the daemon's run; later ones are skipped
  std::size_t ring = 8;           // slots between the tick and the writer
  std::chrono::milliseconds poll{10};
};

class ProblemDump {
 public:
  // Configure time: allocates ring slots sized for dims, starts the writer thread.
  ProblemDump(ProblemDumpSettings settings, const qpcc::Dims& dims);
  // Writes what is queued, stops and joins the writer, prints a one-line summary to stderr.
  ~ProblemDump();
  ProblemDump(const ProblemDump&) = delete;
  ProblemDump& operator=(const ProblemDump&) = delete;

  // Tick thread only (real-time safe): queue a copy of p (its dims must be the configured ones,
  // else it is dropped) with its meta.
  void offer(const qpcc::Problem& p, const qpcc::ProblemMeta& meta) noexcept;

  // Not real-time: wakes the writer and waits until every queued problem has been written (or
  // failed). For tests and shutdown.
  void wait_until_written();

  const ProblemDumpSettings& settings() const noexcept { return settings_; }
  // This run's part of the file names: the start time (UTC) and the process id, so a daemon that
  // restarts (systemd Restart=on-failure) does not overwrite the files of the run that failed.
  const std::string& run_id() const noexcept { return run_id_; }
  // The file a tick's problem goes to: DIR/problem-<run_id>-<tick>.json.
  std::filesystem::path file_for(std::uint64_t tick) const;
  // Any thread. offered = taken + dropped + skipped; taken = written + write_errors once written.
  std::uint64_t offered() const noexcept { return offered_.load(std::memory_order_relaxed); }
  std::uint64_t taken() const noexcept { return taken_.load(std::memory_order_relaxed); }
  std::uint64_t written() const noexcept { return written_.load(std::memory_order_relaxed); }
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }
  std::uint64_t skipped() const noexcept { return skipped_.load(std::memory_order_relaxed); }
  std::uint64_t write_errors() const noexcept { return write_errors_.load(std::memory_order_relaxed); }

 private:
  enum SlotState : std::uint8_t { kFree, kFull };
  struct Slot {
    std::atomic<std::uint8_t> state{kFree};
    qpcc::Problem problem;
    qpcc::ProblemMeta meta;
  };
  void run(std::stop_token stop);
  bool drain();  // writer thread: writes the full slots in order; true if it wrote any
  void write(const Slot& s);

  ProblemDumpSettings settings_;
  qpcc::Dims dims_;
  std::string run_id_;
  std::unique_ptr<Slot[]> slots_;
  std::size_t head_ = 0;  // tick thread: next slot to fill
  std::size_t tail_ = 0;  // writer thread: next slot to write
  std::atomic<std::uint64_t> offered_{0}, taken_{0}, written_{0}, dropped_{0}, skipped_{0}, write_errors_{0};
  std::string first_error_;  // writer thread; read after join
  // Writer side only (the tick never touches them): the poll sleep, cut short by wait_until_written.
  std::mutex mutex_;
  std::condition_variable_any wake_;
  bool kick_ = false;    // under mutex_: drain now
  std::jthread writer_;  // last: started once everything above exists, joined first
};

}  // namespace ciid::daemon
