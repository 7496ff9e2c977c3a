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
// Algorithm: a dynamic program over samples of the route's paths (evenly in
// actuator space) gives the starting path; NLopt's LD_LBFGS (bound-constrained
// limited-memory BFGS) then polishes it. L-BFGS fits: smooth objective, exact
// gradient, only box constraints, a banded Hessian of N unknowns. When a node ends
// on the edge of its chart (not at a joint limit), charts are re-centred and the
// optimisation continues.
//
// Culling bound (proved in REPORT_FORMAT.md, "lower bound"): for slices
// t_a < t_b, every path of the class is on set S_a at t_a and S_b at t_b, so by
// Cauchy-Schwarz int_{t_a}^{t_b} 0.5 |phi'|^2 >= 0.5 d(S_a, S_b)^2 / (t_b - t_a);
// summed over disjoint slice intervals this bounds G from below. d is the sampled
// distance minus the sampling slack, so the bound stays a bound.
#pragma once
#include <array>
#include <string>
#include <vector>

#include "vsaplan/roadmap.hpp"

namespace vsaplan {

struct ClassPath {
  std::vector<double> t;  ///< nodes in [0, 1)
  std::vector<Vec6> q;    ///< continuous joint angles (unwrapped)
  std::array<int, 3> winding{0, 0, 0};  ///< qp_j(1) = qp_j(0) + 2 pi winding_j
  double cost = 0;
  double clamped = 0;  ///< resample(): largest step back into the limits after the projection (actuator rad)
};

struct ClassResult {
  int route = -1;  ///< index into Roadmap::routes
  int elbow = 0;
  std::vector<int> nodes;
  double lower_bound = 0;
  double cost = INFINITY;
  bool culled = false;
  bool ok = false;
  std::string note;
  int local_optima = 0;
  double time_s = 0;
  std::vector<std::pair<int, double>> convergence;  ///< (nodes, cost) per resolution
  ClassPath path;
};

struct OptimizerOptions {
  std::vector<int> resolutions{50, 100, 200, 400};  ///< uniform nodes per resolution
  int coarse_levels = 2;  ///< every class runs the first this many; near-best ones the rest
  Boundary boundary = Boundary::kPeriodic;
  int starts = 3;                               ///< starting paths per class (local optima count)
  int threads = 0;                              ///< 0: all cores
  int samples = 48;                             ///< samples per path for the starting DP
  double refine_margin = 0.05;  ///< classes this close to the best go on to the finest resolution
};

/// Optimises every cyclic route (periodic) or every route (free/fixed) of both
/// elbows; culls only on the proven lower bound. Results in route order.
std::vector<ClassResult> optimize_classes(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                          const OptimizerOptions& opt = {}, const Progress& progress = {});

/// G of a discrete path (eq. 5.1) with the given boundary condition.
double path_cost(const Robot& r, const ClassPath& p, Boundary boundary = Boundary::kPeriodic);

/// The path resampled at n+1 uniform instants over [0, 1] (piecewise linear in
/// actuator space between nodes, projected onto f(q) = x(t)).
ClassPath resample(const Robot& r, const Task& task, const ClassPath& p, int n, Boundary boundary);

}  // namespace vsaplan
