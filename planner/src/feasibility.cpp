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
  std::vector<Sample> s{sample(r, x, arc.elbow, a)};
  for (int k = 1; k <= opt.initial; ++k) {
    const Sample nb = sample(r, x, arc.elbow, a + (b - a) * k / opt.initial);
    refine(r, x, arc.elbow, s.back(), nb, 0, opt, s);
  }
  const bool closed = arc.case_lo < 0;  // a whole circle: wraps onto itself
  std::vector<FeasiblePath> paths;
  auto feas = [](const Sample& q) { return q.reach && q.margin > 0; };
  FeasiblePath cur;
  bool open = false;
  auto start = [&](const Sample& in, const Sample* out) {
    cur = FeasiblePath();
    cur.elbow = arc.elbow;
    cur.manifold = arc.id;
    const Sample e = out ? boundary(r, x, arc.elbow, in, *out) : in;
    cur.psi_lo = e.psi;
    cur.q_lo = e.q;
    if (out) cur.sat_lo = {e.var, e.upper};
    open = true;
  };
  auto finish = [&](const Sample& in, const Sample* out) {
    const Sample e = out ? boundary(r, x, arc.elbow, in, *out) : in;
    cur.psi_hi = e.psi;
    cur.q_hi = e.q;
    if (out) cur.sat_hi = {e.var, e.upper};
    paths.push_back(cur);
    open = false;
  };
  if (feas(s[0])) start(s[0], nullptr);
  for (size_t k = 1; k < s.size(); ++k) {
    const bool f0 = feas(s[k - 1]), f1 = feas(s[k]);
    if (!f0 && f1) start(s[k], &s[k - 1]);
    if (f0 && !f1) finish(s[k - 1], &s[k]);
  }
  if (open) finish(s.back(), nullptr);
  if (closed && paths.size() >= 2 && paths.front().sat_lo.var < 0 && paths.back().sat_hi.var < 0) {
    // Join the piece through psi = -pi/pi to the first one.
    paths.front().psi_lo = paths.back().psi_lo - 2 * M_PI;
    paths.front().q_lo = paths.back().q_lo;
    paths.front().sat_lo = paths.back().sat_lo;
    paths.pop_back();
  }
  for (auto& p : paths) {
    const double pm = 0.5 * (p.psi_lo + p.psi_hi);
    p.q_mid = self_motion_config(r, x, pm, arc.elbow).value_or(p.q_lo);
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

}  // namespace vsaplan
