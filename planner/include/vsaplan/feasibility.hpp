// Feasible self-motion paths (PLANNER.md section 4, item 3): the parts of each open
// manifold where every joint variable is within its limits, with the boundary
// configurations and the variable that saturates at each end.
//
// Sampling is adaptive in actuator space: an interval of psi is split while the
// actuator positions at its ends differ by more than `max_step` (the compliances
// change fast near an alignment), or while its two infeasible ends saturate
// different variables (a thin feasible window could hide between them).
// Boundaries are refined by bisection on the sign of limit_margin().
#pragma once
#include <vector>

#include "vsaplan/twist_alignment.hpp"

namespace vsaplan {

struct Saturation {
  int var = -1;        ///< 0..5 index into q; -1: none (open end at an alignment)
  bool upper = false;  ///< at the upper limit
};

struct FeasiblePath {
  int elbow = 0;
  int manifold = -1;
  double psi_lo = 0, psi_hi = 0;  ///< psi_hi > psi_lo (may exceed pi)
  Vec6 q_lo = Vec6::Zero(), q_hi = Vec6::Zero(), q_mid = Vec6::Zero();  ///< boundary and middle configurations
  Saturation sat_lo, sat_hi;
  std::vector<Vec6> samples;      ///< interior samples, evenly spread in actuator space
};

struct FeasibilityOptions {
  double max_step = 0.02;  ///< rad in actuator space between neighbouring samples
  int initial = 64;        ///< initial intervals per manifold
  int max_depth = 14;      ///< subdivision depth limit
  int keep_samples = 0;    ///< keep up to this many interior samples per path (0: none)
};

/// Feasible self-motion paths of one manifold arc at task value x.
std::vector<FeasiblePath> feasible_paths(const Robot& r, const Vec5& x, const ManifoldArc& arc,
                                         const FeasibilityOptions& opt = {});

/// Feasible self-motion paths of both elbow branches at x, in (elbow, psi) order.
std::vector<FeasiblePath> feasible_paths(const Robot& r, const Vec5& x, ManifoldRegistry& reg,
                                         const FeasibilityOptions& opt = {});

/// The feasible path (index into `paths`) that a feasible configuration q lies
/// on: the nearest in psi among the paths of q's manifold (found from `arcs`), or
/// -1 when q is infeasible. The psi tolerance (1e-4) only absorbs the precision of
/// computed path ends, which matters for paths a micro-radian wide.
int locate_on_paths(const Robot& r, const std::vector<ManifoldArc>& arcs, const std::vector<FeasiblePath>& paths,
                    const Vec6& q);

/// psi distance from p to the interval [lo, hi] modulo 2 pi (0 inside).
double psi_gap(double p, double lo, double hi);

}  // namespace vsaplan
