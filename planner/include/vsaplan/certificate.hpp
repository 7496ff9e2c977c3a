// The independent dynamic-programming certificate of PLANNER.md section 5
// ("checked by a second, independent method inside the product").
//
// A dense DP over the whole feasible solution space, sharing no code with the
// roadmap or the optimiser: it uses only the robot model (model.hpp), the task
// (task.hpp) and the self-motion parameterisation (self_motion.hpp). It finds its
// own twist alignments (roots of t_i x t_j along psi), its own coregular instants
// (sign changes of r_i^T C_x r_k on the alignment, refined to ~1e-13 in t) and its
// own feasible intervals (scan of limit_margin).
//
// Discretisation (per elbow branch, the branches are independent problems):
//  - Time slices: t = 0, every coregular instant of the branch, and a uniform fill
//    of every gap between them with steps <= 1/nt. t = 1 is slice 0 again.
//  - States: at each slice, every feasible self-motion interval ("strip") is a
//    polyline in actuator space phi = actuator(q) through samples spaced evenly in
//    actuator arclength (spacing <= dphi, Euclidean norm, joint angles modulo
//    2 pi). psi is only the parameter: near a twist alignment the strip is scanned
//    in u = logit((psi - psi_a) / (psi_b - psi_a)), so slivers of width 1e-10 next
//    to an alignment are found. At a coregular instant the feasible part of the
//    compliance-only line (qc_i = s qc_c, qc_j = (1-s) qc_c / alpha^2, qc_k and qp
//    fixed) is added as extra strips (split at its singular point).
//  - Value: semi-Lagrangian DP. A state at slice k may move to ANY point of a
//    connected strip polyline at slice k+1 (not only to samples), with the value
//    linearly interpolated between samples and the step cost 0.5 |dphi|^2 / dt
//    minimised in closed form on each polyline segment. This removes the sample
//    quantisation that makes a sample-to-sample DP grow as dt shrinks (the jitter
//    trap); with dphi = c dt the interpolation error is O(c^2 dt) and vanishes.
//  - Edge rule (no spurious shortcuts): a state may move from strip S at slice k to
//    strip S' at slice k+1 only if the two strips are CONNECTED in the feasible
//    region of the (t, u) plane of their open manifold, decided on parameter
//    intervals, never by actuator-space closeness:
//      (a) S and S' are strips of the same open manifold (same elbow, same bounding
//          pair of alignment cases; the alignment itself is infeasible off a
//          coregular instant, so each strip lies inside one manifold) and their
//          feasible u-intervals are connected over the step: a step is trusted when
//          both instants have the same number of intervals and no boundary moves by
//          more than half the narrowest interval or gap, and then connected means
//          overlapping; otherwise the step is halved (up to 5 times, intervals only,
//          no samples) and the halves composed. So a narrow band moving faster than
//          its width is followed, a narrow infeasible gap moving faster than its
//          width is not jumped, and splits / merges are placed to dt / 32; or
//      (b) one is a half of a compliance-only line (split at the singular point) at
//          a coregular slice and the other a strip at the neighbouring slice that the
//          half-line really continues into: on each side of t* exactly one of the
//          two manifolds meeting at the alignment carries each half-line (found from
//          the sign of s - s_sing next to psi* at t* +- 1e-7); its intervals at
//          t* +- dt/1024 that pass within 0.03 rad of the middle half of the line
//          half are followed as in (a) through t* +- dt 2^-m to the neighbouring
//          slice. The strip that merely ends near the line's end across an
//          infeasible corner (singular point outside the limits) is therefore not
//          joined, nor are the two sides of an alignment near (not at) t*.
//    Changing manifold is thus possible only at coregular slices through the line,
//    as the spec requires. Within connected strips, a state's reachable segments
//    are the contiguous sample window around its nearest sample where
//    |dphi|_inf <= B = max(vmax * dt, 3 dphi) (plus the bordering segments); B only
//    bounds the speed, it never creates a connection. Failure modes, both of
//    resolution order and vanishing as dt -> 0: features narrower than 1/32 of
//    their motion per step, and a split / merge (joint-limit bifurcation) placed
//    up to dt/32 early or late.
//  - Cyclic optimum: the shortest path from each start sample at t = 0 back to the
//    same sample at t = 1, over all starts. Starts are tried in order of a lower
//    bound (max of the free-end backward value and the free-start forward value),
//    with a tube prune (forward + backward value above the best cyclic cost found);
//    the search stops when the bound of the next start exceeds the best cost. The
//    forward value comes from the forward form of the interpolating scheme, so the
//    prune is exact only up to interpolation error; `exhaustive` turns it off (every
//    start, full DP) and the tests check that both agree.
//  - Free joint angles may wind: a cyclic path may return with qp_j + 2 pi w_j (the
//    same configuration); w is reported. A joint with an angle limit never wraps.
//  - A manifold is identified by (elbow, case below, case above) of its bounding
//    alignments (case = twist pair and sign of alpha); an arm with two arcs of the
//    same label at one instant, or with no alignment at all (a closed circle, not
//    joined across psi = +-pi), is outside what this labelling distinguishes.
//
// Resolution: certificate_resolutions() uses dphi = c dt with c = 2 rad (dphi = 2/nt)
// at nt = 100, 200, 400. Measured on the reference cranks (both elbows agree to
// 0.02 %): gamma 2: 7.9042, 7.9076, 7.9079; gamma 10: 32.228, 32.232, 32.234.
//
// The returned path visits the slice times; its configurations are exact
// solutions of f(q) = x(t) (the polyline point's strip parameter is mapped back
// onto the self-motion), strictly inside the limits. `cost` is recomputed from
// those configurations as sum 0.5 |dphi|^2 / dt; `value` is the DP value (the two
// differ by the polyline chord error, O(dphi^2)). Both are time-discretised costs:
// for a fixed continuous path the discrete sum is below its integral (Jensen), so
// the value approaches the continuous optimum from below as dt -> 0.
//
// Thread safety: certify() is reentrant; it runs the two elbow branches on up to
// `threads` std::threads. No global state.
#pragma once
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "vsaplan/model.hpp"
#include "vsaplan/task.hpp"

namespace vsaplan {

/// Resolution and search settings of one certificate run.
struct CertificateOptions {
  int nt = 200;                        ///< uniform time steps: every step <= 1/nt
  double dphi = 0.01;                  ///< actuator-space sample spacing (rad)
  double vmax = 40.0;                  ///< speed bound of a step: |dphi|_inf <= max(vmax dt, 3 dphi);
                                       ///< raised 4x, then 16x, for a branch without a path under it
  Boundary boundary = Boundary::kPeriodic;
  Vec6 q_start = Vec6::Zero();         ///< fixed: start configuration (nearest t=0 sample is used)
  Vec6 q_end = Vec6::Zero();           ///< fixed: end configuration (nearest t=1 sample is used)
  int elbow = -1;                      ///< -1 both branches, else kElbowUp / kElbowDown only
  int threads = 2;                     ///< worker threads (one per elbow branch at most)
  bool exhaustive = false;             ///< periodic: try every start without pruning (slow; tests)
};

/// A coregular instant found by the certificate's own root finding.
struct CertificateCoregular {
  int elbow = 0;
  int i = 0, j = 0, k = 0;  ///< aligned twists t_j = alpha t_i (0-based), third joint k
  double alpha = 0;
  double t = 0;             ///< instant, |r_i^T C_x r_k| ~ 0 there
  double psi = 0;           ///< alignment orientation at t
  bool line_feasible = false;
  double s_lo = 0, s_hi = 0, s_sing = 0;  ///< feasible line range and singular point
  /// Half-line (+1: s > s_sing, -1: s < s_sing, 0: undetermined) continued by the
  /// manifold below psi* (the arc ending at the alignment) just after / before t*;
  /// the manifold above psi* continues the other half.
  int below_after = 0, below_before = 0;
};

/// Best path of one elbow branch.
struct CertificatePath {
  int elbow = 0;
  bool found = false;               ///< false: no feasible path for the boundary condition
  double cost = 0;                  ///< recomputed from q: sum 0.5 |dphi|^2 / dt
  double value = 0;                 ///< DP value
  std::vector<double> t;            ///< slice times, t.front() = 0, t.back() = 1
  std::vector<Vec6> q;              ///< configuration at each t (periodic: back() == front())
  std::array<int, 3> winding{{0, 0, 0}};  ///< whole turns of qp1..3 over the path
  /// Per slice, where the path is: "up: t1||t3,a>0 .. t2||t3,a<0" (the open manifold
  /// between those alignment cases, psi increasing) or "up: line t1||t3,a<0 at t 0.53"
  /// (the compliance-only line of that coregular instant).
  std::vector<std::string> manifold;
  int starts_tried = 0;             ///< periodic: start samples whose cyclic DP was run
  long nodes = 0, edges = 0;        ///< samples; segment evaluations per DP pass
  int slices = 0;
  double vmax = 0;                  ///< speed bound used (opt.vmax, or 4x / 16x after a failed attempt)
  double time_s = 0;
};

/// Result of one certificate run: the best over the branches searched, and each branch.
struct CertificateResult {
  bool found = false;
  double cost = 0;                  ///< best branch's cost (= per_elbow[elbow].cost)
  double value = 0;                 ///< best branch's DP value
  int elbow = -1;                   ///< best branch (kElbowUp / kElbowDown), -1 if none
  std::vector<double> t;            ///< best branch's path
  std::vector<Vec6> q;
  std::array<int, 3> winding{{0, 0, 0}};
  double time_s = 0;                ///< wall time of this run
  long nodes = 0, edges = 0;        ///< totals over branches
  int nt = 0;
  double dphi = 0;
  std::vector<CertificatePath> per_elbow;          ///< indexed by elbow; found=false if not searched
  std::vector<CertificateCoregular> coregular;     ///< both branches, sorted by elbow then t
};

using CertificateProgress = std::function<void(const std::string&)>;

/// Coregular instants of one elbow branch by the certificate's own search: a scan
/// of t on `nt_scan` points of r_i^T C_x r_k on each tracked alignment (t_j =
/// alpha t_i, third k), refined by bisection to ~1e-13 in t; with their
/// compliance-only line. Linear in nt_scan; a pair of sign changes closer than
/// 1/nt_scan on the same alignment curve is missed.
std::vector<CertificateCoregular> certificate_coregular(const Robot& r, const Task& task, int elbow,
                                                        int nt_scan = 2000);

/// Runs the certificate at one resolution (its own coregular search included).
/// Requires nt >= 4, finite dphi > 0 and vmax > 0 (else throws std::invalid_argument before any work). Never throws for a
/// task without a solution: found = false then (per branch in per_elbow). Memory
/// ~100 bytes per sample; time grows like nt * (strip length / dphi) * (B / dphi)
/// per DP pass (about 4 s per branch at nt = 400, dphi = 0.005 on the crank).
/// Periodic search: a few DP passes (bounded starts). Free: the best path over all
/// starts and ends. Fixed: from the t=0 sample nearest q_start to the t=1 sample
/// nearest q_end. `progress` (may be empty) gets one line per phase; it is called
/// from worker threads, serialised by a mutex.
CertificateResult certify(const Robot& r, const Task& task, const CertificateOptions& opt,
                          const CertificateProgress& progress = {});

/// The three standard resolutions, coarse to fine: nt = base_nt * {1, 2, 4} with
/// dphi = c / nt (dphi proportional to dt; default c = 2 rad, i.e. dphi = 0.01 at
/// nt = 200). Other fields of `base` (boundary, vmax, elbow, threads) are kept.
std::vector<CertificateOptions> certificate_resolutions(const CertificateOptions& base = {},
                                                        int base_nt = 100, double c = 2.0);

/// Runs certify() at each of `resolutions` (see certificate_resolutions()).
std::vector<CertificateResult> certify_resolutions(const Robot& r, const Task& task,
                                                   const std::vector<CertificateOptions>& resolutions,
                                                   const CertificateProgress& progress = {});

/// Cost sum 0.5 |dphi|^2 / dt of a path given at times t (joint angles modulo 2 pi),
/// the quantity CertificatePath::cost reports. Requires t.size() == q.size().
double certificate_path_cost(const Robot& r, const std::vector<double>& t, const std::vector<Vec6>& q);

}  // namespace vsaplan
