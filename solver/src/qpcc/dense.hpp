#pragma once
// Small dense helpers of the QPCC solve (internal to ciid::qpcc; no allocation).
#include <Eigen/Core>

namespace ciid::qpcc::detail {

// True when no entry is NaN or ±inf, as Eigen's allFinite(). That one tests x − x == x − x entry by
// entry with an early exit (scalar code): on the "4 feet" bench sequence the input checks and the
// Q0 check were 17% of a warm tick's instructions at 8 contacts and 9% at 16. Here x·0 is ±0 for
// finite x and NaN otherwise, and the vectorized sum of those is 0 exactly when every entry is
// finite.
template <class Derived>
bool all_finite(const Eigen::DenseBase<Derived>& m) {
  return (m.derived().array() * 0.0).sum() == 0;
}

}  // namespace ciid::qpcc::detail
