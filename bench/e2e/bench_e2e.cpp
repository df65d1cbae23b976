// End to end, in real time: ciidd (QPCC standing controller, SCHED_FIFO 80 on CPU 1 when allowed)
// and ciid-sim (the Go2 on flat ground) as two processes, for CIID_E2E_SECONDS (default 30) of
// wall time, over DDS (this machine) or with the motors on vcan0..3 (the QEMU guest). One iteration
// per benchmark; the figures are the daemon's own histograms (final status line), as counters:
//   tick_*_us     tick duration (read state, controller, filter, write) p50 / p99 / max
//   wake_*_us     wake-up latency (wake - deadline) p50 / p99 / max
//   age_*_us      age of the state each tick ran on (tick time - state stamp) p50 / p99 / max
//   overruns_per_min, rate_hz (ticks per second of slots), missed_slots
// Goal (issue 8): tick p99 <= 200 us for the Go2; zero overruns per minute on an idle machine.
// ...DdsPinned: the same with the loop alone on CPU 1 (simulator and the daemon's other threads
// on CPU 0). The machine's own floor: bench/daemon's bench_wakeup.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "realtime_pair.hpp"

namespace rt = ciid::test::realtime;

namespace {

double seconds() {
  const char* e = std::getenv("CIID_E2E_SECONDS");
  return e != nullptr ? std::atof(e) : 30.0;
}

void run(benchmark::State& st, bool can, int others_cpu = -1) {
  if (can && !std::filesystem::exists("/sys/class/net/vcan3")) {
    st.SkipWithError("vcan0..vcan3 missing: run through scripts/run-can-tests.sh");
    return;
  }
  rt::Options o;
  // DDS domain ids stop at 232: 220..231 (220 + pid % 11, +1 over CAN).
  o.domain = 220 + static_cast<int>(getpid() % 11) + (can ? 1 : 0);
  o.seconds = seconds();
  o.can = can;
  o.others_cpu = others_cpu;
  rt::Figures f;
  std::string dir;
  for (auto _ : st) {
    rt::Pair p = rt::start(o);
    rt::stop(p, o.seconds);
    f = rt::parse_status(ciid::test::read_file(p.dir + "/ciidd.log"));
    dir = p.dir;
    if (p.daemon.status != 0 || !f.parsed) {
      st.SkipWithError(("the daemon failed; logs in " + dir).c_str());
      return;
    }
    std::filesystem::remove_all(dir);
  }
  const double slots = static_cast<double>(f.ticks + f.missed_slots);
  st.counters["tick_p50_us"] = static_cast<double>(f.tick[0]);
  st.counters["tick_p99_us"] = static_cast<double>(f.tick[1]);
  st.counters["tick_max_us"] = static_cast<double>(f.tick[2]);
  st.counters["wake_p50_us"] = static_cast<double>(f.wake[0]);
  st.counters["wake_p99_us"] = static_cast<double>(f.wake[1]);
  st.counters["wake_max_us"] = static_cast<double>(f.wake[2]);
  st.counters["age_p50_us"] = static_cast<double>(f.age[0]);
  st.counters["age_p99_us"] = static_cast<double>(f.age[1]);
  st.counters["age_max_us"] = static_cast<double>(f.age[2]);
  st.counters["overruns_per_min"] = static_cast<double>(f.overruns) / (slots / 60'000.0);
  st.counters["missed_slots"] = static_cast<double>(f.missed_slots);
  st.counters["rate_hz"] = 1000.0 * static_cast<double>(f.ticks) / slots;
}

void BM_E2E_Go2StandingDds(benchmark::State& st) { run(st, false); }
void BM_E2E_Go2StandingVcan(benchmark::State& st) { run(st, true); }
// The loop alone on CPU 1: the simulator and the daemon's other threads (DDS, publishers,
// supervisor) on CPU 0.
void BM_E2E_Go2StandingDdsPinned(benchmark::State& st) { run(st, false, 0); }

}  // namespace

BENCHMARK(BM_E2E_Go2StandingDds)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_E2E_Go2StandingDdsPinned)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK(BM_E2E_Go2StandingVcan)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();
BENCHMARK_MAIN();
