// Implements class_optimizer.hpp (PLANNER.md section 5).
#include "vsaplan/class_optimizer.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <numeric>
#include <sstream>
#include <thread>

#include "vsaplan/class_bound.hpp"
#include "vsaplan/demand.hpp"
#include "vsaplan/elapsed.hpp"
#include "vsaplan/instantaneous.hpp"
#include "vsaplan/parallel.hpp"

namespace vsaplan {

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;


Vec6 phi_of(const Robot& r, const Vec6& q) { return actuator(r, q); }

// Actuator difference b - a with the joint winding offset for the wrap pair.
Vec6 dphi(const Robot& r, const Vec6& a, const Vec6& b, const std::array<int, 3>& w) {
  Vec6 d = phi_of(r, b) - phi_of(r, a);
  for (int j = 0; j < 3; ++j) d[j] += 2 * M_PI * w[j];
  return d;
}

// ---- Charts (see the header).
struct Chart {
  double t = 0;
  Vec6 qref = Vec6::Zero(), n = Vec6::Zero(), wn = Vec6::Zero();
  double lo = 0, hi = 0;
  bool lo_is_chart = false, hi_is_chart = false;  ///< bound from the chart, not a limit
};

Vec6 w_null(const Robot& r, const Vec6& q) {
  const Vec6 wih = actuator_gain(r, q).cwiseInverse();
  const Mat56 Jw = jacobian(r, q) * wih.asDiagonal();
  Eigen::JacobiSVD<Mat56> svd(Jw, Eigen::ComputeFullV);
  return wih.asDiagonal() * svd.matrixV().col(5);  // unit in the actuator metric
}

// Solves the chart equations at s from guess q; returns false if Newton fails.
bool chart_solve(const Robot& r, const Task& task, const Chart& c, double s, Vec6& q, Vec6* dqds) {
  const Vec5 x = task.x(c.t);
  for (int it = 0; it < 30; ++it) {
    Vec5 fq;
    Mat56 J;
    forward_and_jacobian(r, q, &fq, &J);
    Eigen::Matrix<double, 6, 1> F;
    F.head<5>() = fq - x;
    F[5] = c.wn.dot(q - c.qref) - s;
    Mat6 A;
    A.topRows<5>() = J;
    A.row(5) = c.wn.transpose();
    Eigen::PartialPivLU<Mat6> lu(A);
    if (F.norm() < 1e-13) {
      if (dqds) {
        Eigen::Matrix<double, 6, 1> e6 = Eigen::Matrix<double, 6, 1>::Zero();
        e6[5] = 1;
        *dqds = lu.solve(e6);
        // A chart whose sensitivity blows up is near its end of validity.
        if (!dqds->allFinite() || (actuator_gain(r, q).cwiseProduct(*dqds)).norm() > 50) return false;
      }
      return true;
    }
    const Vec6 dq = lu.solve(-F);
    if (!dq.allFinite()) return false;
    Vec6 qn = q + dq;
    for (int i = 3; i < 6; ++i)
      if (!(qn[i] > 0)) qn[i] = 0.5 * q[i];  // stay in the domain of the VSA profile
    q = qn;
  }
  return false;
}

// Builds the chart at q (tangent sign kept close to `prev_n` when given) and its box,
// walked out at most `reach` each way (a box cut there counts as a chart edge, so an
// optimum that reaches it re-centres the chart instead of stopping).
Chart make_chart(const Robot& r, const Task& task, double t, const Vec6& q, const Vec6* prev_n, double reach) {
  Chart c;
  c.t = t;
  c.qref = q;
  c.n = w_null(r, q);
  if (prev_n && c.n.dot(*prev_n) < 0) c.n = -c.n;
  const Vec6 g = actuator_gain(r, q);
  c.wn = g.cwiseAbs2().cwiseProduct(c.n);
  for (int side = 0; side < 2; ++side) {
    const double dir = side ? 1.0 : -1.0;
    double s = 0, step = 0.01, good = 0;
    Vec6 qq = q;
    bool chart_end = true;
    while (std::abs(s) < reach) {
      Vec6 trial = qq;
      const double sn = s + dir * step;
      Vec6 d;
      if (!chart_solve(r, task, c, sn, trial, &d)) {
        if (step < 1e-6) break;
        step *= 0.5;
        continue;
      }
      if (!(limit_margin(r, trial) > 0)) {
        if (step < 1e-9) {
          chart_end = false;
          break;
        }
        step *= 0.5;
        continue;
      }
      s = sn;
      good = s;
      qq = trial;
      step = std::min({0.05, step * 2, reach - std::abs(s) + 1e-12});
    }
    (side ? c.hi : c.lo) = good;
    (side ? c.hi_is_chart : c.lo_is_chart) = chart_end;
  }
  return c;
}

// ---- The discrete problem for NLopt.
struct Problem {
  const Robot* r;
  const Task* task;
  std::vector<Chart> charts;
  std::vector<Vec6> q;  // warm starts / current solution
  std::vector<double> t;
  std::array<int, 3> w{0, 0, 0};
  Boundary boundary = Boundary::kPeriodic;
  Vec6 fix0, fix1;  // fixed boundary configurations
  bool failed = false;
  long evals = 0;
};

double objective(unsigned n, const double* s, double* grad, void* data) {
  Problem& P = *static_cast<Problem*>(data);
  ++P.evals;
  const Robot& r = *P.r;
  std::vector<Vec6> q(n), dq(n), ph(n), g(n);
  for (unsigned k = 0; k < n; ++k) {
    q[k] = P.q[k];
    if (!chart_solve(r, *P.task, P.charts[k], s[k], q[k], &dq[k])) {
      // Outside where the chart is valid: a wall the optimiser backs off from.
      P.failed = true;
      if (grad)
        for (unsigned i = 0; i < n; ++i) grad[i] = 0;
      return 1e30;
    }
    ph[k] = phi_of(r, q[k]);
    g[k] = actuator_gain(r, q[k]).cwiseProduct(dq[k]);  // dphi_k/ds_k
  }
  for (unsigned k = 0; k < n; ++k) P.q[k] = q[k];
  double G = 0;
  std::vector<double> gr(n, 0.0);
  auto seg = [&](int a, int b, double dt, const std::array<int, 3>& w, bool a_free, bool b_free) {
    Vec6 d = ph[b] - ph[a];
    for (int j = 0; j < 3; ++j) d[j] += 2 * M_PI * w[j];
    G += 0.5 * d.squaredNorm() / dt;
    if (a_free) gr[a] -= g[a].dot(d) / dt;
    if (b_free) gr[b] += g[b].dot(d) / dt;
  };
  const std::array<int, 3> zero{0, 0, 0};
  for (unsigned k = 0; k + 1 < n; ++k) seg(k, k + 1, P.t[k + 1] - P.t[k], zero, true, true);
  if (P.boundary == Boundary::kPeriodic) {
    seg(n - 1, 0, 1.0 - P.t[n - 1], P.w, true, true);
  } else if (P.boundary == Boundary::kFixed) {
    // Ends pinned at fix0 (t=0 is node 0) and fix1 (t=1): node 0 is held by its box.
    Vec6 d = phi_of(r, P.fix1) - ph[n - 1];
    G += 0.5 * d.squaredNorm() / (1.0 - P.t[n - 1]);
    gr[n - 1] -= g[n - 1].dot(d) / (1.0 - P.t[n - 1]);
  }
  if (grad)
    for (unsigned k = 0; k < n; ++k) grad[k] = gr[k];
  return G;
}

// ---- Starting paths.

// The cyclic (periodic, fixed) or free-start sample sequences through the node
// sets, by dynamic programming on sample-to-sample costs 0.5 |dphi|^2 / dt. Periodic:
// one program per start sample (each returns to its start). Returns the sequences
// that are local minima of the cost over the start samples (ordered along the start
// path: each is the best path of its own corridor), cheapest first, at most `keep`,
// within `ratio` of the cheapest; angles made continuous.
std::vector<std::vector<Vec6>> dp_starts(const Robot& r, const std::vector<NodeSet>& sets, Boundary boundary,
                                         int keep, double ratio) {
  const size_t N = sets.size();
  std::vector<std::vector<Vec6>> ph(N);
  for (size_t k = 0; k < N; ++k)
    for (const auto& q : sets[k].samples) ph[k].push_back(actuator(r, q));
  auto edge_phi = [](const Vec6& a, const Vec6& b, double dt) {
    Vec6 d = b - a;
    for (int j = 0; j < 3; ++j) d[j] = wrap_pi(d[j]);
    return 0.5 * d.squaredNorm() / dt;
  };
  // Transition costs once: cost_k[j * |A| + i] from sample i of node k-1 to j of node k.
  std::vector<std::vector<double>> tc(N);
  for (size_t k = 1; k < N; ++k) {
    const double dt = sets[k].t - sets[k - 1].t;
    tc[k].resize(ph[k].size() * ph[k - 1].size());
    for (size_t j = 0; j < ph[k].size(); ++j)
      for (size_t i = 0; i < ph[k - 1].size(); ++i) tc[k][j * ph[k - 1].size() + i] = edge_phi(ph[k - 1][i], ph[k][j], dt);
  }
  const auto& S0 = sets[0].samples;
  std::vector<int> starts;
  if (boundary == Boundary::kFree) starts.push_back(-1);  // free start
  else
    for (size_t k = 0; k < S0.size(); ++k) starts.push_back(static_cast<int>(k));
  std::vector<double> total_of(starts.size(), INFINITY);
  std::vector<std::vector<int>> choice_of(starts.size());
  for (size_t si = 0; si < starts.size(); ++si) {
    const int st = starts[si];
    std::vector<std::vector<double>> cost(N);
    std::vector<std::vector<int>> from(N);
    cost[0].assign(S0.size(), st < 0 ? 0.0 : INFINITY);
    if (st >= 0) cost[0][st] = 0;
    for (size_t k = 1; k < N; ++k) {
      const size_t na = ph[k - 1].size();
      cost[k].assign(ph[k].size(), INFINITY);
      from[k].assign(ph[k].size(), -1);
      for (size_t j = 0; j < ph[k].size(); ++j)
        for (size_t i = 0; i < na; ++i) {
          if (!std::isfinite(cost[k - 1][i])) continue;
          const double c = cost[k - 1][i] + tc[k][j * na + i];
          if (c < cost[k][j]) {
            cost[k][j] = c;
            from[k][j] = static_cast<int>(i);
          }
        }
    }
    double total = INFINITY;
    int end = -1;
    for (size_t j = 0; j < ph[N - 1].size(); ++j) {
      double c = cost[N - 1][j];
      if (boundary != Boundary::kFree) c += edge_phi(ph[N - 1][j], ph[0][st], 1.0 - sets[N - 1].t);
      if (c < total) {
        total = c;
        end = static_cast<int>(j);
      }
    }
    if (end < 0) continue;
    std::vector<int> choice(N);
    choice[N - 1] = end;
    for (size_t k = N - 1; k > 0; --k) choice[k - 1] = from[k][choice[k]];
    total_of[si] = total;
    choice_of[si] = choice;
  }
  std::vector<size_t> minima;
  double best = INFINITY;
  for (size_t si = 0; si < starts.size(); ++si) best = std::min(best, total_of[si]);
  for (size_t si = 0; si < starts.size(); ++si) {
    if (!std::isfinite(total_of[si]) || total_of[si] > ratio * best) continue;
    const bool lower_than_left = si == 0 || total_of[si] < total_of[si - 1];
    const bool not_above_right = si + 1 == starts.size() || total_of[si] <= total_of[si + 1];
    if (lower_than_left && not_above_right) minima.push_back(si);
  }
  std::sort(minima.begin(), minima.end(), [&](size_t a, size_t b) { return total_of[a] < total_of[b]; });
  if (static_cast<int>(minima.size()) > keep) minima.resize(keep);
  std::vector<std::vector<Vec6>> out;
  for (size_t si : minima) {
    std::vector<Vec6> q(N);
    for (size_t k = 0; k < N; ++k) q[k] = sets[k].samples[choice_of[si][k]];
    for (size_t k = 1; k < N; ++k)
      for (int j = 0; j < 3; ++j) q[k][j] = q[k - 1][j] + wrap_pi(q[k][j] - q[k - 1][j]);
    out.push_back(std::move(q));
  }
  return out;
}

// Largest actuator distance between two paths on the same node grid.
double path_distance(const Robot& r, const ClassPath& a, const ClassPath& b) {
  double d = 0;
  for (size_t k = 0; k < std::min(a.q.size(), b.q.size()); ++k) d = std::max(d, actuator_distance(r, a.q[k], b.q[k]));
  return a.q.size() == b.q.size() ? d : INFINITY;
}

// ---- One class: local optimisation.

struct ClassWork {
  const RouteGeometry* g;
  const OptimizerOptions* opt;
};

// The node grid of resolution N: uniform instants plus the crossing instants and
// the middles of edges shorter than 2 / N (uniform ones closer than 0.3 / N to
// one of those are dropped).
std::vector<double> node_grid(int N, const std::vector<double>& tc, const std::vector<double>& mids) {
  std::vector<double> must = tc;
  must.insert(must.end(), mids.begin(), mids.end());
  std::vector<double> tt;
  for (int k = 0; k < N; ++k) tt.push_back(static_cast<double>(k) / N);
  tt.erase(std::remove_if(tt.begin(), tt.end(),
                          [&](double t) {
                            for (double c : must)
                              if (t > 0 && std::abs(t - c) < 0.3 / N) return true;
                            return false;
                          }),
           tt.end());
  for (double m : must)
    if (m > 0) tt.push_back(m);
  std::sort(tt.begin(), tt.end());
  tt.erase(std::unique(tt.begin(), tt.end()), tt.end());
  return tt;
}

// Polishes a start path on grid tt with the charts and L-BFGS; returns the path.
ClassPath polish(const Robot& r, const Task& task, const std::vector<double>& tt, std::vector<Vec6> q0,
                 Boundary boundary, double reach) {
  Problem P;
  P.r = &r;
  P.task = &task;
  P.t = tt;
  P.boundary = boundary;
  P.q = std::move(q0);
  for (int j = 0; j < 3; ++j) P.w[j] = static_cast<int>(std::lround((P.q.back()[j] - P.q.front()[j]) / (2 * M_PI)));
  P.fix0 = P.q.front();
  P.fix1 = P.q.front();
  for (int j = 0; j < 3; ++j) P.fix1[j] += 2 * M_PI * P.w[j];
  double G = INFINITY;
  for (int outer = 0; outer < 12; ++outer) {
    const size_t n = P.q.size();
    P.charts.resize(n);
    std::vector<double> s(n, 0.0), lo(n), hi(n);
    for (size_t k = 0; k < n; ++k) {
      const bool keep = outer > 0;
      const Vec6 keep_n = keep ? P.charts[k].n : Vec6::Zero();
      P.charts[k] = make_chart(r, task, tt[k], P.q[k], keep ? &keep_n : nullptr, reach);
      lo[k] = P.charts[k].lo;
      hi[k] = P.charts[k].hi;
      if (boundary == Boundary::kFixed && k == 0) lo[k] = hi[k] = 0;
    }
    nlopt::opt o(nlopt::LD_LBFGS, static_cast<unsigned>(n));
    o.set_lower_bounds(lo);
    o.set_upper_bounds(hi);
    o.set_min_objective(objective, &P);
    o.set_ftol_rel(1e-12);
    o.set_xtol_rel(1e-10);
    o.set_maxeval(3000);
    double g = 0;
    try {
      o.optimize(s, g);
    } catch (const std::runtime_error&) {
      // L-BFGS stops on roundoff near the optimum (nlopt::roundoff_limited) or on a
      // failed line search against a chart's wall (plain "nlopt failure"): the best
      // point so far, which NLopt leaves in s, is kept and the outer loop re-centres.
      // Invalid arguments (std::invalid_argument) and out of memory propagate.
      g = objective(static_cast<unsigned>(n), s.data(), nullptr, &P);
    }
    objective(static_cast<unsigned>(n), s.data(), nullptr, &P);  // P.q at the result
    bool at_chart_edge = false;
    for (size_t k = 0; k < n; ++k)
      at_chart_edge |= (P.charts[k].lo_is_chart && s[k] <= lo[k] + 1e-9 && lo[k] < 0) ||
                       (P.charts[k].hi_is_chart && s[k] >= hi[k] - 1e-9 && hi[k] > 0);
    const bool converged = std::isfinite(G) && G - g < 1e-10 * std::max(1.0, g);
    G = g;
    if (!at_chart_edge && converged) break;
  }
  ClassPath cp;
  cp.t = tt;
  cp.q = P.q;
  cp.winding = P.w;
  cp.cost = path_cost(r, cp, boundary);
  return cp;
}

// The starting path on grid tt of resolution N from the optima of the coarser
// resolutions done (`ladder`, coarsest first), each resampled onto a grid of 4N
// and read at the node's own instant (linear in actuator space between the grid's
// points, then projected onto f(q) = x(t)). With two of them the node's actuator
// position is extrapolated to N: the optimum converges at second order (phi_N =
// phi* + C / N^2 at a fixed instant; README, the same accuracy), so phi_N = phi_a +
// (phi_a - phi_b) (1/N^2 - 1/a^2) / (1/a^2 - 1/b^2) from resolutions a and b < a (a
// quarter of their difference for 400, 200, 100), which leaves L-BFGS only the
// O(1/N^3) rest. Where the two are far apart (a different unwrapping) or a point
// cannot be projected inside the limits, the finer optimum's nearest grid point is
// taken. Every node must sit on the class's set (a crossing node on its line, the
// others on the route's path, not on a neighbouring one a coarser path passed):
// otherwise it takes the set's nearest sample and slides along its self-motion
// towards the start found (the samples are up to 2 pi / 48 of the set apart: an
// offset at one node costs L-BFGS a hundred evaluations to smooth out).
std::vector<Vec6> warm_start(const ClassWork& w, const Route& ro, const std::vector<double>& tt,
                             const std::vector<double>& tc, const std::vector<NodeSet>& sets,
                             const std::vector<std::pair<int, ClassPath>>& ladder, int N) {
  const RouteGeometry& g = *w.g;
  const Robot& r = g.robot();
  const Task& task = g.task();
  const int n4 = 4 * N;
  const ClassPath ra = resample(r, task, ladder.back().second, n4);
  ClassPath rb;
  double gain = 0;
  if (ladder.size() >= 2) {
    const int na = ladder.back().first, nb = ladder[ladder.size() - 2].first;
    rb = resample(r, task, ladder[ladder.size() - 2].second, n4);
    auto inv2 = [](int n) { return 1.0 / (static_cast<double>(n) * n); };
    gain = (inv2(N) - inv2(na)) / (inv2(na) - inv2(nb));
  }
  // Actuator position of a resampled path at t (grid point j0 and the fraction after it).
  auto phi_at = [&](const ClassPath& rs, size_t j0, double a) {
    const Vec6 p0 = actuator(r, rs.q[j0]);
    return a > 0 ? Vec6((1 - a) * p0 + a * actuator(r, rs.q[j0 + 1])) : p0;
  };
  auto on_task = [&](double t, const Vec6& phi, Vec6* q) {
    *q = from_actuator(r, phi);
    return project_onto_task(r, task, t, *q, no_locks(), 8) < 1e-12 && limit_margin(r, *q) > 0;
  };
  std::vector<Vec6> q(tt.size());
  for (size_t k = 0; k < tt.size(); ++k) {
    const double u = tt[k] * n4;
    const size_t j0 = std::min(static_cast<size_t>(u), ra.q.size() - 2);
    const double a = u - static_cast<double>(j0);
    q[k] = ra.q[std::min(static_cast<size_t>(std::lround(u)), ra.q.size() - 1)];
    const Vec6 pa = phi_at(ra, j0, a);
    Vec6 qe;
    if (!rb.q.empty()) {
      const Vec6 pb = phi_at(rb, j0, a);
      if ((pa - pb).cwiseAbs().maxCoeff() < 0.1 && on_task(tt[k], pa + gain * (pa - pb), &qe)) q[k] = qe;
      else if (a > 0 && on_task(tt[k], pa, &qe)) q[k] = qe;
    } else if (a > 0 && on_task(tt[k], pa, &qe)) {
      q[k] = qe;
    }
    const bool is_cross = std::find(tc.begin(), tc.end(), tt[k]) != tc.end();
    if (!sets[k].samples.empty() && (is_cross || !g.on_route(ro, tt[k], q[k]))) {
      double bd = INFINITY;
      const Vec6 keep = q[k];
      for (const auto& s : sets[k].samples) {
        const double d = actuator_distance(r, s, keep);
        if (d < bd) {
          bd = d;
          q[k] = s;
          for (int j2 = 0; j2 < 3; ++j2) q[k][j2] = keep[j2] + wrap_pi(s[j2] - keep[j2]);
        }
      }
      // A crossing node stays between two neighbouring samples of its half of the
      // line (never past its ends, where the singular point may be); the others stay
      // on the route's path.
      const auto& S = sets[k].samples;
      auto inside = [&](const Vec6& x) {
        for (size_t i = 0; i + 1 < S.size(); ++i)
          if (actuator_distance(r, x, S[i]) + actuator_distance(r, x, S[i + 1]) <=
              1.001 * actuator_distance(r, S[i], S[i + 1]))
            return true;
        return false;
      };
      for (int it = 0; it < 3; ++it) {
        Chart c;
        c.t = tt[k];
        c.qref = q[k];
        c.n = w_null(r, q[k]);
        c.wn = actuator_gain(r, q[k]).cwiseAbs2().cwiseProduct(c.n);
        Vec6 slid = q[k], dqds;
        if (!chart_solve(r, task, c, c.wn.dot(keep - q[k]), slid, &dqds) || !(limit_margin(r, slid) > 0) ||
            !(is_cross ? inside(slid) : g.on_route(ro, tt[k], slid)))
          break;
        q[k] = slid;
      }
    }
  }
  return q;
}

// Optimises one class at every resolution of opt.resolutions: the first from
// several starting paths (distinct local optima are counted and kept), the finer
// ones from the coarser optima (warm_start).
void optimize_one(const ClassWork& w, const Route& ro, ClassResult* res) {
  const auto t0 = std::chrono::steady_clock::now();
  const RouteGeometry& g = *w.g;
  const Robot& r = g.robot();
  const Task& task = g.task();
  const OptimizerOptions& opt = *w.opt;
  const auto cross = g.crossings(ro);
  std::vector<double> tc;
  for (const auto& c : cross) tc.push_back(g.analysis().coregular[c.coregular].t);
  std::vector<std::pair<int, ClassPath>> ladder;  // (N, optimum) of the resolutions done
  for (size_t ri = 0; ri < opt.resolutions.size(); ++ri) {
    const int N = opt.resolutions[ri];
    const std::vector<double> tt = node_grid(N, tc, g.short_edge_midpoints(ro, 2.0 / N));
    std::vector<NodeSet> sets;
    bool missing = false;
    for (double t : tt) {
      const auto it = std::find_if(cross.begin(), cross.end(),
                                   [&](const Crossing& c) { return g.analysis().coregular[c.coregular].t == t; });
      sets.push_back(it != cross.end() ? g.line_side(g.analysis().coregular[it->coregular], it->upper, opt.samples)
                                       : g.node_set(ro, t, opt.samples));
      missing |= sets.back().samples.empty();
    }
    if (missing) {
      res->note = "the route's path could not be followed at every node";
      break;
    }
    std::vector<ClassPath> found;
    if (ri == 0) {
      for (auto& q0 : dp_starts(r, sets, opt.boundary, opt.starts, opt.start_ratio))
        found.push_back(polish(r, task, tt, std::move(q0), opt.boundary, 0.5));
    } else {
      found.push_back(polish(r, task, tt, warm_start(w, ro, tt, tc, sets, ladder, N), opt.boundary, 0.1));
    }
    if (found.empty()) {
      res->note = "no starting path along the route";
      break;
    }
    std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.cost < b.cost; });
    if (ri == 0) {
      // Distinct local optima: apart in cost by more than 1e-6 relative, or in
      // configuration by more than 0.01 rad somewhere along the path.
      for (const auto& p : found) {
        bool same = false;
        for (const auto& o : res->optima)
          same |= std::abs(o.cost - p.cost) <= 1e-6 * std::max(1.0, p.cost) && path_distance(r, o, p) < 0.01;
        if (!same) res->optima.push_back(p);
      }
      res->local_optima = static_cast<int>(res->optima.size());
    }
    ladder.push_back({N, found.front()});
    const ClassPath& best = ladder.back().second;
    res->convergence.push_back({static_cast<int>(tt.size()), best.cost});
    if (ri + 1 == opt.resolutions.size()) {
      res->ok = true;
      res->path = best;
      res->cost = best.cost;
    }
  }
  if (res->ok) res->true_cost = true_cost(r, task, res->path);
  res->optimised = true;
  res->time_s += seconds_since(t0);
}

}  // namespace

double path_cost(const Robot& r, const ClassPath& p, Boundary boundary) {
  double G = 0;
  const std::array<int, 3> zero{0, 0, 0};
  for (size_t k = 0; k + 1 < p.q.size(); ++k)
    G += 0.5 * dphi(r, p.q[k], p.q[k + 1], zero).squaredNorm() / (p.t[k + 1] - p.t[k]);
  if (boundary != Boundary::kFree && !p.q.empty())
    G += 0.5 * dphi(r, p.q.back(), p.q.front(), p.winding).squaredNorm() / (1.0 - p.t.back());
  return G;
}

ClassPath resample(const Robot& r, const Task& task, const ClassPath& p, int n) {
  ClassPath out;
  out.winding = p.winding;
  std::vector<double> tt = p.t;
  std::vector<Vec6> qq = p.q;
  // The end at t = 1: the start turned by the winding, for every boundary
  // condition: the table the path becomes is played cyclically (a free path is
  // closed over its last interval; its true cost then includes that closure and
  // is still the cost of a feasible path, so it still bounds the optimum).
  Vec6 last = p.q.front();
  for (int j = 0; j < 3; ++j) last[j] += 2 * M_PI * p.winding[j];
  tt.push_back(1.0);
  qq.push_back(last);
  size_t seg = 0;
  for (int k = 0; k <= n; ++k) {
    const double t = static_cast<double>(k) / n;
    while (seg + 2 < tt.size() && tt[seg + 1] <= t) ++seg;
    const double a = (t - tt[seg]) / (tt[seg + 1] - tt[seg]);
    // Linear in actuator space between nodes, then onto f(q) = x(t).
    const Vec6 phi = (1 - a) * actuator(r, qq[seg]) + a * actuator(r, qq[seg + 1]);
    Vec6 q = from_actuator(r, phi);
    project_onto_task(r, task, t, q, no_locks(), 8);
    // The projection onto f(q) = x(t) can step a hair past a limit the optimum
    // rests on (2.8e-7 rad on qc at its minimum, seen with qp1 in [0, 1.2]; 6e-6 on
    // other tasks): the variables past their limits are put on them and held there
    // while the others are projected again (the SNS projection), so the point stays
    // on the task; the largest such step is reported. Only if that fails is the
    // point left clamped (off the task by about that step: see `residual`).
    Vec6 ph = actuator(r, q), lo, hi;
    actuator_limits(r, &lo, &hi);
    const Vec6 in = ph.cwiseMax(lo).cwiseMin(hi);
    if (in != ph) {
      out.clamped = std::max(out.clamped, (in - ph).cwiseAbs().maxCoeff());
      LockMask held = no_locks();
      for (int i = 0; i < 6; ++i) held[i] = in[i] != ph[i];
      Vec6 qh = from_actuator(r, in);
      if (project_onto_task(r, task, t, qh, held, 8) < 1e-12 && limit_margin(r, qh) > -1e-12) q = qh;
      else q = from_actuator(r, in);
    }
    out.residual = std::max(out.residual, (forward(r, q) - task.x(t)).norm());
    out.t.push_back(t);
    out.q.push_back(q);
  }
  out.cost = 0;
  for (int k = 0; k < n; ++k) {
    const Vec6 d = actuator(r, out.q[k + 1]) - actuator(r, out.q[k]);
    out.cost += 0.5 * d.squaredNorm() * n;
    out.max_step = std::max(out.max_step, d.cwiseAbs().maxCoeff());
  }
  return out;
}

double true_cost(const Robot& r, const Task& task, const ClassPath& p) {
  // The path is the nodes' piecewise-linear actuator interpolant projected onto
  // f(q) = x(t): a feasible joint path of the task. The sum over a grid of n steps
  // is below its integral (Jensen) by O(1/n^2); n and n/2 bound that error, and
  // the whole difference is added back (three times the extrapolation's share).
  const ClassPath a = resample(r, task, p, 4000), b = resample(r, task, p, 2000);
  // Only a path that stays on the task and inside the limits, without a jump
  // between grid points, is a feasible path whose cost bounds the optimum.
  if (!(a.residual < 1e-8) || !(a.max_step < 0.05)) return INFINITY;
  for (const auto& q : a.q)
    if (!(limit_margin(r, q) > -1e-9)) return INFINITY;
  return a.cost + std::abs(a.cost - b.cost);
}

int optimum_of(const std::vector<ClassResult>& classes) {
  // The crank's mirror classes (elbow up for down, PLANNER.md section 5) reach optima
  // that differ only by rounding (4e-13 and 3e-12 of the cost on the reference tasks);
  // which is lower is then an accident of the arithmetic, and another CPU or libm
  // could name, and write the table of, the other elbow. Costs within kOptimumTie
  // of the cheapest count as equal, and the first of them in report order is named.
  constexpr double kOptimumTie = 1e-8;
  double least = INFINITY;
  for (const auto& c : classes)
    if (c.ok) least = std::min(least, c.cost);
  for (size_t i = 0; i < classes.size(); ++i)
    if (classes[i].ok && classes[i].cost <= least + kOptimumTie * std::abs(least)) return static_cast<int>(i);
  return -1;
}

std::vector<ClassResult> optimize_classes(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                          const OptimizerOptions& opt, const Progress& progress,
                                          SearchStats* stats) {
  const auto t_start = std::chrono::steady_clock::now();
  std::vector<int> todo;
  for (size_t i = 0; i < rm.routes.size(); ++i)
    if (opt.boundary != Boundary::kPeriodic || rm.routes[i].cyclic) todo.push_back(static_cast<int>(i));
  std::vector<ClassResult> results(todo.size());
  const RouteGeometry geo(r, task, a, rm);
  const ClassBounds bounds(geo);
  const ClassWork w{&geo, &opt};
  const unsigned nthreads = opt.threads > 0 ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
  const int max_level = std::min<int>(opt.bound_levels, static_cast<int>(bound_levels().size())) - 1;
  for (size_t i = 0; i < todo.size(); ++i) {
    results[i].route = todo[i];
    results[i].elbow = rm.routes[todo[i]].elbow;
    results[i].nodes = rm.routes[todo[i]].nodes;
  }
  auto parallel = [&](size_t n, const std::function<void(size_t)>& fn) { parallel_for(n, nthreads, fn); };
  auto apply_bound = [&](ClassResult& c, const ClassBound& b) {
    c.lower_bound = std::max(c.lower_bound, b.value);
    c.bound_level = b.level;
    c.bounds.push_back(b.value);
  };
  // Phase 1: every class's bound at the coarsest level (sets shared by classes).
  const auto t_b0 = std::chrono::steady_clock::now();
  parallel(todo.size(), [&](size_t i) {
    const auto t0 = std::chrono::steady_clock::now();
    apply_bound(results[i], bounds.bound(rm.routes[todo[i]], opt.boundary, 0));
    results[i].time_s += seconds_since(t0);
  });
  double bound_time = seconds_since(t_b0);
  if (progress) progress("bounds of " + std::to_string(todo.size()) + " classes at level 0");
  // Phase 2, in rounds, most promising first (PLANNER.md section 5: branch and
  // bound). A round refines the bound of every undecided class against the best
  // true cost known when it starts, culls the classes that bound beats, and
  // optimises the `wave` most promising of the rest side by side; their true costs
  // update the best for the next round. Every decision depends only on the rounds
  // before it, never on which thread finished first, so the report (bound levels,
  // culling, classes optimised) is the same on any machine and thread count.
  std::vector<size_t> pending(todo.size());
  std::iota(pending.begin(), pending.end(), 0);
  auto by_bound = [&](std::vector<size_t>* v) {
    std::stable_sort(v->begin(), v->end(),
                     [&](size_t x, size_t y) { return results[x].lower_bound < results[y].lower_bound; });
  };
  by_bound(&pending);
  const size_t wave = static_cast<size_t>(std::max(1, opt.wave));
  std::mutex mu;
  double best = INFINITY;  // best true cost (an upper bound of the optimum)
  int optimised = 0, decided = 0;
  double opt_time = 0;
  // Culled when the bound is above the best true cost (with a margin far above
  // the true cost's own grid error).
  auto beaten = [](const ClassResult& c, double ub) { return c.lower_bound > ub * (1 + 1e-6); };
  while (!pending.empty()) {
    const double ub = best;
    std::vector<char> culled(pending.size(), 0);
    if (opt.cull && std::isfinite(ub)) {
      parallel(pending.size(), [&](size_t k) {
        ClassResult& c = results[pending[k]];
        const Route& ro = rm.routes[todo[pending[k]]];
        const auto t0 = std::chrono::steady_clock::now();
        double spent = 0;
        for (;;) {
          if (beaten(c, ub)) {
            culled[k] = 1;
            break;
          }
          if (c.bound_level >= max_level) break;
          // Too far below for the next level to cull it: optimise.
          if (c.lower_bound < opt.refine_within[std::min<size_t>(c.bound_level, opt.refine_within.size() - 1)] * ub)
            break;
          const auto tb = std::chrono::steady_clock::now();
          apply_bound(c, bounds.bound(ro, opt.boundary, c.bound_level + 1, 2 * ub));
          spent += seconds_since(tb);
        }
        c.time_s += seconds_since(t0);
        std::lock_guard<std::mutex> lk(mu);
        bound_time += spent;
      });
    }
    std::vector<size_t> rest;
    for (size_t k = 0; k < pending.size(); ++k) {
      ClassResult& c = results[pending[k]];
      if (!culled[k]) {
        rest.push_back(pending[k]);
        continue;
      }
      c.culled = true;
      std::ostringstream os;
      os << "culled: bound (level " << c.bound_level << ") above the best true cost " << ub;
      c.note = os.str();
      ++decided;
    }
    by_bound(&rest);
    const size_t m = opt.cull ? std::min(rest.size(), wave) : rest.size();
    parallel(m, [&](size_t k) {
      ClassResult& c = results[rest[k]];
      const auto to = std::chrono::steady_clock::now();
      optimize_one(w, rm.routes[todo[rest[k]]], &c);
      const double s = seconds_since(to);
      std::lock_guard<std::mutex> lk(mu);
      opt_time += s;
    });
    for (size_t k = 0; k < m; ++k) {
      const ClassResult& c = results[rest[k]];
      if (c.ok) best = std::min(best, c.true_cost);
    }
    optimised += static_cast<int>(m);
    decided += static_cast<int>(m);
    pending.assign(rest.begin() + static_cast<std::ptrdiff_t>(m), rest.end());
    if (progress)
      progress("classes: " + std::to_string(decided) + "/" + std::to_string(todo.size()) + " decided, " +
               std::to_string(optimised) + " optimised, best true cost " + std::to_string(best));
  }
  // A class culled against a bound is culled correctly whatever came later: its
  // bound exceeds the true cost of a feasible path that was found.
  if (stats) {
    stats->optimised = optimised;
    stats->culled = static_cast<int>(todo.size()) - optimised;
    stats->bound_s = bound_time;
    stats->optimise_s = opt_time;
    stats->total_s = seconds_since(t_start);
  }
  for (const auto& c : results) DEMAND(c.culled || c.optimised, "every class is either culled or optimised");
  return results;
}

}  // namespace vsaplan
