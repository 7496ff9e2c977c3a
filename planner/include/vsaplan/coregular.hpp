// Singularity bifurcations at coregular values (PLANNER.md section 4, item 4).
//
// At an alignment t_j = alpha t_i (third joint k) the arm acts as a 2R arm in
// compliance, which realises C_x iff h = r_i^T C_x r_k = 0 (eq. 4.4): with
// t = rot90(r), r_i.t_i = 0 and r_k.t_k = 0 kill both terms of
// C_x = a t_i t_i^T + b t_k t_k^T, and 3 compliance dof against 2 leave exactly
// one condition. The instants t* where h = 0 on the alignment configuration are
// coregular values. There the solution set also holds the compliance-only line
//   qc_i = s qc_c,  qc_j = (1 - s) qc_c / alpha^2,  qc_k fixed,
// with C_x = qc_c t_i t_i^T + qc_k t_k t_k^T, which crosses the kinematic
// self-motion at a singular configuration (rank J < 5), found by minimising the
// smallest singular value of J (maximising its condition number) along s.
#pragma once
#include <vector>

#include "vsaplan/task.hpp"
#include "vsaplan/twist_alignment.hpp"

namespace vsaplan {

/// The alignment root of one case followed over t on one elbow branch.
struct AlignmentCurve {
  int elbow = 0;
  AlignmentCase cas;
  std::vector<double> t, psi, alpha;  ///< samples over [0, 1]
};

/// Follows every alignment root present at t=0 over the task (n steps).
std::vector<AlignmentCurve> alignment_curves(const Robot& r, const Task& task, int n = 1000);

struct CoregularValue {
  int elbow = 0;
  AlignmentCase cas;
  double t = 0, psi = 0, alpha = 0;
  double residual = 0;       ///< |r_i^T C_x r_k| at t*
  double qc_c = 0, qc_k = 0;  ///< combined and third compliance on the line
  double s_lo = 0, s_hi = 0;  ///< feasible range of s (s_lo > s_hi: none)
  bool line_feasible = false;
  double s_sing = 0;          ///< the singular configuration on the line
  Vec6 q_sing = Vec6::Zero();
  double sigma_min = 0;       ///< smallest singular value of J there
  bool singularity_feasible = false;
  int manifold_lo = -1, manifold_hi = -1;  ///< manifolds below / above psi* on the branch

  /// Configuration on the compliance-only line at parameter s.
  Vec6 q_at(double s) const;
};

/// h(t) = r_i^T C_x r_k on the alignment configuration psi (eq. 4.4).
double coregular_condition(const Robot& r, const Task& task, int elbow, const AlignmentCase& c,
                           double t, double psi);

/// All coregular values over t in [0,1], refined to |h| < 1e-10.
std::vector<CoregularValue> coregular_values(const Robot& r, const Task& task,
                                             const std::vector<AlignmentCurve>& curves,
                                             ManifoldRegistry& reg);

/// Smallest singular value of J(q).
double jacobian_sigma_min(const Robot& r, const Vec6& q);

}  // namespace vsaplan
