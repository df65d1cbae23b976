#include "ciid/daemon/target_queue.hpp"

#include <algorithm>
#include <stdexcept>

namespace ciid::daemon {

TargetQueue::TargetQueue(std::size_t capacity) : slots_(capacity), order_(capacity), free_(capacity) {
  if (capacity == 0) throw std::invalid_argument("TargetQueue: capacity must be >= 1");
  for (std::size_t i = 0; i < capacity; ++i) free_[i] = static_cast<std::uint32_t>(capacity - 1 - i);
}

bool TargetQueue::push(std::uint64_t apply_at_tick, const TargetsInput& targets) noexcept {
  if (count_ == slots_.size()) {
    ++dropped_;
    return false;
  }
  const std::uint32_t s = free_[slots_.size() - count_ - 1];
  slots_[s].tick = apply_at_tick;
  slots_[s].targets = targets;
  // From the back: a sender streaming in tick order appends without shifting anything. Only the
  // small index array moves, never the entries.
  std::size_t pos = count_;
  while (pos > 0 && slots_[order_[pos - 1]].tick > apply_at_tick) {
    order_[pos] = order_[pos - 1];
    --pos;
  }
  order_[pos] = s;
  ++count_;
  high_water_ = std::max(high_water_, count_);
  return true;
}

bool TargetQueue::pop_due(std::uint64_t tick, TargetsInput& out) noexcept {
  if (count_ == 0) return false;
  const std::uint32_t s = order_[0];
  if (slots_[s].tick > tick) return false;
  if (slots_[s].tick < tick) ++late_;
  out = slots_[s].targets;
  std::copy(order_.begin() + 1, order_.begin() + static_cast<std::ptrdiff_t>(count_), order_.begin());
  --count_;
  free_[slots_.size() - count_ - 1] = s;
  return true;
}

}  // namespace ciid::daemon
