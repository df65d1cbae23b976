#pragma once
// A futex on a 32-bit counter: how a thread that must not lock a mutex (the 1 kHz loop, the sim's
// lockstep step) sleeps until a DDS listener bumps the counter, and how the listener wakes it.
// RT-safe: no allocation, no lock; the wait is bounded.
#include <linux/futex.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstdint>
#include <ctime>

namespace ciid::transport {

// Sleeps while word == seen, at most ns nanoseconds (a wake, a signal or a spurious return may end
// it sooner: callers re-check their condition).
inline void futex_wait(std::atomic<std::uint32_t>& word, std::uint32_t seen, std::int64_t ns) noexcept {
  timespec ts{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAIT_PRIVATE, seen, &ts, nullptr, 0);
}

// Wakes one thread waiting on word (cheap when none waits).
inline void futex_wake(std::atomic<std::uint32_t>& word) noexcept {
  syscall(SYS_futex, reinterpret_cast<std::uint32_t*>(&word), FUTEX_WAKE_PRIVATE, 1, nullptr, nullptr, 0);
}

}  // namespace ciid::transport
