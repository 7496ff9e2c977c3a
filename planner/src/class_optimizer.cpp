// Implements class_optimizer.hpp (PLANNER.md section 5).
#include "vsaplan/class_optimizer.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <mutex>
#include <thread>

#include "vsaplan/instantaneous.hpp"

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
    Eigen::Matrix<double, 6, 1> F;
    F.head<5>() = forward(r, q) - x;
    F[5] = c.wn.dot(q - c.qref) - s;
    Mat6 A;
    A.topRows<5>() = jacobian(r, q);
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

// Builds the chart at q (tangent sign kept close to `prev_n` when given) and its box.
Chart make_chart(const Robot& r, const Task& task, double t, const Vec6& q, const Vec6* prev_n) {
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
    while (std::abs(s) < 2.0) {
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
      step = std::min(0.05, step * 2);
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

// ---- Building the class's node sets.
struct NodeSet {
  double t = 0;
  std::vector<Vec6> samples;  // on the route's path at t, evenly in actuator space
  double spacing = 0;         // largest actuator gap between neighbouring samples
};

// Which edge of the route covers time t (edges are in time order).
int edge_at(const Roadmap& rm, const Route& ro, double t) {
  for (size_t i = 0; i < ro.edges.size(); ++i) {
    const auto& e = rm.edges[ro.edges[i]];
    if (t >= rm.nodes[e.from].t - 1e-12 && t < rm.nodes[e.to].t) return ro.edges[i];
  }
  return ro.edges.back();
}

// The route's feasible self-motion path at t, as samples; empty when not found.
NodeSet route_path_at(const Robot& r, const Task& task, const Roadmap& rm, const Route& ro, double t,
                      ManifoldRegistry& reg, int nsamples) {
  NodeSet ns;
  ns.t = t;
  const auto& e = rm.edges[edge_at(rm, ro, t)];
  // The edge's trace sample nearest in time, moved to t by the min-norm flow.
  size_t best = 0;
  for (size_t k = 1; k < e.t.size(); ++k)
    if (std::abs(e.t[k] - t) < std::abs(e.t[best] - t)) best = k;
  Vec6 q = e.q[best];
  if (!std::isfinite(flow(r, task, e.t[best], t, q, no_locks(), 2e-4))) return ns;
  // Only the manifold arc the configuration is on needs its feasible paths.
  std::vector<ManifoldArc> arcs;
  std::vector<FeasiblePath> paths;
  FeasibilityOptions fo;
  fo.keep_samples = nsamples;
  for (const auto& arc : manifold_arcs(r, task.x(t), ro.elbow, reg))
    if (psi_gap(psi_of(q), arc.psi_lo, arc.psi_hi) == 0) {
      arcs.push_back(arc);
      paths = feasible_paths(r, task.x(t), arc, fo);
    }
  const int k = locate_on_paths(r, arcs, paths, q);
  if (k < 0) return ns;
  ns.samples = paths[k].samples;
  for (size_t i = 1; i < ns.samples.size(); ++i)
    ns.spacing = std::max(ns.spacing, actuator_distance(r, ns.samples[i], ns.samples[i - 1]));
  return ns;
}

// Samples of the compliance-only line side the route takes at a crossing.
NodeSet line_side(const Robot& r, const CoregularValue& cv, bool upper, int nsamples) {
  NodeSet ns;
  ns.t = cv.t;
  const double a = upper ? std::max(cv.s_lo, cv.s_sing) : cv.s_lo, b = upper ? cv.s_hi : std::min(cv.s_hi, cv.s_sing);
  if (!(b > a)) return ns;
  // Evenly in actuator space: phi of qc_i and qc_j are logs; sample log-evenly in the
  // dominant one by bisection on the cumulative actuator length of a fine polyline.
  const int fine = 2000;
  std::vector<Vec6> pts;
  std::vector<double> arcl{0.0};
  for (int k = 0; k <= fine; ++k) {
    const double s = a + (b - a) * (k + 0.5) / (fine + 1);
    pts.push_back(cv.q_at(s));
    if (k) arcl.push_back(arcl.back() + actuator_distance(r, pts[k], pts[k - 1]));
  }
  size_t j = 0;
  for (int k = 0; k < nsamples; ++k) {
    const double target = arcl.back() * k / (nsamples - 1);
    while (j + 1 < pts.size() && arcl[j] < target) ++j;
    if (limit_margin(r, pts[j]) > 0) ns.samples.push_back(pts[j]);
  }
  for (size_t i = 1; i < ns.samples.size(); ++i)
    ns.spacing = std::max(ns.spacing, actuator_distance(r, ns.samples[i], ns.samples[i - 1]));
  return ns;
}

double set_distance(const Robot& r, const NodeSet& a, const NodeSet& b) {
  double d = INFINITY;
  for (const auto& p : a.samples)
    for (const auto& q : b.samples) d = std::min(d, actuator_distance(r, p, q));
  return d;
}

// Shortest path through the node sets by dynamic programming (periodic: per start).
// Returns the chosen sample per node, with angles made continuous.
std::vector<Vec6> dp_start(const Robot& r, const std::vector<NodeSet>& sets, Boundary boundary,
                           int start_choice, int nstarts) {
  const size_t N = sets.size();
  // Actuator positions once per sample; joint angles compared modulo 2 pi.
  std::vector<std::vector<Vec6>> ph(N);
  for (size_t k = 0; k < N; ++k)
    for (const auto& q : sets[k].samples) ph[k].push_back(actuator(r, q));
  auto edge_phi = [](const Vec6& a, const Vec6& b, double dt) {
    Vec6 d = b - a;
    for (int j = 0; j < 3; ++j) d[j] = wrap_pi(d[j]);
    return 0.5 * d.squaredNorm() / dt;
  };
  const auto& S0 = sets[0].samples;
  std::vector<int> starts;
  if (boundary == Boundary::kPeriodic) {
    for (size_t k = 0; k < S0.size(); k += std::max<size_t>(1, S0.size() / 12)) starts.push_back(static_cast<int>(k));
  } else {
    starts.push_back(-1);  // free start
  }
  double best_total = INFINITY;
  std::vector<int> best_choice;
  std::vector<std::pair<double, std::vector<int>>> all;
  for (int st : starts) {
    std::vector<std::vector<double>> cost(N);
    std::vector<std::vector<int>> from(N);
    cost[0].assign(S0.size(), st < 0 ? 0.0 : INFINITY);
    if (st >= 0) cost[0][st] = 0;
    from[0].assign(S0.size(), -1);
    for (size_t k = 1; k < N; ++k) {
      const auto& A = sets[k - 1].samples;
      const auto& B = sets[k].samples;
      const double dt = sets[k].t - sets[k - 1].t;
      cost[k].assign(B.size(), INFINITY);
      from[k].assign(B.size(), -1);
      for (size_t j = 0; j < B.size(); ++j)
        for (size_t i = 0; i < A.size(); ++i) {
          if (!std::isfinite(cost[k - 1][i])) continue;
          const double c = cost[k - 1][i] + edge_phi(ph[k - 1][i], ph[k][j], dt);
          if (c < cost[k][j]) {
            cost[k][j] = c;
            from[k][j] = static_cast<int>(i);
          }
        }
    }
    double total = INFINITY;
    int end = -1;
    const auto& L = sets[N - 1].samples;
    for (size_t j = 0; j < L.size(); ++j) {
      double c = cost[N - 1][j];
      if (boundary == Boundary::kPeriodic) c += edge_phi(ph[N - 1][j], ph[0][st], 1.0 - sets[N - 1].t);
      if (c < total) {
        total = c;
        end = static_cast<int>(j);
      }
    }
    if (end < 0) continue;
    std::vector<int> choice(N);
    choice[N - 1] = end;
    for (size_t k = N - 1; k > 0; --k) choice[k - 1] = from[k][choice[k]];
    all.push_back({total, choice});
    if (total < best_total) {
      best_total = total;
      best_choice = choice;
    }
  }
  if (all.empty()) return {};
  std::sort(all.begin(), all.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  // Start k of nstarts: the k-th best distinct start (for counting local optima).
  const auto& choice = all[std::min<size_t>(all.size() - 1, static_cast<size_t>(start_choice) * all.size() /
                                                               std::max(1, nstarts))].second;
  std::vector<Vec6> q(N);
  for (size_t k = 0; k < N; ++k) q[k] = sets[k].samples[choice[k]];
  for (size_t k = 1; k < N; ++k)
    for (int j = 0; j < 3; ++j) q[k][j] = q[k - 1][j] + wrap_pi(q[k][j] - q[k - 1][j]);
  return q;
}

struct ClassWork {
  const Robot* r;
  const Task* task;
  const Analysis* a;
  const Roadmap* rm;
  const OptimizerOptions* opt;
};

// The crossings of compliance-only lines along a route: (coregular index, upper side).
std::vector<std::pair<int, bool>> crossings(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                            const Route& ro, ManifoldRegistry& reg, int nsamples) {
  std::vector<std::pair<int, bool>> out;
  std::vector<double> times;
  for (int e : ro.edges)
    for (double tc : rm.edges[e].change_t) times.push_back(tc);
  for (int n : ro.nodes) {
    const auto& nd = rm.nodes[n];
    if (nd.kind == NodeKind::kSingularity && nd.back_manifold != nd.fwd_manifold) times.push_back(nd.t);
    if (nd.kind == NodeKind::kJointLimit && nd.back_manifold != nd.fwd_manifold && nd.back_manifold >= 0) times.push_back(nd.t);
  }
  for (double tc : times) {
    int best = -1;
    for (size_t c = 0; c < a.coregular.size(); ++c)
      if (a.coregular[c].elbow == ro.elbow && a.coregular[c].line_feasible && std::abs(a.coregular[c].t - tc) < 1e-5)
        best = static_cast<int>(c);
    if (best < 0) continue;
    const auto& cv = a.coregular[best];
    // The side of the line the route's path uses: the one nearest its path just before.
    const double dt = 2e-3;
    const NodeSet before = route_path_at(r, task, rm, ro, cv.t - dt, reg, nsamples);
    const NodeSet after = route_path_at(r, task, rm, ro, cv.t + dt, reg, nsamples);
    double dist[2];
    for (int side = 0; side < 2; ++side) {
      const NodeSet ls = line_side(r, cv, side == 1, 24);
      dist[side] = ls.samples.empty() ? INFINITY : set_distance(r, ls, before) + set_distance(r, ls, after);
    }
    out.push_back({best, dist[1] < dist[0]});
  }
  return out;
}

// Optimises one class at the resolutions `res_list`; continues from `cont` (a
// result of coarser resolutions) when given.
ClassResult optimize_one(const ClassWork& w, int route_index, double best_so_far, const std::vector<int>& res_list,
                         const ClassResult* cont) {
  const auto t0 = std::chrono::steady_clock::now();
  const Robot& r = *w.r;
  const Task& task = *w.task;
  const Route& ro = w.rm->routes[route_index];
  const OptimizerOptions& opt = *w.opt;
  ManifoldRegistry reg = w.a->registry;
  ClassResult res;
  res.route = route_index;
  res.elbow = ro.elbow;
  res.nodes = ro.nodes;
  const auto cross = crossings(r, task, *w.a, *w.rm, ro, reg, opt.samples);
  if (cont) {
    res = *cont;
  } else {
  // Lower bound on a coarse slice grid that contains the crossings.
  {
    std::vector<NodeSet> coarse;
    const int nb = 40;
    std::vector<double> tt;
    for (int k = 0; k < nb; ++k) tt.push_back(static_cast<double>(k) / nb);
    for (const auto& [c, up] : cross) tt.push_back(w.a->coregular[c].t);
    std::sort(tt.begin(), tt.end());
    for (double t : tt) {
      bool is_cross = false;
      for (const auto& [c, up] : cross)
        if (w.a->coregular[c].t == t) {
          coarse.push_back(line_side(r, w.a->coregular[c], up, 64));
          is_cross = true;
        }
      if (!is_cross) coarse.push_back(route_path_at(r, task, *w.rm, ro, t, reg, 64));
    }
    double lb = 0;
    for (size_t k = 1; k < coarse.size(); ++k) {
      if (coarse[k].samples.empty() || coarse[k - 1].samples.empty()) continue;
      const double d = set_distance(r, coarse[k - 1], coarse[k]) - 0.5 * (coarse[k - 1].spacing + coarse[k].spacing);
      if (d > 0) lb += 0.5 * d * d / (coarse[k].t - coarse[k - 1].t);
    }
    res.lower_bound = lb;
  }
  if (res.lower_bound > best_so_far) {
    res.culled = true;
    res.note = "culled: lower bound above the best cost found";
    res.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return res;
  }
  }
  std::vector<ClassPath> optima;
  ClassPath prev = cont ? cont->path : ClassPath();  // the previous resolution's optimum
  const double time_before = res.time_s;
  for (size_t ri = 0; ri < res_list.size(); ++ri) {
    const int N = res_list[ri];
    std::vector<double> tt;
    for (int k = 0; k < N; ++k) tt.push_back(static_cast<double>(k) / N);
    std::vector<double> tc;
    for (const auto& [c, up] : cross) tc.push_back(w.a->coregular[c].t);
    // Crossing instants are nodes; uniform nodes too close to one are dropped.
    tt.erase(std::remove_if(tt.begin(), tt.end(),
                            [&](double t) {
                              for (double c : tc)
                                if (std::abs(t - c) < 0.3 / N) return true;
                              return false;
                            }),
             tt.end());
    tt.insert(tt.end(), tc.begin(), tc.end());
    std::sort(tt.begin(), tt.end());
    std::vector<NodeSet> sets;
    bool missing = false;
    for (double t : tt) {
      bool is_cross = false;
      for (const auto& [c, up] : cross)
        if (w.a->coregular[c].t == t) {
          sets.push_back(line_side(r, w.a->coregular[c], up, opt.samples));
          is_cross = true;
        }
      if (!is_cross) sets.push_back(route_path_at(r, task, *w.rm, ro, t, reg, opt.samples));
      missing |= sets.back().samples.empty();
    }
    if (missing) {
      res.note = "the route's path could not be followed at every node";
      break;
    }
    const int nst = ri == 0 && !cont ? opt.starts : 1;
    std::vector<ClassPath> found;
    for (int st = 0; st < nst; ++st) {
      Problem P;
      P.r = &r;
      P.task = &task;
      P.t = tt;
      P.boundary = opt.boundary;
      if (st == 0 && !prev.q.empty()) {
        // Start from the coarser optimum, resampled onto this grid.
        const ClassPath rs = resample(r, task, prev, 4 * N, opt.boundary);
        P.q.resize(tt.size());
        for (size_t k = 0; k < tt.size(); ++k) {
          size_t j = static_cast<size_t>(std::lround(tt[k] * 4 * N));
          P.q[k] = rs.q[std::min(j, rs.q.size() - 1)];
          // Crossing nodes must sit on their line: take the nearest line sample.
          if (sets[k].samples.size() && std::find(tc.begin(), tc.end(), tt[k]) != tc.end()) {
            double bd = INFINITY;
            for (const auto& s : sets[k].samples)
              if (actuator_distance(r, s, P.q[k]) < bd) {
                bd = actuator_distance(r, s, P.q[k]);
                Vec6 keep = P.q[k];
                P.q[k] = s;
                for (int j2 = 0; j2 < 3; ++j2) P.q[k][j2] = keep[j2] + wrap_pi(s[j2] - keep[j2]);
              }
          }
        }
      } else {
        P.q = dp_start(r, sets, opt.boundary, st, nst);
      }
      if (P.q.empty()) continue;
      for (int j = 0; j < 3; ++j)
        P.w[j] = static_cast<int>(std::lround((P.q.back()[j] - P.q.front()[j]) / (2 * M_PI)));
      P.fix0 = P.q.front();
      P.fix1 = P.q.front();
      for (int j = 0; j < 3; ++j) P.fix1[j] += 2 * M_PI * P.w[j];
      double G = INFINITY;
      for (int outer = 0; outer < 12; ++outer) {
        const size_t n = P.q.size();
        P.charts.resize(n);
        std::vector<double> s(n, 0.0), lo(n), hi(n);
        for (size_t k = 0; k < n; ++k) {
          const Vec6* pn = outer > 0 ? &P.charts[k].n : nullptr;
          Vec6 keep_n = pn ? *pn : Vec6::Zero();
          P.charts[k] = make_chart(r, task, tt[k], P.q[k], pn ? &keep_n : nullptr);
          lo[k] = P.charts[k].lo;
          hi[k] = P.charts[k].hi;
          if (opt.boundary == Boundary::kFixed && k == 0) lo[k] = hi[k] = 0;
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
        } catch (const std::exception&) {
          // L-BFGS stops on roundoff near the optimum; the last point is kept.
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
      cp.cost = path_cost(r, cp, opt.boundary);
      found.push_back(cp);
    }
    if (found.empty()) {
      res.note = "no starting path along the route";
      break;
    }
    std::sort(found.begin(), found.end(), [](const auto& a, const auto& b) { return a.cost < b.cost; });
    prev = found.front();
    res.convergence.push_back({static_cast<int>(tt.size()), prev.cost});
    if (ri + 1 == res_list.size()) optima = found;
  }
  if (!optima.empty()) {
    res.ok = true;
    res.path = optima.front();
    res.cost = res.path.cost;
    // Distinct local optima: costs apart by more than 1e-6 relative.
    std::vector<double> c;
    for (const auto& p : optima)
      if (std::none_of(c.begin(), c.end(), [&](double x) { return std::abs(x - p.cost) <= 1e-6 * std::max(1.0, x); }))
        c.push_back(p.cost);
    if (!cont) res.local_optima = static_cast<int>(c.size());
  }
  res.time_s = time_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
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

ClassPath resample(const Robot& r, const Task& task, const ClassPath& p, int n, Boundary boundary) {
  ClassPath out;
  out.winding = p.winding;
  std::vector<double> tt = p.t;
  std::vector<Vec6> qq = p.q;
  Vec6 last = p.q.front();
  for (int j = 0; j < 3; ++j) last[j] += 2 * M_PI * p.winding[j];
  (void)boundary;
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
    // rests on (2.8e-7 rad on qc at its minimum, seen with qp1 in [0, 1.2]): back
    // onto the limit, where the actuator stops anyway; the largest step is reported.
    Vec6 ph = actuator(r, q), lo, hi;
    actuator_limits(r, &lo, &hi);
    const Vec6 in = ph.cwiseMax(lo).cwiseMin(hi);
    if (in != ph) {
      out.clamped = std::max(out.clamped, (in - ph).cwiseAbs().maxCoeff());
      q = from_actuator(r, in);
    }
    out.t.push_back(t);
    out.q.push_back(q);
  }
  out.cost = 0;
  for (int k = 0; k < n; ++k)
    out.cost += 0.5 * (actuator(r, out.q[k + 1]) - actuator(r, out.q[k])).squaredNorm() * n;
  return out;
}

std::vector<ClassResult> optimize_classes(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                          const OptimizerOptions& opt, const Progress& progress) {
  std::vector<int> todo;
  for (size_t i = 0; i < rm.routes.size(); ++i)
    if (opt.boundary != Boundary::kPeriodic || rm.routes[i].cyclic) todo.push_back(static_cast<int>(i));
  std::vector<ClassResult> results(todo.size());
  ClassWork w{&r, &task, &a, &rm, &opt};
  std::mutex mu;
  double best = INFINITY;
  const unsigned nthreads = opt.threads > 0 ? opt.threads : std::max(1u, std::thread::hardware_concurrency());
  // Phase 1 runs every class at the coarse resolutions (all but the last);
  // phase 2 takes the classes within `refine_margin` of the best on to the finest.
  const size_t nc = std::min<size_t>(std::max(1, opt.coarse_levels), opt.resolutions.size());
  const std::vector<int> coarse(opt.resolutions.begin(), opt.resolutions.begin() + nc);
  const std::vector<int> fine(opt.resolutions.begin() + nc, opt.resolutions.end());
  auto run = [&](const std::vector<size_t>& which, bool refine) {
    std::atomic<size_t> next{0};
    std::atomic<int> done{0};
    auto worker = [&]() {
      for (size_t k; (k = next++) < which.size();) {
        const size_t i = which[k];
        double b;
        {
          std::lock_guard<std::mutex> lk(mu);
          b = best;
        }
        ClassResult cr = refine ? optimize_one(w, todo[i], b, fine, &results[i]) : optimize_one(w, todo[i], b, coarse, nullptr);
        std::lock_guard<std::mutex> lk(mu);
        if (cr.ok) best = std::min(best, cr.cost);
        results[i] = std::move(cr);
        ++done;
        if (progress)
          progress(std::string(refine ? "refining" : "optimising") + " classes: " + std::to_string(done.load()) + "/" +
                   std::to_string(which.size()) + ", best cost " + std::to_string(best));
      }
    };
    std::vector<std::thread> pool;
    for (unsigned k = 0; k < std::min<unsigned>(nthreads, which.size()); ++k) pool.emplace_back(worker);
    for (auto& th : pool) th.join();
  };
  std::vector<size_t> all(todo.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = i;
  run(all, false);
  if (!fine.empty()) {
    std::vector<size_t> near;
    for (size_t i = 0; i < results.size(); ++i) {
      if (results[i].ok && results[i].cost <= best * (1 + opt.refine_margin)) near.push_back(i);
      else if (results[i].ok)
        results[i].note = "kept at the coarse resolution: cost more than " +
                          std::to_string(static_cast<int>(100 * opt.refine_margin)) + "% above the best";
    }
    best = INFINITY;
    run(near, true);
    for (const auto& cr : results)
      if (cr.ok) best = std::min(best, cr.cost);
  }
  // A class culled against a bound is culled correctly whatever came later: its
  // bound exceeds a cost that was found.
  return results;
}

}  // namespace vsaplan
