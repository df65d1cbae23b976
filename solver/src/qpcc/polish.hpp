#pragma once
// Polish: the QPCC restricted to one piece of its feasible set. With every contact's mode (and a
// sliding contact's direction angle) and the actuators' active bounds fixed, the problem is an
// equality-constrained convex QP, solved to full precision by the method of multipliers on a
// single factorization. An active-set loop corrects the guess when an inequality of the piece is
// violated, and a Newton iteration on the sliding angles (gradient from the multipliers by the
// envelope theorem, Hessian from the sensitivity of the piece's solution on its own factor) makes
// the result stationary in them too.
// Internal to ciid::qpcc; real-time safe (works in the Workspace only).
#include "ciid/qpcc/qpcc.hpp"

namespace ciid::qpcc::detail {

struct PolishOutcome {
  bool success = false;
  int solves = 0;
};

// True once the running solve has passed its wall-clock deadline (Workspace::deadline).
inline bool past_deadline(const Workspace& w) noexcept {
  return w.has_deadline && std::chrono::steady_clock::now() >= w.deadline;
}

// Sets the guess (w.pmodes, w.ptheta, w.pact) from the splitting copies x̂, σ̂ and w.modes.
void guess_from_iterate(const Problem& p, Workspace& w) noexcept;

// Runs the polish from the guess in w, starting the multiplier iteration at w.xhat. Needs w.Q0,
// w.q0, w.G assembled. On success writes the solution to w.xhat, w.shat (exactly on the NCP set
// and in the box), the multipliers to w.y, w.ys, the modes to w.modes, and keeps the guess
// (w.polish_valid) for the next warm start. On failure leaves w.xhat, w.shat, w.y, w.ys untouched.
PolishOutcome polish(const Problem& p, const Settings& st, Workspace& w) noexcept;

// Neighbourhood search from the solution in w (x̂, σ̂, y, yσ, modes, with its guess set): polishes
// every piece one contact's mode away and moves to the best while the objective falls by more
// than a relative 1e-12. f_best is the objective of the solution in w (+inf if it is not a
// solution); on return w holds the best found. True when it replaced the solution.
bool explore(const Problem& p, const Settings& st, Workspace& w, double& f_best, int& solves,
             int& pieces) noexcept;

// After a successful polish whose piece has sliding contacts: polishes the piece with all of them
// sticking and keeps it when its objective is lower. The
// polish corrects a guess only where an inequality of its piece is violated or a held one wants
// release, so from a sliding piece it never tries stick for a contact whose slip should stop (a
// warm start then creeps on). True when the solution in w was replaced. Uses the neighbourhood
// search's best-solution store.
bool try_stick(const Problem& p, const Settings& st, Workspace& w, int& solves) noexcept;

// After a successful polish with sticking contacts (inside the cone or held on its boundary) whose
// no-slip multipliers y_σ,T exceed Settings::polish_slide_threshold (relative): polishes the piece
// where those contacts slide along y_σ,T (the slip that lowers the objective) and keeps it when its
// objective is lower. The polish leaves a stick piece only when its force leaves the cone, which
// with cheap torques it need not do while a task pulls the body along. True when replaced.
bool try_slide(const Problem& p, const Settings& st, Workspace& w, int& solves) noexcept;

// ½ x̂ᵀ Q0 x̂ − q0ᵀ x̂ (the objective without its constant) at w.xhat; uses w.prhs as scratch.
double objective_at_copies(Workspace& w) noexcept;

// For tests (allocates): the piece's value V(θ) over the sliding angles at the guess in w.
struct AngleHessians {
  bool analytic = false;                            // the analytic Hessian's iteration settled
  double objective = 0;                             // V at the guess's angles
  Eigen::VectorXd gradient;                         // ∇V (envelope theorem), nc
  Eigen::MatrixXd hessian, hessian_fd;              // analytic, central differences of ∇V (nc × nc)
  Eigen::VectorXd tied_gradient, tied_gradient_fd;  // ∇θ of the tied actuator's value (w.ptied ≥ 0)
};
// Solves the piece of the guess (w.pmodes, w.ptheta, w.pact, w.pcorner, w.ptied) from w.xhat and
// fills out, the differences with angle step `step` (rad). Needs w.Q0, w.q0, w.G assembled (a solve
// of p did that). False when the piece (or a perturbed one) cannot be solved.
bool angle_hessians_for_test(const Problem& p, const Settings& st, Workspace& w, double step,
                             AngleHessians& out) noexcept;

}  // namespace ciid::qpcc::detail
