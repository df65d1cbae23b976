#pragma once
// Task targets scheduled for a future tick (TaskTargets.apply_at_tick): a fixed-capacity queue in
// tick order, sized at configure time (targets.queue in the daemon config). The loop pushes what
// arrived and pops what is due; nothing allocates after construction. A full queue drops the new
// entry and counts it: the loop never waits and never grows memory for a sender that runs ahead.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "ciid/daemon/tick_data.hpp"

namespace ciid::daemon {

class TargetQueue {
 public:
  // Configure time (allocates `capacity` entries). capacity >= 1.
  explicit TargetQueue(std::size_t capacity);

  // RT-safe. Inserts in tick order; entries for the same tick stay in arrival order. False (and
  // counted in dropped()) when full.
  bool push(std::uint64_t apply_at_tick, const TargetsInput& targets) noexcept;
  // RT-safe. Removes the earliest entry due at `tick` (apply_at_tick <= tick) into out; false when
  // none is due. An entry due before `tick` (it arrived after its tick) is counted in late().
  bool pop_due(std::uint64_t tick, TargetsInput& out) noexcept;

  [[nodiscard]] std::size_t size() const noexcept { return count_; }
  [[nodiscard]] std::size_t capacity() const noexcept { return slots_.size(); }
  [[nodiscard]] std::size_t high_water() const noexcept { return high_water_; }
  [[nodiscard]] std::uint64_t dropped() const noexcept { return dropped_; }
  [[nodiscard]] std::uint64_t late() const noexcept { return late_; }

 private:
  struct Slot {
    std::uint64_t tick = 0;
    TargetsInput targets{};
  };
  std::vector<Slot> slots_;           // storage; entries never move
  std::vector<std::uint32_t> order_;  // slot indices in tick order: order_[0..count_)
  std::vector<std::uint32_t> free_;   // free slot indices: free_[0..capacity - count_)
  std::size_t count_ = 0;
  std::size_t high_water_ = 0;
  std::uint64_t dropped_ = 0, late_ = 0;
};

}  // namespace ciid::daemon
