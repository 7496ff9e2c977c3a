// Implements feasibility.hpp (PLANNER.md 4.3).
#include "vsaplan/feasibility.hpp"

#include <cmath>

namespace vsaplan {

namespace {
struct Sample {
  double psi;
  bool reach;
  Vec6 q;
  double margin;
  int var;
  bool upper;
};

Sample sample(const Robot& r, const Vec5& x, int elbow, double psi) {
  Sample s{psi, false, Vec6::Zero(), -1e9, -1, false};
  auto q = self_motion_config(r, x, psi, elbow);
  if (!q) return s;
  s.reach = true;
  s.q = *q;
  s.margin = limit_margin(r, s.q, &s.var, &s.upper);
  return s;
}

bool needs_split(const Robot& r, const Sample& a, const Sample& b, double max_step) {
  if (!a.reach || !b.reach) return a.reach != b.reach;
  const bool fa = a.margin > 0, fb = b.margin > 0;
  if (fa && fb) return actuator_distance(r, a.q, b.q) > max_step;
  if (fa != fb) return false;  // a boundary: bisected later
  // Both infeasible: a feasible window can hide between ends that fail differently.
  return a.var != b.var || a.upper != b.upper;
}

void refine(const Robot& r, const Vec5& x, int elbow, const Sample& a, const Sample& b, int depth,
            const FeasibilityOptions& opt, std::vector<Sample>& out) {
  if (depth < opt.max_depth && needs_split(r, a, b, opt.max_step)) {
    const Sample m = sample(r, x, elbow, 0.5 * (a.psi + b.psi));
    refine(r, x, elbow, a, m, depth + 1, opt, out);
    refine(r, x, elbow, m, b, depth + 1, opt, out);
    return;
  }
  out.push_back(b);
}

// Bisects between a feasible and an infeasible sample; returns the feasible side.
Sample boundary(const Robot& r, const Vec5& x, int elbow, Sample in, Sample out) {
  for (int it = 0; it < 100 && std::abs(in.psi - out.psi) > 1e-13; ++it) {
    const Sample m = sample(r, x, elbow, 0.5 * (in.psi + out.psi));
    (m.reach && m.margin > 0 ? in : out) = m;
  }
  return in;
}
}  // namespace

std::vector<FeasiblePath> feasible_paths(const Robot& r, const Vec5& x, const ManifoldArc& arc,
                                         const FeasibilityOptions& opt) {
  // Keep clear of the alignment roots themselves, where A is singular.
  const double eps = 1e-9, a = arc.psi_lo + eps, b = arc.psi_hi - eps;
  auto feas = [](const Sample& q) { return q.reach && q.margin > 0; };
  std::vector<Sample> coarse{sample(r, x, arc.elbow, a)};
  for (int k = 1; k <= opt.initial; ++k) {
    const Sample nb = sample(r, x, arc.elbow, a + (b - a) * k / opt.initial);
    refine(r, x, arc.elbow, coarse.back(), nb, 0, opt, coarse);
  }
  // Resolve every feasibility change into its boundary sample, and refine between
  // the boundary and its feasible neighbour too: near an alignment the last stretch
  // before a limit can hold most of the actuator motion (the compliance-only line).
  struct Tagged {
    Sample s;
    bool boundary;
  };
  std::vector<Tagged> s{{coarse[0], false}};
  for (size_t k = 1; k < coarse.size(); ++k) {
    const Sample &p = coarse[k - 1], &q = coarse[k];
    if (feas(p) != feas(q)) {
      const Sample bnd = boundary(r, x, arc.elbow, feas(p) ? p : q, feas(p) ? q : p);
      std::vector<Sample> mid;
      if (feas(p)) {
        refine(r, x, arc.elbow, p, bnd, 0, opt, mid);
        mid.pop_back();
        for (const auto& m : mid) s.push_back({m, false});
        s.push_back({bnd, true});
        s.push_back({q, false});
      } else {
        s.push_back({bnd, true});
        refine(r, x, arc.elbow, bnd, q, 0, opt, mid);
        for (const auto& m : mid) s.push_back({m, false});
      }
    } else {
      s.push_back({q, false});
    }
  }
  const bool closed = arc.case_lo < 0;  // a whole circle: wraps onto itself
  std::vector<FeasiblePath> paths;
  std::vector<std::vector<const Sample*>> members;
  for (size_t k = 0; k < s.size(); ++k) {
    if (!feas(s[k].s)) continue;
    if (k == 0 || !feas(s[k - 1].s)) {
      FeasiblePath p;
      p.elbow = arc.elbow;
      p.manifold = arc.id;
      p.psi_lo = s[k].s.psi;
      p.q_lo = s[k].s.q;
      if (s[k].boundary) p.sat_lo = {s[k].s.var, s[k].s.upper};
      paths.push_back(p);
      members.emplace_back();
    }
    FeasiblePath& p = paths.back();
    p.psi_hi = s[k].s.psi;
    p.q_hi = s[k].s.q;
    p.sat_hi = s[k].boundary ? Saturation{s[k].s.var, s[k].s.upper} : Saturation{};
    if (!s[k].boundary) members.back().push_back(&s[k].s);
  }
  if (closed && paths.size() >= 2 && paths.front().sat_lo.var < 0 && paths.back().sat_hi.var < 0) {
    // Join the piece through psi = -pi/pi to the first one.
    paths.front().psi_lo = paths.back().psi_lo - 2 * M_PI;
    paths.front().q_lo = paths.back().q_lo;
    paths.front().sat_lo = paths.back().sat_lo;
    members.front().insert(members.front().begin(), members.back().begin(), members.back().end());
    paths.pop_back();
    members.pop_back();
  }
  for (size_t i = 0; i < paths.size(); ++i) {
    FeasiblePath& p = paths[i];
    const double pm = 0.5 * (p.psi_lo + p.psi_hi);
    p.q_mid = self_motion_config(r, x, pm, arc.elbow).value_or(p.q_lo);
    if (opt.keep_samples <= 0) continue;
    // Hand each path its interior samples, thinned evenly by actuator arc length.
    const auto& in = members[i];
    if (in.empty()) {
      p.samples.push_back(p.q_mid);
      continue;
    }
    std::vector<double> arcl(in.size(), 0.0);
    for (size_t k = 1; k < in.size(); ++k) arcl[k] = arcl[k - 1] + actuator_distance(r, in[k]->q, in[k - 1]->q);
    const int n = std::min<int>(opt.keep_samples, static_cast<int>(in.size()));
    size_t j = 0;
    for (int k = 0; k < n; ++k) {
      const double target = n == 1 ? 0.5 * arcl.back() : arcl.back() * k / (n - 1);
      while (j + 1 < in.size() && arcl[j] < target) ++j;
      if (p.samples.empty() || actuator_distance(r, p.samples.back(), in[j]->q) > 0) p.samples.push_back(in[j]->q);
    }
  }
  return paths;
}

std::vector<FeasiblePath> feasible_paths(const Robot& r, const Vec5& x, ManifoldRegistry& reg,
                                         const FeasibilityOptions& opt) {
  std::vector<FeasiblePath> all;
  for (int e = 0; e < 2; ++e)
    for (const auto& arc : manifold_arcs(r, x, e, reg)) {
      auto p = feasible_paths(r, x, arc, opt);
      all.insert(all.end(), p.begin(), p.end());
    }
  return all;
}

double psi_gap(double p, double lo, double hi) {
  const double mid = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  return std::max(0.0, std::abs(wrap_pi(p - mid)) - half);
}

int locate_on_paths(const Robot& r, const std::vector<ManifoldArc>& arcs, const std::vector<FeasiblePath>& paths,
                    const Vec6& q) {
  if (!(limit_margin(r, q) > -1e-7)) return -1;
  const int e = elbow_of(q);
  const double p = psi_of(q);
  int man = -1;
  for (const auto& a : arcs)
    if (a.elbow == e && psi_gap(p, a.psi_lo, a.psi_hi) == 0) man = a.id;
  int best = -1;
  double bg = 1e-4;
  for (size_t k = 0; k < paths.size(); ++k) {
    if (paths[k].elbow != e || paths[k].manifold != man) continue;
    const double g = psi_gap(p, paths[k].psi_lo, paths[k].psi_hi);
    if (g < bg) {
      bg = g;
      best = static_cast<int>(k);
    }
  }
  return best;
}

}  // namespace vsaplan
