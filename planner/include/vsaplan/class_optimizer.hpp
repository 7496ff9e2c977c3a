// Optimisation of every homotopy class (PLANNER.md section 5).
//
// A class is a route of the roadmap. Its joint path is discretised on a time grid
// t_0 = 0 < ... < t_{N-1} < 1 that holds every coregular instant where the route
// crosses a compliance-only line (a path changes manifold only there). The cost
//   G = sum_k 0.5 |phi(q_{k+1}) - phi(q_k)|^2 / (t_{k+1} - t_k)      (eq. 5.1)
// (periodic: q_N = q_0 + 2 pi w, w the joint winding numbers) is the exact
// integral of the piecewise-linear actuator path.
//
// One degree of freedom per node. Node k lives on the route's feasible self-motion
// path at t_k, parameterised by a chart that stays regular through coregular
// crossings: s = n^T W_ref (q - q_ref), with n the unit self-motion tangent of the
// total joint space at q_ref (null space of J in the actuator metric W), and q(s)
// the solution of [f(q) = x(t_k); n^T W_ref (q - q_ref) = s] by Newton on the 6x6
// system [J; n^T W_ref]. Its exact sensitivity dq/ds = [J; n^T W_ref]^-1 e_6 gives
// the exact gradient of G. The box [lo_k, hi_k] of each chart is the part of the
// node's own feasible self-motion path the chart reaches, so the class is kept.
//
// The time grid also holds the middle of every route edge shorter than two steps
// (which way the class passes a small hole is decided there).
//
// Algorithm: a dynamic program over samples of the route's paths (evenly in
// actuator space), one cyclic program per start sample, gives the starting
// paths: the local minima of its cost over the start samples, one per corridor
// (at most `starts`); NLopt's LD_LBFGS (bound-constrained
// limited-memory BFGS) then polishes it. L-BFGS fits: smooth objective, exact
// gradient, only box constraints, a banded Hessian of N unknowns. When a node ends
// on the edge of its chart (not at a joint limit), charts are re-centred and the
// optimisation continues. The resolutions after the first start from the coarser
// optima, read at each node's instant and extrapolated to the new N (the nodes
// converge at second order), so L-BFGS is left a few dozen evaluations, not hundreds.
//
// Search over the classes (the branch and bound of PLANNER.md section 5): every
// class gets a proven lower bound (class_bound.hpp) at the coarsest level; then,
// most promising first, a class whose bound exceeds the best *true* cost found (the
// cost of a feasible path on a fine grid, true_cost(), an upper bound of the
// optimum) is culled; otherwise its bound is refined while the next level may cull
// it (`refine_within`), and a class that survives is optimised. The search runs in
// rounds: each refines and culls every undecided class against the best true cost
// known when it starts, then optimises the `wave` most promising survivors side by
// side, so its decisions depend on neither the thread count nor the threads' timing.
// The first round optimises without refinement: nothing is known yet.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "vsaplan/class_sets.hpp"

namespace vsaplan {

struct ClassPath {
  std::vector<double> t;  ///< nodes in [0, 1)
  std::vector<Vec6> q;    ///< continuous joint angles (unwrapped)
  std::array<int, 3> winding{0, 0, 0};  ///< qp_j(1) = qp_j(0) + 2 pi winding_j
  double cost = 0;
  double clamped = 0;  ///< resample(): largest step back into the limits after the projection (actuator rad)
  double residual = 0;  ///< resample(): largest |f(q) - x(t)| of the rows
  double max_step = 0;  ///< resample(): largest actuator step between neighbouring rows
};

struct ClassResult {
  int route = -1;  ///< index into Roadmap::routes
  int elbow = 0;
  std::vector<int> nodes;
  double lower_bound = 0;        ///< the proven bound at the finest level computed
  int bound_level = -1;          ///< that level (index into bound_levels())
  std::vector<double> bounds;    ///< the bound at each level computed, coarse to fine
  double cost = INFINITY;        ///< locally optimal discretised cost (eq. 5.1) at the finest resolution
  double true_cost = INFINITY;   ///< that path's cost on a fine grid: an upper bound of the class optimum
  bool culled = false;
  bool optimised = false;
  bool ok = false;
  std::string note;
  int local_optima = 0;          ///< distinct local optima reached at the first resolution
  std::vector<ClassPath> optima; ///< those optima (first resolution), cheapest first
  double time_s = 0;
  std::vector<std::pair<int, double>> convergence;  ///< (nodes, cost) per resolution
  ClassPath path;
};

struct OptimizerOptions {
  std::vector<int> resolutions{50, 100, 200, 400};  ///< uniform nodes per resolution
  Boundary boundary = Boundary::kPeriodic;
  int starts = 4;            ///< at most this many starting paths per optimised class (distinct corridors)
  double start_ratio = 1.5;  ///< ... each within this factor of the cheapest starting path
  int threads = 0;           ///< 0: all cores (the result does not depend on it)
  int wave = 2;              ///< classes optimised side by side per round of the search
  int samples = 48;          ///< samples per path for the starting DP
  bool cull = true;          ///< false: optimise every class (to study local optima; slow)
  int bound_levels = 3;      ///< bound levels used (at most bound_levels().size())
  /// A bound at level l is refined only when above refine_within[l] times the best
  /// true cost (a level gains about 15 % and then 7 % of the class cost; level 1
  /// costs a tenth of an optimisation, level 2 about as much as one).
  std::vector<double> refine_within{0.5, 0.9};
};

/// What the search did, for the report and the bench.
struct SearchStats {
  int optimised = 0, culled = 0;
  double bound_s = 0;     ///< time in lower bounds (summed over workers)
  double optimise_s = 0;  ///< time in local optimisation (summed over workers)
  double total_s = 0;     ///< wall time of the search
};

/// The optimum among optimised classes (index, -1 when none): the cheapest, where
/// costs within 1e-8 of it count as equal (mirror classes tie to rounding) and the
/// first of them in `classes`' order is named.
int optimum_of(const std::vector<ClassResult>& classes);

/// Searches every cyclic route (periodic) or every route (free/fixed) of both
/// elbows: each class is either culled on its proven lower bound or optimised.
/// Results in route order.
std::vector<ClassResult> optimize_classes(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                          const OptimizerOptions& opt = {}, const Progress& progress = {},
                                          SearchStats* stats = nullptr);

/// G of a discrete path (eq. 5.1) with the given boundary condition.
double path_cost(const Robot& r, const ClassPath& p, Boundary boundary = Boundary::kPeriodic);

/// The path resampled at n+1 uniform instants over [0, 1] (piecewise linear in
/// actuator space between nodes, projected onto f(q) = x(t); it ends at the start
/// turned by the winding whatever the boundary condition: tables play cyclically).
ClassPath resample(const Robot& r, const Task& task, const ClassPath& p, int n);

/// The cost of the path resample() makes of p, on a fine grid with its grid error
/// added: an upper bound of the class optimum; +inf when that path leaves the task
/// or the limits or jumps (then it is no feasible path).
double true_cost(const Robot& r, const Task& task, const ClassPath& p);

}  // namespace vsaplan
