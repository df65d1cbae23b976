#pragma once
// The QPCC solver: contact-implicit inverse dynamics as a quadratic program with frictional
// complementarity constraints (paper eq. 8), solved by an augmented Lagrangian (BCL outer loop)
// with alternating minimization (smooth linear solve, then exact projections).
//
//   minimize   ½‖A λa + B λc + b‖² + ½‖λa − λ̄a‖²_Wa + ½‖λc − λ̄c‖²_Wc
//   subject to σ = C λa + D λc + g,   lo ≤ λa ≤ hi,
//              for every contact i:  K_μi ∋ λc,i ⊥ σi + Γ(σi) ∈ K_μi*,  Γ(σ) = (0, 0, μ‖σ_T‖).
//
// Each contact 3-vector is ordered (t1, t2, n). K_μ = {‖λ_T‖ ≤ μ λ_N}.
//
// Usage (ProxSuite style; sizes fixed at configure time, the tick never allocates):
//   ciid::qpcc::Solver s({.na = 12, .nc = 4, .m = 18});   // configure time: allocates
//   each tick:  s.problem.A = ...; (same sizes: Eigen does not reallocate) ...; s.solve();
//               use s.results.lambda_a, s.results.status, ...
// or the free functions init / solve on separate Problem, Workspace, Results objects.
#include <Eigen/Core>

#include <chrono>
#include <cstdint>
#include <limits>
#include <vector>

namespace ciid::qpcc {

// Outcome of a solve. Only Solved means the tolerances were met; every other status still leaves
// finite numbers in Results (the best iterate, or zeros for InvalidInput/NumericalFailure).
enum class Status : std::uint8_t {
  NotRun,            // solve() has not been called since init.
  Solved,            // primal and dual residuals below tolerance.
  MaxIterations,     // iteration limit reached; Results holds the last (projected, feasible) iterate.
  TimeLimit,         // Settings::time_limit_us reached; as MaxIterations.
  NumericalFailure,  // factorization failed or a non-finite number appeared; Results zeroed.
  InvalidInput,      // the Problem holds NaN/Inf, lo > hi, μ < 0, W < 0, or sizes differ from init.
};
const char* to_string(Status s) noexcept;

// Contact mode of the returned pair (λc,i, σi).
enum class Mode : std::uint8_t {
  Stick,  // σ = 0, λ inside K_μ.
  Slide,  // σ_N = 0, σ_T = s d (s > 0), λ = (−μ λ_N d, λ_N) on the cone's boundary.
  Break,  // λ = 0, σ_N ≥ 0.
};
const char* to_string(Mode m) noexcept;

// Problem sizes, fixed at init.
struct Dims {
  Eigen::Index na = 0;  // actuator impulses.
  Eigen::Index nc = 0;  // contacts (3 unknowns each).
  Eigen::Index m = 0;   // task rows: rows of A and of B (may be 0).
  friend bool operator==(const Dims&, const Dims&) = default;
};

// Numbers of one problem. Construct once with its Dims (allocates); then overwrite the entries each
// tick keeping the sizes (assignment of same-sized Eigen objects does not allocate).
struct Problem {
  Problem() = default;
  // Sizes everything; zeros except lambda_a_min = −inf, lambda_a_max = +inf, mu = 0.
  explicit Problem(const Dims& dims);
  Dims dims() const noexcept;  // as given at construction (na, nc, m).

  Eigen::MatrixXd A;             // m × na
  Eigen::MatrixXd B;             // m × 3nc
  Eigen::VectorXd b;             // m
  Eigen::MatrixXd C;             // 3nc × na
  Eigen::MatrixXd D;             // 3nc × 3nc, symmetric positive semidefinite (a Delassus matrix)
  Eigen::VectorXd g;             // 3nc
  Eigen::VectorXd mu;            // nc, friction coefficients ≥ 0
  Eigen::VectorXd lambda_a_min;  // na; ≤ −1e30 (or −inf) means unbounded below
  Eigen::VectorXd lambda_a_max;  // na; ≥ 1e30 (or +inf) means unbounded above
  Eigen::VectorXd Wa;            // na, diagonal weights ≥ 0 (may be zero)
  Eigen::VectorXd lambda_a_ref;  // na
  Eigen::VectorXd Wc;            // 3nc, diagonal weights ≥ 0 (may be zero)
  Eigen::VectorXd lambda_c_ref;  // 3nc

 private:
  Dims dims_{};
};

// Tolerances, limits and the penalty schedule. Defaults are documented in docs/qpcc.md.
struct Settings {
  // Convergence: primal ‖splitting gaps‖∞ ≤ eps_abs + eps_rel·scale and dual residual likewise,
  // where scale is the ∞-norm of the iterate (primal) or of the gradient terms (dual).
  double eps_abs = 1e-8;
  double eps_rel = 1e-8;
  int max_iter = 3000;        // total inner (alternating) iterations over all outer iterations
  int max_outer_iter = 1000;  // BCL outer iterations
  int max_inner_iter = 50;    // inner iterations within one outer iteration
  double time_limit_us = 0;   // wall-clock budget of one solve; 0 = none

  // Penalties ξ (λa), η (λc), ρ (σ). Initial values are penalty_init times a scale computed from
  // the problem (the mean diagonal of the Hessian for ξ, η; of [C D]ᵀ[C D] relative to it for ρ),
  // so the defaults work whatever the units.
  double penalty_init = 0.1;
  double penalty_increase = 2.0;  // factor when the primal residual did not fall enough (refactor)
  double penalty_max = 1e10;      // relative to the initial value
  // BCL (Conn, Gould, Toint 1991) tolerance schedule with penalty µ (relative):
  // on success  ηk ← ηk·µ^−bcl_beta, ωk ← ωk·µ^−1; on failure ηk ← η0·µ^−bcl_alpha, ωk ← ω0·µ^−1.
  double bcl_alpha = 0.1;
  double bcl_beta = 0.9;
  double bcl_eta_init = 10;   // initial primal tolerance, relative to the problem scale
  double bcl_omega_init = 1;  // initial inner (dual) tolerance, relative
  // When the largest raise factor reaches this on a failed outer iteration, the raises start over
  // (iterate, multipliers and mode profile kept): a point where the copies cannot meet is left
  // instead of frozen by ever larger penalties. 0 = never.
  double bcl_restart_ratio = 1e7;

  // Mode-aware penalty profile: a block whose copy sits on its constraint (an actuator at a bound,
  // λ̂ = 0 of a breaking contact, σ̂ = 0 of a sticking one) gets its penalty multiplied by
  // √ratio, a free block divided by √ratio. Free directions then converge fast and constrained
  // ones are enforced firmly; 1 disables.
  double mode_penalty_ratio = 1e3;

  // Start from the previous solve's primal, multipliers and penalties (if it ended finite).
  bool warm_start = true;

  // Polish (active-set Newton on a mode guess, see docs/qpcc.md): with the contact modes and the
  // actuator active set fixed the QPCC is an equality-constrained QP (plus one angle per sliding
  // contact), solved to full precision by a few linear solves. It is tried first from the warm
  // start's modes, then from the augmented-Lagrangian iterate once its modes have been stable for
  // polish_stable_iter inner iterations (and again after doubling that count on failure).
  // On by default: it returns the exact optimum of the identified piece, and a warm tick whose
  // active set still holds needs no ALM iteration. `polish = false` leaves the ALM alone (slow to
  // reach tight tolerances: it stops at max_iter on most Go2-sized cold problems).
  bool polish = true;
  int polish_stable_iter = 4;
  int polish_max_solves = 40;  // linear solves (factorizations) per polish attempt
  // After a polish that ends with sliding contacts, also polish the piece where they all stick and
  // keep the cheaper: the polish's own corrections never turn a slide into stick while the slide
  // stays consistent, so without this check a slip that should stop creeps on from tick to tick.
  // Off by default: the extra polish costs up to its whole solve budget on ticks with sliding
  // contacts (Panda nc = 4 warm median 9 -> 72 µs), and it did not make the sanding pad stop.
  bool polish_try_stick = false;
  // After a successful polish with sticking contacts (inside the cone or held on its boundary)
  // whose no-slip rows' multipliers say the objective falls if they slip (|y_σ,T| above
  // polish_slide_threshold × the gradient scale max(‖q0‖∞, mean diag Q0 · ‖x‖∞)): also polish the
  // piece where those contacts slide along that direction, and keep the cheaper. The polish's own
  // corrections leave a stick piece only when its force leaves the cone, and with cheap torques a
  // stick force can stay inside the cone while the task pulls the body away: a warm start then
  // holds a pad that should slide (franka_sanding on a one-tick-old state, docs/qpcc.md).
  bool polish_try_slide = false;
  double polish_slide_threshold = 1e-6;
  // The polish's Newton step on the sliding angles with the analytic Hessian of V(θ) (the piece's
  // sensitivity, back-substituted on its own factor: no re-solve per sliding contact) instead of
  // forward differences (one re-solve per sliding contact, accurate to ~1e-2). Off by default
  // (session 8): with it the Franka sanding pad over the CAN path sticks (path 13.6 cm off, slide
  // fraction 0), a case not understood yet; see docs/qpcc.md, "Angle Hessian". Off, a polish
  // attempt still switches to it (with half its solve budget again) when a finite-difference step
  // finds no decrease: near the optimum at tight tolerances those steps stall.
  bool polish_analytic_hessian = false;
  // The first finite-difference angle step of a polish starts from the Hessian of the last one
  // computed, when it belongs to the same piece (modes, held corners, actuator bounds): on a warm
  // tick the piece and its curvature barely change, and the differences cost one re-solve per
  // sliding contact (4 feet nc = 16: three of the five solves of a tick). Further steps of the
  // same call update it with the secant (BFGS) of the step just taken. When a step from it finds
  // no decrease, the Hessian is computed afresh at the point and the step retried.
  bool polish_reuse_hessian = true;
  int polish_reuse_hessian_steps = 4;  // steps per polish call from the kept Hessian, at most
  // Neighbourhood search after a solve: from the solution found, polish every piece that differs
  // in one contact's mode (sliding tried from several directions) and move to the best; repeat
  // while it improves. It finds the global optimum far more often (the problem is nonconvex) at
  // the price of 2-6 polishes per contact. Cold solves (first tick, after a reset) only by
  // default: a warm start tracks the previous tick's optimum.
  bool explore_cold = false;
  bool explore_warm = false;
  int explore_directions = 8;  // starting angles tried for a contact switched to sliding
  // Also polish the pieces two contacts' modes away, when there are at most this many contacts
  // (the pairs grow as nc², each with up to 16 starts).
  int explore_pairs_max_contacts = 2;
  int explore_max_solves = 400;  // factorization budget of one search (bounds a cold solve's time)
};

// Everything solve() needs besides the Problem, sized by init(). Its members are the solver's
// internals (the warm-start state lives here); read them only for diagnostics.
struct Workspace {
  Dims dims{};
  bool initialized = false;
  bool warm_valid = false;  // previous solve left a usable warm start
  // The running solve's end (Settings::time_limit_us): the augmented Lagrangian, the polish and the
  // neighbourhood search stop there. has_deadline is false without a limit.
  std::chrono::steady_clock::time_point deadline{};
  bool has_deadline = false;
  // A solve stopped by its time limit leaves its outer-loop state here, and the next warm solve
  // goes on from it (penalty raises, BCL tolerances, polish schedule) instead of starting the
  // schedule over: a solve that needs several ticks' budgets then gets them, one tick at a time.
  bool resume = false;
  struct OuterLoopState {
    double mu = 0, eta = 0, omega = 0;  // BCL raise factor and tolerances
    double dscale = 0;                  // the inner loop's gradient scale
    int inner = 0;                      // inner iterations made (0: stopped between outer ones)
    int stable = 0, next_polish = 0;    // the polish schedule
    bool free_tried = false;
  } resume_at{};
  Eigen::VectorXd resume_y, resume_ys;  // the multipliers before the returned copies moved them
  // Splitting copies, multipliers and penalties carried between solves.
  Eigen::VectorXd xhat;  // (λ̂a, λ̂c): na + 3nc
  Eigen::VectorXd shat;  // σ̂: 3nc
  Eigen::VectorXd y;     // multipliers of λ = λ̂: na + 3nc
  Eigen::VectorXd ys;    // multipliers of σ = σ̂: 3nc
  // Penalties per constraint block, raised block by block by the BCL loop: pen holds ξ per
  // actuator and η per contact (repeated 3×), rho_v holds ρ per contact (repeated 3×).
  Eigen::VectorXd pen;    // na + 3nc
  Eigen::VectorXd rho_v;  // 3nc
  Eigen::VectorXd pen0;   // initial (cold) values, for the cap penalty_max
  Eigen::VectorXd rho0;
  Eigen::VectorXd pen_bcl;             // BCL raise factors (monotone within a solve), per entry of pen
  Eigen::VectorXd rho_bcl;             // per entry of rho_v
  Eigen::VectorXd pen_prof, rho_prof;  // mode profile factors (see Settings::mode_penalty_ratio)
  // Scratch.
  Eigen::MatrixXd Gs;   // diag(√ρ) G
  Eigen::MatrixXd E;    // [A B]: m × n
  Eigen::MatrixXd G;    // [C D]: 3nc × n
  Eigen::MatrixXd Q0;   // EᵀE + diag(W): n × n
  Eigen::MatrixXd GtG;  // GᵀG
  Eigen::MatrixXd K;    // factor of the reduced SPD matrix (lower Cholesky in place)
  Eigen::VectorXd q0;   // −Eᵀb + W r
  Eigen::VectorXd x, s, rhs, tmp_n, tmp_s, xhat_prev, shat_prev;
  Eigen::VectorXd r_m;  // m
  std::vector<Mode> modes;
  bool gtg_valid = false;  // GtG computed for the current problem (only the ALM needs it)

  // Polish state: the mode guess (kept between solves for the warm start) and its scratch.
  bool polish_valid = false;         // pmodes / ptheta / pact hold the last solution's active set
  std::vector<Mode> pmodes;          // nc
  Eigen::VectorXd ptheta;            // nc: sliding direction angle in the (t1, t2) plane
  std::vector<signed char> pact;     // na: −1 at lower bound, +1 at upper, 0 free
  std::vector<signed char> pcorner;  // nc: a breaking contact held at σ_N = 0 (λ = 0 and σ_N = 0)
  // (na + 5nc) × n: the active constraint rows (row-major: built and read row by row)
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> R;
  Eigen::MatrixXd Rs;              // (na + 5nc) × n: the scaled velocity rows in z
  Eigen::VectorXd rr, rho_r, nu;   // na + 5nc: right-hand sides, penalties (velocity rows), multipliers
  std::vector<Eigen::Index> prow;  // nc: first row of each contact
  // The rows that fix a variable or tie it to another (actuator bounds, λc = 0 of a break, the
  // friction law of a slide) are eliminated: x = px0 + Z z, Z with one nonzero (pzs) per row of x,
  // so a piece is solved in the nz free variables against its velocity rows only.
  std::vector<Eigen::Index> pzi;           // n: z index of each entry of x (−1 fixed)
  std::vector<Eigen::Index> pzprim;        // n: for each z, the entry of x equal to it (scale 1)
  std::vector<Eigen::Index> pfree;         // n: the entries of x a z moves, then the fixed ones (ascending)
  std::vector<Eigen::Index> ppivot;        // na + 5nc: a row's eliminated column (−1 for velocity rows)
  std::vector<Eigen::Index> pgrow;         // na + 5nc: the velocity rows of the piece (rows of R)
  Eigen::VectorXd pzs, px0;                // n: scale of x_i in z, fixed values
  Eigen::VectorXd pz, pzp, pzh, pzr, pgf;  // n (nz used): z, its previous value, Zᵀ(q0 − Q0 px0), rhs; n: ∇f
  Eigen::MatrixXd pA;                      // (na + 5nc) × n: velocity rows in z (ng × nz used)
  Eigen::VectorXd pc, pgn;                 // na + 5nc: their right-hand sides and multipliers
  Eigen::MatrixXd Kp;  // n × n: factor of Zᵀ Q0 Z + Aᵀ diag(ρ) A + εI (nz × nz used)
  Eigen::VectorXd px, px_prev, px_save, prhs, pres, ps;  // n, n, n, n, na + 5nc, 3nc
  Eigen::VectorXd pgrad, pgrad0, ptheta0;                // nc
  Eigen::MatrixXd pH;                                    // nc × nc: Hessian of V(θ) over the sliding angles
  // The last finite-difference Hessian and the piece it was computed on (polish_reuse_hessian).
  Eigen::MatrixXd pH_keep;  // nc × nc
  std::vector<Mode> pH_keep_modes;
  std::vector<signed char> pH_keep_corner, pH_keep_act;
  bool pH_keep_valid = false;
  bool pH_warm = false;  // this solve started warm: the only ones that keep the Hessian
  // This polish call: steps taken from the kept Hessian (secant-updated after each), and whether
  // the last step was one of them (its base still in ptheta0 / pgrad0).
  int pH_steps = 0;
  bool pH_quasi = false;
  bool pflat = false;  // the last angle step (kept Hessian) predicted a decrease within the objective's noise
  Eigen::VectorXd pqs, pqy, pqhs;  // nc: the secant update's step, gradient change, H·step
  // The piece whose factor Kp holds (nz free variables, ng velocity rows in pA, penalties rho_r),
  // left by the last successful solve of a piece's rows; −1 once Kp, pA or rho_r are reused. The
  // analytic angle Hessian back-substitutes on that factor instead of re-solving the piece.
  Eigen::Index pfact_nz = -1, pfact_ng = -1;
  // Its sensitivities, one column per contact (sliding angles used): dz/dθ and its previous
  // iterate (n × nc, nz used), ∂²L/∂z∂θ (n × nc), dπ/dθ, ∂c/∂θ and the rows' residual
  // ((na + 5nc) × nc, ng used).
  Eigen::MatrixXd psz, psz_prev, psb, psy, psc, psr;
  // An actuator bound held by the sliding angles instead of a row (when the piece has no room for
  // another row): index (−1 none) and side (−1 lower, +1 upper); with ∇ of its value in the angles.
  Eigen::Index ptied = -1;
  signed char ptied_sign = 0;
  Eigen::VectorXd pdh, pv;  // nc: ∇θ of the tied actuator's value, scratch
  // Free-angle Newton (a piece whose sliding directions must follow the velocities, polish.cpp):
  // unknowns u = (z, θ) (nz + angles ≤ n), J = ∂x/∂u, Q0 J, the Lagrangian's Hessian in u.
  Eigen::MatrixXd pJ, pQJ, pHu;             // n × n (n × nu, n × nu, nu × nu used)
  Eigen::VectorXd pu, pdu, pgu, pwv;        // n (nu used): u, step, ∇u f, scratch row
  Eigen::VectorXd pcv, pnu;                 // na + 5nc: row values, multipliers of the step
  std::vector<Eigen::Index> pthidx, prowg;  // nc: angle's index in u (−1 none); rows: index in pgrow
  double plm = 0;  // its Levenberg–Marquardt shift at the first step of the last call (warm solves)
  // Its warm start between solves (a controller's ticks): the last two solves that converged on one
  // piece, named by its guess (modes, corners, actuator bounds, tied bound) and sizes, with their
  // points u (pfa_u1 the last, pfa_u2 the one before, when pfa_count is 2) and the last one's row
  // multipliers. pfa_solve1 / 2: their solve_count. Dropped with the warm start.
  int pfa_count = 0;
  std::uint64_t pfa_solve1 = 0, pfa_solve2 = 0;
  Eigen::Index pfa_nz = -1, pfa_ng = -1, pfa_tied = -1;
  signed char pfa_tied_sign = 0;
  std::vector<Mode> pfa_modes;
  std::vector<signed char> pfa_corner, pfa_act;
  Eigen::VectorXd pfa_u1, pfa_u2, pfa_nu;  // n, n, na + 5nc
  std::uint64_t solve_count = 0;           // solves started on this workspace
  // Set during the neighbourhood search only: its polishes may also tie a bound to the angles and
  // release the bounds of an inconsistent piece (the polishes of a plain solve fail fast there and
  // let the augmented Lagrangian go on, which more often ends solved).
  bool psearch = false;
  // The polish may free the sliding directions of a piece that is empty at fixed angles (set by
  // solve(): for the warm start and for nearly NCP-feasible iterates of the augmented Lagrangian).
  bool pfree_angles = false;
  // Best solution of the neighbourhood search.
  Eigen::VectorXd bx, by, bs, bys, btheta;
  std::vector<Mode> bmodes;
  std::vector<signed char> bact, bcorner;
  Eigen::Index btied = -1;
  signed char btied_sign = 0;
};

struct Results {
  Eigen::VectorXd lambda_a;  // na: the projected copy λ̂a, exactly within [lo, hi]
  Eigen::VectorXd lambda_c;  // 3nc: the projected copy λ̂c, exactly in the cones
  Eigen::VectorXd sigma;     // 3nc: C λa + D λc + g at the returned impulses
  Eigen::VectorXd y_a;       // na: multipliers of λa = λ̂a
  Eigen::VectorXd y_c;       // 3nc: multipliers of λc = λ̂c
  Eigen::VectorXd y_sigma;   // 3nc: multipliers of σ = σ̂
  std::vector<Mode> modes;   // nc: mode of each returned (λc,i, σi)
  // Per contact, max of: dist(λ, K_μ), dist(σ + Γ(σ), K_μ*), |λ·(σ + Γ(σ))|.
  Eigen::VectorXd contact_complementarity;  // nc

  Status status = Status::NotRun;
  double objective = 0;        // full objective (constants included) at the returned impulses
  double primal_residual = 0;  // ‖(λ − λ̂, σ − σ̂)‖∞ at the last iterate
  double dual_residual = 0;    // ‖stationarity of the Lagrangian‖∞ at the last iterate
  double complementarity = 0;  // max of contact_complementarity (0 if nc = 0)
  int iterations_inner = 0;
  int iterations_outer = 0;
  int factorizations = 0;
  int polish_solves = 0;            // linear solves spent in polish attempts
  bool polished = false;            // the result came from a successful polish
  bool warm_started = false;        // started from the previous solve (Settings::warm_start and a usable one)
  int explored = 0;                 // pieces polished by the neighbourhood search
  double xi = 0, eta = 0, rho = 0;  // final penalties
  double solve_time_us = 0;
};

// Configure time (allocates): sizes the problem, workspace and results for dims. Throws
// std::invalid_argument on negative sizes. Clears the warm start.
void init(const Dims& dims, Problem& problem, Workspace& work, Results& results);
// Configure time: sizes workspace and results for the problem's own dims.
void init(const Problem& problem, Workspace& work, Results& results);

// Real-time safe: true when the problem's sizes match the workspace and its numbers are valid
// (finite, μ ≥ 0, W ≥ 0, lo ≤ hi); solve() returns Status::InvalidInput otherwise.
bool check(const Problem& problem, const Workspace& work) noexcept;

// Real-time safe: no allocation, no lock, no throw. Reads the problem's current numbers (the
// "update" is simply writing them), warm starts per settings, writes results, returns the status.
Status solve(const Problem& problem, const Settings& settings, Workspace& work, Results& results) noexcept;

// Real-time safe: the next solve starts cold.
void reset_warm_start(Workspace& work) noexcept;

// The bundle most callers want.
class Solver {
 public:
  Solver() = default;
  explicit Solver(const Dims& dims, const Settings& s = {}) : settings(s) {
    init(dims, problem, work, results);
  }
  Status solve() noexcept { return qpcc::solve(problem, settings, work, results); }
  void reset_warm_start() noexcept { qpcc::reset_warm_start(work); }

  Problem problem;
  Settings settings;
  Workspace work;
  Results results;
};

}  // namespace ciid::qpcc
