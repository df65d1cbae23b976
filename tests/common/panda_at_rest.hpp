#pragma once
// The Panda at rest at one pose away from its limits and singularities (the pad well above the
// sanding table): the measured-state and rest-hold tests start the free-space controller there.
#include "ciid/control/controller.hpp"

namespace ciid::test {

inline control::State panda_at_rest(const control::Controller& c) {
  control::State s = c.make_state();
  s.q.tail(c.na()) << 0.1, -0.4, 0.05, -2.1, 0.02, 1.9, 0.7;
  return s;
}

}  // namespace ciid::test
