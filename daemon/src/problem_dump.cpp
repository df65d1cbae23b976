#include "ciid/daemon/problem_dump.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <system_error>
#include <utility>

namespace ciid::daemon {

namespace {
std::string make_run_id() {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%SZ", &utc);
  return std::string(buf) + "-" + std::to_string(::getpid());
}
}  // namespace

ProblemDump::ProblemDump(ProblemDumpSettings settings, const qpcc::Dims& dims)
    : settings_(std::move(settings)), dims_(dims), run_id_(make_run_id()) {
  if (settings_.ring == 0) throw std::invalid_argument("ProblemDump: ring must be >= 1");
  slots_ = std::make_unique<Slot[]>(settings_.ring);
  for (std::size_t i = 0; i < settings_.ring; ++i) slots_[i].problem = qpcc::Problem(dims);
  writer_ = std::jthread([this](std::stop_token stop) { run(std::move(stop)); });
}

ProblemDump::~ProblemDump() {
  writer_.request_stop();  // the writer's wait sees it at once; it drains what is queued, then ends
  if (writer_.joinable()) writer_.join();
  std::cerr << "ciidd: dump_problems: " << written() << " written to " << settings_.dir.string() << ", "
            << dropped() << " dropped (ring of " << settings_.ring << " full), " << skipped()
            << " skipped (past max_files " << settings_.max_files << "), " << write_errors()
            << " write errors" << (first_error_.empty() ? "" : " (first: " + first_error_ + ")") << "\n";
}

void ProblemDump::offer(const qpcc::Problem& p, const qpcc::ProblemMeta& meta) noexcept {
  constexpr auto relaxed = std::memory_order_relaxed;
  offered_.fetch_add(1, relaxed);
  if (taken_.load(relaxed) >= settings_.max_files) {
    skipped_.fetch_add(1, relaxed);
    return;
  }
  Slot& s = slots_[head_];
  // A slot the writer has not freed yet: the writer is behind and the tick must not wait for it.
  if (s.state.load(std::memory_order_acquire) != kFree || !(p.dims() == dims_)) {
    dropped_.fetch_add(1, relaxed);
    return;
  }
  s.problem = p;  // same sizes: Eigen copies into the storage the slot already has
  s.meta = meta;
  s.state.store(kFull, std::memory_order_release);
  head_ = (head_ + 1) % settings_.ring;
  taken_.fetch_add(1, relaxed);
}

void ProblemDump::wait_until_written() {
  {
    const std::lock_guard lock(mutex_);
    kick_ = true;
  }
  wake_.notify_all();
  while (written() + write_errors() < taken()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void ProblemDump::run(std::stop_token stop) {
  while (!stop.stop_requested()) {
    drain();
    std::unique_lock lock(mutex_);
    wake_.wait_for(lock, stop, settings_.poll, [this] { return std::exchange(kick_, false); });
  }
  drain();  // what the tick queued before the stop
}

bool ProblemDump::drain() {
  bool any = false;
  for (;;) {
    Slot& s = slots_[tail_];
    if (s.state.load(std::memory_order_acquire) != kFull) return any;
    write(s);
    s.state.store(kFree, std::memory_order_release);
    tail_ = (tail_ + 1) % settings_.ring;
    any = true;
  }
}

std::filesystem::path ProblemDump::file_for(std::uint64_t tick) const {
  return settings_.dir / ("problem-" + run_id_ + "-" + std::to_string(tick) + ".json");
}

void ProblemDump::write(const Slot& s) {
  const std::filesystem::path path = file_for(s.meta.tick);
  const std::string name = path.filename().string();
  // Written under a hidden temporary name, then renamed: a reader never sees half a file.
  const std::filesystem::path tmp = settings_.dir / ("." + name + ".tmp");
  std::string error;
  try {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) {
      error = "cannot create " + tmp.string() + ": " + std::strerror(errno);
    } else {
      qpcc::write_problem_json(out, s.problem, &s.meta);
      out.close();
      if (!out) error = "cannot write " + tmp.string();
    }
  } catch (const std::exception& e) {
    error = tmp.string() + ": " + e.what();
  }
  std::error_code ec;
  if (error.empty()) {
    std::filesystem::rename(tmp, path, ec);
    if (ec) error = "cannot rename to " + path.string() + ": " + ec.message();
  }
  if (!error.empty()) {
    std::filesystem::remove(tmp, ec);
    if (first_error_.empty()) first_error_ = error;
    write_errors_.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  written_.fetch_add(1, std::memory_order_relaxed);
}

}  // namespace ciid::daemon
