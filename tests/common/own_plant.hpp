#pragma once
// The controller as its own plant, for the tests that step() never allocates: each tick the state
// moves by the velocity the step predicted (v⁺, then q ⊕ dt v⁺), with Eigen's malloc check on and
// every allocation counted. The solver stops at 100 iterations so that ticks which do not converge
// stay short: these loops test allocation, not convergence.
#include <Eigen/Core>
#include <cstddef>
#include <utility>

#include "alloc_counter.hpp"
#include "ciid/control/controller.hpp"
#include "ciid/dynamics/algorithms.hpp"

namespace ciid::test {

// Runs `ticks` ticks from x (moved in place). Each tick steps on measure(x) (the state the
// controller is given) and then calls after(cmd) while x is still this tick's state. Returns the
// allocations counted over the ticks.
template <class Measure, class After>
std::size_t run_as_own_plant(control::Controller& c, const control::Controller::Targets& t, control::State& x,
                             int ticks, Measure&& measure, After&& after) {
  qpcc::Settings qs = c.settings().solver;
  qs.max_iter = 100;
  c.set_solver_settings(qs);
  control::Command cmd = c.make_command();
  Eigen::VectorXd qn = x.q;
  AllocationScope scope;
  Eigen::internal::set_is_malloc_allowed(false);
  for (int tick = 0; tick < ticks; ++tick) {
    c.step(measure(x), t, cmd);
    after(cmd);
    x.v = cmd.v_next;
    dynamics::integrate(c.model(), x.q, x.v, c.settings().dt, qn);
    x.q = qn;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  return scope.count();
}

// The same, the controller given the state itself.
template <class After>
std::size_t run_as_own_plant(control::Controller& c, const control::Controller::Targets& t, control::State& x,
                             int ticks, After&& after) {
  return run_as_own_plant(
      c, t, x, ticks, [](const control::State& s) -> const control::State& { return s; },
      std::forward<After>(after));
}

}  // namespace ciid::test
