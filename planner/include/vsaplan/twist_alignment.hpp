// Twist alignments and the open self-motion manifolds between them
// (PLANNER.md section 4, item 2).
//
// det A(qp) = prod_{i<j} (t_i x t_j) up to sign, so A is singular exactly where two
// twists are parallel, t_j = alpha t_i, i.e. where g_ij(psi) = t_i x t_j changes
// sign along the self-motion. We find every root of every g_ij by a sign scan over
// psi refined by bisection; nothing about the crank's cases is assumed. An
// alignment *case* is (i, j, sign alpha). The roots cut each closed elbow-branch
// circle into open manifolds; a manifold is identified by its elbow branch and the
// cases at its two ends, and ManifoldRegistry turns that key into a number that
// stays the same over the whole task.
#pragma once
#include <map>
#include <string>
#include <tuple>
#include <vector>

#include "vsaplan/self_motion.hpp"

namespace vsaplan {

/// Alignment case index 0..5: pair (0,1),(0,2),(1,2) times sign (+, -).
struct AlignmentCase {
  int i = 0, j = 1;  ///< joints, i < j (0-based)
  int sign = 1;      ///< sign of alpha in t_j = alpha t_i
  int k() const { return 3 - i - j; }
  int index() const { return 2 * (i + j - 1) + (sign > 0 ? 0 : 1); }
  static AlignmentCase from_index(int idx);
  std::string name() const;  ///< e.g. "t2||t3,a>0" (1-based joints as in the spec)
};

struct AlignmentRoot {
  AlignmentCase cas;
  double psi = 0;    ///< in [-pi, pi)
  double alpha = 0;  ///< t_j = alpha t_i at the root
};

/// g_ij(psi) = t_i x t_j on the self-motion of x (NaN out of reach).
double alignment_function(const Robot& r, const Vec5& x, int elbow, int i, int j, double psi);

/// All alignment roots on one elbow branch at task value x, sorted by psi.
std::vector<AlignmentRoot> alignment_roots(const Robot& r, const Vec5& x, int elbow, int nscan = 720);

/// Refines the root of g_ij in [a, b] (a sign change) to |b-a| < 1e-14.
double refine_alignment(const Robot& r, const Vec5& x, int elbow, int i, int j, double a, double b);

/// Follows a root of case `c` near psi_guess at x (searching +-window, widening);
/// false when no root of that case lies near.
bool track_alignment(const Robot& r, const Vec5& x, int elbow, const AlignmentCase& c,
                     double psi_guess, double* psi_out, double window = 0.05);

/// An open self-motion manifold at one instant: psi in (psi_lo, psi_hi), psi_hi > psi_lo
/// (psi_hi may exceed pi: the arc wraps), between alignment roots lo and hi.
struct ManifoldArc {
  int elbow = 0;
  int id = -1;
  int case_lo = -1, case_hi = -1;  ///< -1: the branch has no alignment (closed circle)
  double psi_lo = -M_PI, psi_hi = M_PI;
};

/// Stable identification numbers for open manifolds, keyed by (elbow, case_lo, case_hi).
class ManifoldRegistry {
 public:
  /// The id of a key, registering a fresh one if new.
  int id(int elbow, int case_lo, int case_hi);
  int size() const { return static_cast<int>(keys_.size()); }
  std::tuple<int, int, int> key(int id) const { return keys_.at(id); }
  std::string name(int id) const;

 private:
  std::map<std::tuple<int, int, int>, int> ids_;
  std::vector<std::tuple<int, int, int>> keys_;
};

/// The open manifolds of one elbow branch at x, in psi order.
std::vector<ManifoldArc> manifold_arcs(const Robot& r, const Vec5& x, int elbow, ManifoldRegistry& reg);

}  // namespace vsaplan
