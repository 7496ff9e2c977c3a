// Implements class_sets.hpp (PLANNER.md 4.6, 5).
#include "vsaplan/class_sets.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "vsaplan/instantaneous.hpp"

namespace vsaplan {

namespace {
// Largest actuator gap between neighbouring samples (NodeSet::spacing).
double spacing_of(const Robot& r, const std::vector<Vec6>& samples) {
  double d = 0;
  for (size_t i = 1; i < samples.size(); ++i) d = std::max(d, actuator_distance(r, samples[i], samples[i - 1]));
  return d;
}
}  // namespace

RouteGeometry::RouteGeometry(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm)
    : r_(r), task_(task), a_(a), rm_(rm) {}

int RouteGeometry::edge_at(const Route& ro, double t) const {
  for (size_t i = 0; i < ro.edges.size(); ++i) {
    const auto& e = rm_.edges[ro.edges[i]];
    if (t >= rm_.nodes[e.from].t - 1e-12 && t < rm_.nodes[e.to].t) return ro.edges[i];
  }
  return ro.edges.back();
}

std::optional<FeasiblePath> RouteGeometry::path_at(const Route& ro, double t, int nsamples) const {
  const int edge = edge_at(ro, t);
  const auto key = std::make_tuple(edge, t, nsamples);
  {
    std::lock_guard<std::mutex> lk(mu_);
    const auto it = paths_.find(key);
    if (it != paths_.end()) return *it->second;
  }
  std::optional<FeasiblePath> out;
  const auto& e = rm_.edges[edge];
  // The edge's trace sample nearest in time, moved to t by the min-norm flow.
  size_t best = 0;
  for (size_t k = 1; k < e.t.size(); ++k)
    if (std::abs(e.t[k] - t) < std::abs(e.t[best] - t)) best = k;
  Vec6 q = e.q[best];
  if (std::isfinite(flow(r_, task_, e.t[best], t, q, no_locks(), 2e-4))) {
    // Only the manifold arc the configuration is on needs its feasible paths.
    ManifoldRegistry reg = a_.registry;
    std::vector<ManifoldArc> arcs;
    std::vector<FeasiblePath> paths;
    FeasibilityOptions fo;
    fo.keep_samples = nsamples;
    for (const auto& arc : manifold_arcs(r_, task_.x(t), ro.elbow, reg))
      if (psi_gap(psi_of(q), arc.psi_lo, arc.psi_hi) == 0) {
        arcs.push_back(arc);
        paths = feasible_paths(r_, task_.x(t), arc, fo);
      }
    const int k = locate_on_paths(r_, arcs, paths, q);
    if (k >= 0) out = paths[k];
  }
  std::lock_guard<std::mutex> lk(mu_);
  paths_[key] = std::make_shared<const std::optional<FeasiblePath>>(out);
  return out;
}

NodeSet RouteGeometry::node_set(const Route& ro, double t, int nsamples) const {
  NodeSet ns;
  ns.t = t;
  const auto p = path_at(ro, t, nsamples);
  if (!p) return ns;
  ns.samples = p->samples;
  ns.spacing = spacing_of(r_, ns.samples);
  return ns;
}

NodeSet RouteGeometry::line_side(const CoregularValue& cv, bool upper, int nsamples) const {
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
    if (k) arcl.push_back(arcl.back() + actuator_distance(r_, pts[k], pts[k - 1]));
  }
  size_t j = 0;
  for (int k = 0; k < nsamples; ++k) {
    const double target = arcl.back() * k / (nsamples - 1);
    while (j + 1 < pts.size() && arcl[j] < target) ++j;
    if (limit_margin(r_, pts[j]) > 0) ns.samples.push_back(pts[j]);
  }
  ns.spacing = spacing_of(r_, ns.samples);
  return ns;
}

std::vector<double> RouteGeometry::event_times(const Route& ro) const {
  std::vector<double> out;
  for (int n : ro.nodes) {
    const auto& nd = rm_.nodes[n];
    if (nd.kind != NodeKind::kStart && nd.kind != NodeKind::kTerminal) out.push_back(nd.t);
  }
  return out;
}

std::vector<double> RouteGeometry::short_edge_midpoints(const Route& ro, double span) const {
  std::vector<double> out;
  for (int e : ro.edges) {
    const double a = rm_.nodes[rm_.edges[e].from].t, b = rm_.nodes[rm_.edges[e].to].t;
    if (b - a < span) out.push_back(0.5 * (a + b));
  }
  return out;
}

bool RouteGeometry::on_route(const Route& ro, double t, const Vec6& q) const {
  // The path's extent does not depend on how many samples it keeps (only
  // FeasiblePath::samples does): one already found at (edge, t) with any sample
  // count serves, as the optimiser's node sets have found one at every node.
  std::optional<FeasiblePath> p;
  {
    const int edge = edge_at(ro, t);
    std::lock_guard<std::mutex> lk(mu_);
    const auto it = paths_.lower_bound(std::make_tuple(edge, t, std::numeric_limits<int>::min()));
    if (it != paths_.end() && std::get<0>(it->first) == edge && std::get<1>(it->first) == t) p = *it->second;
  }
  if (!p) p = path_at(ro, t, 0);
  return p && elbow_of(q) == p->elbow && psi_gap(psi_of(q), p->psi_lo, p->psi_hi) < 1e-9;
}

std::vector<Crossing> RouteGeometry::crossings(const Route& ro) const {
  {
    std::lock_guard<std::mutex> lk(mu_);
    const auto it = crossings_.find(ro.edges);
    if (it != crossings_.end()) return it->second;
  }
  std::vector<Crossing> out;
  std::vector<double> times;
  for (int e : ro.edges)
    for (double tc : rm_.edges[e].change_t) times.push_back(tc);
  for (int n : ro.nodes) {
    const auto& nd = rm_.nodes[n];
    if (nd.kind == NodeKind::kSingularity && nd.back_manifold != nd.fwd_manifold) times.push_back(nd.t);
    if (nd.kind == NodeKind::kJointLimit && nd.back_manifold != nd.fwd_manifold && nd.back_manifold >= 0)
      times.push_back(nd.t);
  }
  for (double tc : times) {
    int best = -1;
    for (size_t c = 0; c < a_.coregular.size(); ++c)
      if (a_.coregular[c].elbow == ro.elbow && a_.coregular[c].line_feasible && std::abs(a_.coregular[c].t - tc) < 1e-5)
        best = static_cast<int>(c);
    if (best < 0) continue;
    const auto& cv = a_.coregular[best];
    // The side of the line the route's path uses: the one nearest its path just before and after.
    const double dt = 2e-3;
    const NodeSet before = node_set(ro, cv.t - dt, 48);
    const NodeSet after = node_set(ro, cv.t + dt, 48);
    double dist[2];
    for (int side = 0; side < 2; ++side) {
      const NodeSet ls = line_side(cv, side == 1, 24);
      dist[side] = ls.samples.empty() ? INFINITY : set_distance(r_, ls, before) + set_distance(r_, ls, after);
    }
    out.push_back({best, dist[1] < dist[0]});
  }
  std::sort(out.begin(), out.end(),
            [&](const Crossing& x, const Crossing& y) { return a_.coregular[x.coregular].t < a_.coregular[y.coregular].t; });
  std::lock_guard<std::mutex> lk(mu_);
  crossings_[ro.edges] = out;
  return out;
}

double set_distance(const Robot& r, const NodeSet& a, const NodeSet& b) {
  double d = INFINITY;
  for (const auto& p : a.samples)
    for (const auto& q : b.samples) d = std::min(d, actuator_distance(r, p, q));
  return d;
}

}  // namespace vsaplan
