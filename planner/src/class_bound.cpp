// Implements class_bound.hpp (PLANNER.md section 5; proof in REPORT_FORMAT.md).
#include "vsaplan/class_bound.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <numeric>

#include "vsaplan/demand.hpp"
#include "vsaplan/self_motion.hpp"

namespace vsaplan {

namespace {

using P6 = std::array<double, 6>;

// |a - b| in actuator space with the joint angles (in (-pi, pi]) compared modulo 2 pi.
inline double dist(const P6& a, const P6& b) {
  double s = 0;
  for (int i = 0; i < 6; ++i) {
    double d = a[i] - b[i];
    if (i < 3) {
      if (d > M_PI) d -= 2 * M_PI;
      else if (d < -M_PI) d += 2 * M_PI;
    }
    s += d * d;
  }
  return std::sqrt(s);
}

P6 p6(const Vec6& v) { return {v[0], v[1], v[2], v[3], v[4], v[5]}; }

// Actuator position with the joint angles wrapped to (-pi, pi] (what dist() expects).
Vec6 wrapped_phi(const Robot& r, const Vec6& q) {
  Vec6 p = actuator(r, q);
  for (int j = 0; j < 3; ++j) p[j] = wrap_pi(p[j]);
  return p;
}

}  // namespace

const std::vector<BoundLevel>& bound_levels() {
  // Slack per transition is 2 eps, against a displacement of about |phi'| dt: the
  // covering radius shrinks faster than the time step, so the bound converges.
  static const std::vector<BoundLevel> levels{{16, 0.02}, {24, 0.006}, {32, 0.003}};
  return levels;
}

CoverSet cover_curve(const Robot& r, const std::function<bool(double, Vec6*)>& config, double a, double b,
                     double eps) {
  CoverSet out;
  struct Pt {
    double p;
    Vec6 q, phi;
  };
  auto eval = [&](double p, Pt* pt) {
    pt->p = p;
    if (!config(p, &pt->q) || !pt->q.allFinite() || !(pt->q.tail<3>().minCoeff() > 0)) return false;
    pt->phi = wrapped_phi(r, pt->q);
    return true;
  };
  auto d = [](const Pt& x, const Pt& y) { return dist(p6(x.phi), p6(y.phi)); };
  const int initial = 8;
  Pt cur;
  if (!eval(a, &cur)) return {};
  out.q.push_back(cur.q);
  out.phi.push_back(cur.phi);
  double worst = 0;
  const double pmin = (b - a) * 1e-12;
  for (int k = 1; k <= initial; ++k) {
    Pt end;
    if (!eval(a + (b - a) * k / initial, &end)) return {};
    std::vector<Pt> stack{end};
    while (!stack.empty()) {
      const Pt q = stack.back();
      Pt m;
      if (!eval(0.5 * (cur.p + q.p), &m)) return {};
      // Arclength of the piece: the two-piece polyline plus the whole of its excess
      // over the chord (the polyline's own error is about a third of that excess).
      const double l2 = d(cur, m) + d(m, q), chord = d(cur, q), est = l2 + (l2 - chord);
      if (est > 2 * eps && q.p - cur.p > pmin) {
        stack.push_back(m);
        continue;
      }
      worst = std::max(worst, est);
      out.q.push_back(q.q);
      out.phi.push_back(q.phi);
      cur = q;
      stack.pop_back();
    }
  }
  out.eps = 0.5 * worst;
  return out;
}

std::shared_ptr<const CoverSet> ClassBounds::route_set(const Route& ro, double t, int level) const {
  const int edge = g_.edge_at(ro, t);
  const auto key = std::make_tuple(edge, t, level);
  {
    std::lock_guard<std::mutex> lk(mu_);
    const auto it = sets_.find(key);
    if (it != sets_.end()) return it->second;
  }
  auto cs = std::make_shared<CoverSet>();
  cs->t = t;
  const auto path = g_.path_at(ro, t, 0);
  if (path) {
    const Vec5 x = g_.task().x(t);
    const Robot& r = g_.robot();
    const int elbow = path->elbow;
    *cs = cover_curve(
        r, [&](double psi, Vec6* q) {
          const auto qq = self_motion_config(r, x, psi, elbow);
          if (qq) *q = *qq;
          return qq.has_value();
        },
        path->psi_lo, path->psi_hi, bound_levels()[level].eps);
    cs->t = t;
  }
  std::lock_guard<std::mutex> lk(mu_);
  sets_[key] = cs;
  return cs;
}

std::shared_ptr<const CoverSet> ClassBounds::line_set(int coregular, int level) const {
  const CoregularValue& cv = g_.analysis().coregular[coregular];
  const auto key = std::make_tuple(-1 - coregular, cv.t, level);
  {
    std::lock_guard<std::mutex> lk(mu_);
    const auto it = sets_.find(key);
    if (it != sets_.end()) return it->second;
  }
  // The whole feasible line: whichever half the route takes, its path is on it at t*.
  auto cs = std::make_shared<CoverSet>(cover_curve(
      g_.robot(), [&](double s, Vec6* q) {
        *q = cv.q_at(s);
        return true;
      },
      cv.s_lo, cv.s_hi, bound_levels()[level].eps));
  cs->t = cv.t;
  std::lock_guard<std::mutex> lk(mu_);
  sets_[key] = cs;
  return cs;
}

ClassBound ClassBounds::bound(const Route& ro, Boundary boundary, int level, double cap) const {
  DEMAND(level >= 0 && level < static_cast<int>(bound_levels().size()), "bound level out of range");
  const BoundLevel& L = bound_levels()[level];
  ClassBound out;
  out.level = level;
  // Slice instants: uniform ones away from the route's events (where its set
  // changes), and every crossing instant with the whole compliance-only line.
  const auto events = g_.event_times(ro);
  const auto cross = g_.crossings(ro);
  std::vector<std::pair<double, int>> times;  // (t, coregular index or -1)
  for (int k = 0; k < L.slices; ++k) {
    const double t = static_cast<double>(k) / L.slices;
    bool near = false;
    for (double te : events) near |= std::abs(te - t) < 1e-4;
    for (const auto& c : cross) near |= std::abs(g_.analysis().coregular[c.coregular].t - t) < 1e-4;
    if (!near || k == 0) times.push_back({t, -1});
  }
  for (const auto& c : cross) times.push_back({g_.analysis().coregular[c.coregular].t, c.coregular});
  // An edge shorter than two slices gets its middle: which way the class passes
  // there (round a small hole, say) is what tells it from its neighbour.
  for (double m : g_.short_edge_midpoints(ro, 2.0 / L.slices)) times.push_back({m, -1});
  std::sort(times.begin(), times.end());
  std::vector<std::shared_ptr<const CoverSet>> sets;
  for (const auto& [t, c] : times) {
    auto s = c >= 0 ? line_set(c, level) : route_set(ro, t, level);
    // A slice whose set was not found is left out: fewer slices, still a bound.
    if (!s->q.empty()) sets.push_back(std::move(s));
  }
  const int N = static_cast<int>(sets.size());
  out.slices = N;
  if (N < 2) return out;  // nothing to bound with: 0
  // The cyclic program needs the start set at t = 0 (it is also the set at t = 1).
  const bool cyclic = boundary != Boundary::kFree && sets[0]->t == 0.0;
  std::vector<std::vector<P6>> ph(N);
  for (int k = 0; k < N; ++k) {
    for (const auto& v : sets[k]->phi) ph[k].push_back(p6(v));
    out.samples += static_cast<long>(ph[k].size());
  }
  const int K = cyclic ? N : N - 1;  // transitions k -> k+1 (k = N-1 wraps to slice 0 at t = 1)
  auto next = [&](int k) { return (k + 1) % N; };
  auto dt = [&](int k) { return (k + 1 < N ? sets[k + 1]->t : 1.0) - sets[k]->t; };
  // cost(k, i, j) = 0.5 max(0, |a - b| - eps_k - eps_{k+1})^2 / dt_k; +inf above the cap.
  // With a finite cap only pairs within R = slack + sqrt(2 cap dt) can be cheaper, and
  // |a - b| >= |a_c - b_c| for any one coordinate c: each slice's samples are sorted by
  // the compliance coordinate with the widest spread and searched in a window.
  struct Sorted {
    int c = 3;
    std::vector<double> v;  // sorted values of coordinate c
    std::vector<int> idx;   // sample of each
  };
  std::vector<Sorted> sorted(N);
  for (int k = 0; k < N; ++k) {
    Sorted& S = sorted[k];
    double spread = -1;
    for (int c = 3; c < 6; ++c) {
      double lo = INFINITY, hi = -INFINITY;
      for (const auto& p : ph[k]) {
        lo = std::min(lo, p[c]);
        hi = std::max(hi, p[c]);
      }
      if (hi - lo > spread) {
        spread = hi - lo;
        S.c = c;
      }
    }
    S.idx.resize(ph[k].size());
    std::iota(S.idx.begin(), S.idx.end(), 0);
    std::sort(S.idx.begin(), S.idx.end(), [&](int x, int y) { return ph[k][x][S.c] < ph[k][y][S.c]; });
    for (int i : S.idx) S.v.push_back(ph[k][i][S.c]);
  }
  // Calls fn(j, cost) for every sample j of slice `to` whose transition cost from
  // point a (transition k) is at most `limit` (<= the cap).
  auto each_within = [&](int k, const P6& a, int to, double limit, const auto& fn) {
    const double slack = sets[k]->eps + sets[next(k)]->eps, h = 0.5 / dt(k);
    const Sorted& S = sorted[to];
    size_t j0 = 0, j1 = S.v.size();
    if (std::isfinite(limit)) {
      const double R = slack + std::sqrt(2 * std::max(0.0, limit) * dt(k));
      j0 = std::lower_bound(S.v.begin(), S.v.end(), a[S.c] - R) - S.v.begin();
      j1 = std::upper_bound(S.v.begin(), S.v.end(), a[S.c] + R) - S.v.begin();
    }
    for (size_t m = j0; m < j1; ++m) {
      const int j = S.idx[m];
      const double g = std::max(0.0, dist(a, ph[to][j]) - slack), c = h * g * g;
      if (c <= limit) fn(j, c);
    }
  };
  // Forward relaxation; with a target (the best cyclic value so far) and the
  // continuation values `rest` of slice k+1, a transition only counts when
  // from + cost + min(rest) stays below the target (the tube), which narrows its window.
  auto relax_forward = [&](int k, const std::vector<double>& from, std::vector<double>* to, std::vector<int>* pred,
                           double target = INFINITY, double rest = 0) {
    const int kn = next(k);
    to->assign(ph[kn].size(), INFINITY);
    if (pred) pred->assign(ph[kn].size(), -1);
    for (size_t i = 0; i < ph[k].size(); ++i) {
      if (!(from[i] < INFINITY)) continue;
      const double limit = std::min(cap, target - from[i] - rest);
      if (limit < 0) continue;
      each_within(k, ph[k][i], kn, limit, [&](int j, double c) {
        const double v = from[i] + c;
        if (v < (*to)[j]) {
          (*to)[j] = v;
          if (pred) (*pred)[j] = static_cast<int>(i);
        }
      });
    }
  };
  auto relax_backward = [&](int k, const std::vector<double>& from, std::vector<double>* to) {
    const int kn = next(k);
    to->assign(ph[k].size(), INFINITY);
    for (size_t j = 0; j < ph[kn].size(); ++j) {
      if (!(from[j] < INFINITY)) continue;
      each_within(k, ph[kn][j], k, cap, [&](int i, double c) { (*to)[i] = std::min((*to)[i], from[j] + c); });
    }
  };
  // Free-end values: F[k] cheapest arrival at slice k from any start, Bk[k] cheapest
  // continuation from slice k to the end (slice K is slice 0 again when cyclic).
  std::vector<std::vector<double>> F(K + 1), Bk(K + 1);
  F[0].assign(ph[0].size(), 0.0);
  for (int k = 0; k < K; ++k) relax_forward(k, F[k], &F[k + 1], nullptr);
  Bk[K].assign(ph[K % N].size(), 0.0);
  for (int k = K - 1; k >= 0; --k) relax_backward(k, Bk[k + 1], &Bk[k]);
  auto trace = [&](const std::vector<std::vector<int>>& pred, int end) {
    std::vector<int> idx(K + 1);
    idx[K] = end;
    for (int k = K; k > 0; --k) idx[k - 1] = pred[k][idx[k]];
    out.t.clear();
    out.q.clear();
    for (int k = 0; k < N; ++k) {
      if (idx[k] < 0) return;
      out.t.push_back(sets[k]->t);
      out.q.push_back(sets[k]->q[idx[k]]);
    }
  };
  if (!cyclic) {
    // Free ends: the cheapest sequence over all starts and ends.
    std::vector<std::vector<int>> pred(K + 1);
    std::vector<std::vector<double>> V(K + 1);
    V[0].assign(ph[0].size(), 0.0);
    for (int k = 0; k < K; ++k) relax_forward(k, V[k], &V[k + 1], &pred[k + 1]);
    const auto it = std::min_element(V[K].begin(), V[K].end());
    out.value = std::min(*it, cap);
    if (std::isfinite(*it)) trace(pred, static_cast<int>(it - V[K].begin()));
    return out;
  }
  // Cyclic: per start sample s the cheapest sequence back to s. A start's value is
  // at least max(F[K][s], Bk[0][s]); starts are run in that order with the tube
  // prune (value so far + Bk above the best), and stop once the next start's bound
  // reaches the best. Untried starts are bounded by the next start's bound.
  const size_t n0 = ph[0].size();
  std::vector<double> lb(n0);
  for (size_t s = 0; s < n0; ++s) lb[s] = std::max(F[K][s], Bk[0][s]);
  std::vector<int> order(n0);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return lb[a] < lb[b]; });
  const int max_starts = 6;
  double best = INFINITY, untried = INFINITY;
  std::vector<std::vector<int>> pred(K + 1), best_pred;
  int best_start = -1;
  for (size_t o = 0; o < order.size(); ++o) {
    const int s = order[o];
    if (!(lb[s] < best)) break;
    if (out.starts >= max_starts) {
      untried = lb[s];
      break;
    }
    ++out.starts;
    std::vector<double> V(n0, INFINITY), W;
    V[s] = 0;
    for (int k = 0; k < K; ++k) {
      relax_forward(k, V, &W, &pred[k + 1], best, *std::min_element(Bk[k + 1].begin(), Bk[k + 1].end()));
      for (size_t j = 0; j < W.size(); ++j)
        if (W[j] + Bk[k + 1][j] >= best) W[j] = INFINITY;
      V.swap(W);
    }
    if (V[s] < best) {
      best = V[s];
      best_pred = pred;
      best_start = s;
    }
  }
  out.value = std::min({best, untried, cap});
  if (best_start >= 0) trace(best_pred, best_start);
  return out;
}

}  // namespace vsaplan
