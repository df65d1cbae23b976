// The machine's floor for a 1 kHz loop (a cyclictest equivalent): a bare thread that sleeps to
// absolute CLOCK_MONOTONIC deadlines t0 + k·period with clock_nanosleep(TIMER_ABSTIME) and does
// nothing else, SCHED_FIFO, mlockall, optionally pinned. If this loop misses 1 ms deadlines, the
// daemon's overruns on this machine are the machine's, not the tick's.
//
//   bench_wakeup [--seconds 60] [--priority 80] [--cpu N|-1] [--period-us 1000]
//
// A plain reporter, not Google Benchmark: one run, one set of figures (wake-up latency = wake -
// deadline p50 / p99 / max, wake-ups later than 100 µs / 500 µs / one period, overruns = wake-ups
// past the next deadline, counted as the daemon's loop counts them, the loop thread's page faults
// and involuntary context switches, and the hypervisor's steal time from /proc/stat over the run:
// a VM whose vCPU is descheduled shows it there, if the hypervisor reports it).
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "ciid/daemon/histogram.hpp"

namespace {

std::int64_t now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

timespec to_ts(std::int64_t ns) {
  return timespec{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
}

// Sum of the steal column over all CPUs (USER_HZ ticks), -1 if unreadable.
long long steal_ticks() {
  std::ifstream f("/proc/stat");
  std::string line;
  if (!std::getline(f, line) || line.rfind("cpu ", 0) != 0) return -1;
  std::istringstream in(line.substr(4));
  long long v[8] = {};
  for (auto& x : v) in >> x;
  return in ? v[7] : -1;
}

struct Options {
  double seconds = 60;
  int priority = 80;
  int cpu = 1;
  std::int64_t period_ns = 1'000'000;
};

struct Result {
  bool fifo = false;
  bool pinned = false;
  std::uint64_t wakes = 0;
  std::uint64_t over_100us = 0, over_500us = 0, over_period = 0;
  std::uint64_t overruns = 0, missed_slots = 0;
  long minflt = 0, majflt = 0, nivcsw = 0;  // the loop thread's, over the run
};

ciid::daemon::LatencyHistogram g_hist;

void loop(const Options& o, Result& r) {
  if (o.priority > 0) {
    sched_param sp{};
    sp.sched_priority = o.priority;
    r.fifo = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp) == 0;
  }
  if (o.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(o.cpu, &set);
    r.pinned = pthread_setaffinity_np(pthread_self(), sizeof set, &set) == 0;
  }
  // Touch the stack so the loop never faults it in.
  volatile char stack[256 * 1024];
  std::memset(const_cast<char*>(stack), 0, sizeof stack);

  rusage u0{};
  getrusage(RUSAGE_THREAD, &u0);
  const std::int64_t n_slots = static_cast<std::int64_t>(o.seconds * 1e9) / o.period_ns;
  const std::int64_t t0 = now_ns() + 10 * o.period_ns;
  std::int64_t slot = 0;
  while (slot < n_slots) {
    const std::int64_t deadline = t0 + slot * o.period_ns;
    const timespec ts = to_ts(deadline);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
    }
    const std::int64_t wake = now_ns();
    const std::int64_t late = wake - deadline;
    g_hist.record(late);
    ++r.wakes;
    r.over_100us += late > 100'000;
    r.over_500us += late > 500'000;
    r.over_period += late > o.period_ns;
    // As the daemon's loop: a wake-up past the next deadline skips to the first future slot.
    std::int64_t next = slot + 1;
    if (wake >= t0 + next * o.period_ns) {
      const std::int64_t first_future = (wake - t0) / o.period_ns + 1;
      ++r.overruns;
      r.missed_slots += static_cast<std::uint64_t>(first_future - next);
      next = first_future;
    }
    slot = next;
  }
  rusage u1{};
  getrusage(RUSAGE_THREAD, &u1);
  r.minflt = u1.ru_minflt - u0.ru_minflt;
  r.majflt = u1.ru_majflt - u0.ru_majflt;
  r.nivcsw = u1.ru_nivcsw - u0.ru_nivcsw;
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i];
    const char* v = argv[i + 1];
    if (k == "--seconds")
      o.seconds = std::atof(v);
    else if (k == "--priority")
      o.priority = std::atoi(v);
    else if (k == "--cpu")
      o.cpu = std::atoi(v);
    else if (k == "--period-us")
      o.period_ns = static_cast<std::int64_t>(std::atof(v) * 1e3);
    else {
      std::fprintf(stderr, "bench_wakeup: unknown option %s\n", k.c_str());
      return 2;
    }
  }
  if (o.seconds <= 0 || o.period_ns <= 0) {
    std::fprintf(stderr, "bench_wakeup: --seconds and --period-us must be > 0\n");
    return 2;
  }
  const bool locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
  Result r;
  const long long steal0 = steal_ticks();
  const std::int64_t t_start = now_ns();
  std::thread t([&] { loop(o, r); });
  t.join();
  const double elapsed = static_cast<double>(now_ns() - t_start) * 1e-9;
  const long long steal1 = steal_ticks();
  const auto s = g_hist.summary();
  const double minutes = elapsed / 60.0;
  std::printf("bench_wakeup: %.1f s, period %.0f us, SCHED_FIFO %s, cpu %s, mlockall %s\n", elapsed,
              static_cast<double>(o.period_ns) * 1e-3, r.fifo ? std::to_string(o.priority).c_str() : "off",
              r.pinned ? std::to_string(o.cpu).c_str() : "any", locked ? "yes" : "no");
  std::printf("  wake-ups %llu, wake-up latency p50 %.1f / p99 %.1f / max %.1f us\n",
              static_cast<unsigned long long>(r.wakes), static_cast<double>(s.p50_ns) * 1e-3,
              static_cast<double>(s.p99_ns) * 1e-3, static_cast<double>(s.max_ns) * 1e-3);
  std::printf("  late > 100 us: %llu, > 500 us: %llu, > 1 period: %llu\n",
              static_cast<unsigned long long>(r.over_100us), static_cast<unsigned long long>(r.over_500us),
              static_cast<unsigned long long>(r.over_period));
  std::printf("  overruns %llu (%.1f per minute), missed slots %llu\n",
              static_cast<unsigned long long>(r.overruns), static_cast<double>(r.overruns) / minutes,
              static_cast<unsigned long long>(r.missed_slots));
  // A late wake-up without an involuntary switch was not this kernel preempting the loop: the
  // vCPU itself did not run (the host), or the timer interrupt came late.
  std::printf("  loop thread: %ld page faults (%ld major), %ld involuntary context switches\n", r.minflt,
              r.majflt, r.nivcsw);
  if (steal0 >= 0 && steal1 >= 0)
    std::printf(
        "  steal time (all CPUs) %.2f s over the run (%.2f %% of one CPU)\n",
        static_cast<double>(steal1 - steal0) / static_cast<double>(sysconf(_SC_CLK_TCK)),
        100.0 * static_cast<double>(steal1 - steal0) / static_cast<double>(sysconf(_SC_CLK_TCK)) / elapsed);
  return 0;
}
