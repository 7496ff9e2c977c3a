// A roadmap whose structure is known by construction: a joint limit that cuts a
// hole into one feasible strip of the solution surface over (t, psi), so that the
// strip splits in two around the hole and merges again after it (two joint-limit
// bifurcations, PLANNER.md 4.5-4.6).
//
// Why the limit is on a compliance and not on a joint angle: on an open manifold
// at a fixed instant every joint angle is strictly monotone in psi. The kinematic
// self-motion is qp' = n = (t2 x t3, t3 x t1, t1 x t2), psi' = n1 + n2 + n3 (twice
// the area of the triangle p0 p1 p2, nonzero off the 2R wrist singularity), so
// dqp_j/dpsi vanishes only where the other two twists are aligned, which bounds the
// open manifolds (the compliances diverge there). A limit qp_j <= L or >= L thus
// keeps a prefix or suffix of each manifold and can truncate a feasible path but
// never split one: no set of kinematic limits can cut a hole. The first test checks
// that monotonicity on the task used here. Compliances have interior extrema, so
// the hole is cut by raising the lower limit of qc3 just above its minimum.
//
// The task: crank centre (0.55, 0), radius 0.1, gamma 2, lambda2 0.1. Without the
// extra limit there is no coregular value and no event: two feasible paths per
// elbow, each its own cyclic class. On elbow up qc3 has a strict minimum inside
// one feasible strip (near t 0.6195, psi 1.068, qc3 0.881, every other variable
// far from its limits); elsewhere on the feasible set qc3 is clearly larger. By
// the mirror symmetry of the crank, elbow down has the same hole at 1 - t.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>

#include "vsaplan/boundary_tracker.hpp"
#include "vsaplan/roadmap.hpp"

using namespace vsaplan;

namespace {

Task hole_task() {
  CrankTask c;
  c.center = Vec2(0.55, 0.0);
  c.radius = 0.1;
  c.gamma = 2.0;
  c.lambda2 = 0.1;
  return Task::crank(c);
}

constexpr double kDelta = 0.003;  // the limit lies this far (actuator units) above the minimum

// Actuator coordinate of qc3 on elbow up, as limit_margin() measures it.
double phi3(const Robot& r, const Task& task, double t, double psi) {
  const auto q = self_motion_config(r, task.x(t), psi, kElbowUp);
  return std::log((*q)[5]) / r.vsa.xi;
}

template <class F>
double golden_min(F f, double a, double b, double* arg) {
  const double g = (std::sqrt(5.0) - 1) / 2;
  double c = b - g * (b - a), d = a + g * (b - a);
  for (int i = 0; i < 90; ++i) {
    if (f(c) < f(d)) b = d; else a = c;
    c = b - g * (b - a);
    d = a + g * (b - a);
  }
  *arg = (a + b) / 2;
  return f(*arg);
}

// The hole, measured independently of the planner: the minimum of qc3 and the
// t-extent of {phi3 < phi_min + kDelta} (min over psi at each t, edges bisected).
struct Hole {
  double t0 = 0, psi0 = 0, phi_min = 0, limit = 0, t_split = 0, t_merge = 0;
};

Hole measure_hole(const Robot& r, const Task& task) {
  Hole h;
  double psi = 0;
  auto min_over_psi = [&](double t) { return golden_min([&](double p) { return phi3(r, task, t, p); }, 0.7, 1.4, &psi); };
  h.phi_min = golden_min(min_over_psi, 0.55, 0.69, &h.t0);
  min_over_psi(h.t0);
  h.psi0 = psi;
  h.limit = h.phi_min + kDelta;
  auto edge = [&](double inside, double outside) {
    for (int i = 0; i < 60; ++i) {
      const double m = (inside + outside) / 2;
      (min_over_psi(m) < h.limit ? inside : outside) = m;
    }
    return (inside + outside) / 2;
  };
  h.t_split = edge(h.t0, h.t0 - 0.1);
  h.t_merge = edge(h.t0, h.t0 + 0.1);
  return h;
}

struct Case {
  Robot free, limited;
  Task task = hole_task();
  Hole hole;
  Analysis a_free, a_lim;
  Roadmap rm_free, rm_lim;
};

const Case& known() {
  static const Case c = [] {
    Case k;
    k.hole = measure_hole(k.free, k.task);
    k.limited.q_lo[5] = std::exp(k.limited.vsa.xi * k.hole.limit);
    RoadmapOptions o;
    o.slices = 100;
    k.a_free = analyze(k.free, k.task);
    k.a_lim = analyze(k.limited, k.task);
    k.rm_free = build_roadmap(k.free, k.task, k.a_free, o);
    k.rm_lim = build_roadmap(k.limited, k.task, k.a_lim, o);
    return k;
  }();
  return c;
}

std::vector<const RoadmapNode*> event_nodes(const Roadmap& rm, int elbow, int event) {
  std::vector<const RoadmapNode*> out;
  for (const auto& n : rm.nodes)
    if (n.elbow == elbow && n.event == event) out.push_back(&n);
  return out;
}

std::vector<int> events_of(const Roadmap& rm, int elbow) {
  std::set<int> ev;
  for (const auto& n : rm.nodes)
    if (n.elbow == elbow && n.event >= 0) ev.insert(n.event);
  std::vector<int> out(ev.begin(), ev.end());
  std::sort(out.begin(), out.end(), [&](int a, int b) { return event_nodes(rm, elbow, a)[0]->t < event_nodes(rm, elbow, b)[0]->t; });
  return out;
}

}  // namespace

TEST(KnownHole, JointAnglesAreMonotoneInPsiOnEveryFeasiblePath) {
  // The reason no kinematic limit can split a feasible path (see the header).
  const Case& c = known();
  ManifoldRegistry reg = c.a_free.registry;
  int checked = 0;
  for (int it = 0; it < 50; ++it) {
    const Vec5 x = c.task.x(it / 50.0);
    for (const auto& p : feasible_paths(c.free, x, reg)) {
      int sign[3] = {0, 0, 0};
      for (int k = 0; k <= 40; ++k) {
        const auto q = self_motion_config(c.free, x, p.psi_lo + (p.psi_hi - p.psi_lo) * k / 40.0, p.elbow);
        ASSERT_TRUE(q.has_value());
        const Mat23 T = twists(c.free, q->head<3>());
        const double n[3] = {cross2(T.col(1), T.col(2)), cross2(T.col(2), T.col(0)), cross2(T.col(0), T.col(1))};
        for (int j = 0; j < 3; ++j) {
          const double d = n[j] / (n[0] + n[1] + n[2]);  // dqp_j / dpsi
          ASSERT_GT(std::abs(d), 1e-3);
          const int s = d > 0 ? 1 : -1;
          if (sign[j] == 0) sign[j] = s;
          EXPECT_EQ(sign[j], s) << "qp" << j + 1 << " turns inside a feasible path at t " << it / 50.0;
          ++checked;
        }
      }
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(KnownHole, TheLimitCutsOnlyASmallHoleInOneStrip) {
  const Case& c = known();
  const Hole& h = c.hole;
  // A strict interior minimum, every variable comfortably inside its limits there.
  const auto q0 = self_motion_config(c.free, c.task.x(h.t0), h.psi0, kElbowUp);
  ASSERT_TRUE(q0.has_value());
  EXPECT_GT(limit_margin(c.free, *q0), 0.3);
  EXPECT_NEAR(h.t0, 0.6195, 2e-3);
  EXPECT_NEAR(h.psi0, 1.068, 2e-3);
  EXPECT_LT(h.t_split, h.t0 - 5e-3);
  EXPECT_GT(h.t_merge, h.t0 + 5e-3);
  EXPECT_LT(h.t_merge - h.t_split, 0.03);
  // Away from the hole (and its mirror image on elbow down) the feasible set keeps
  // qc3 well above the new limit, so nothing else changes.
  int feasible = 0, below = 0;
  double away_min = 1e9;
  for (int e = 0; e < 2; ++e)
    for (int it = 0; it < 200; ++it)
      for (int ip = 0; ip < 720; ++ip) {
        const double t = it / 200.0, psi = -M_PI + 2 * M_PI * ip / 720;
        const auto q = self_motion_config(c.free, c.task.x(t), psi, e);
        if (!q || limit_margin(c.free, *q) < 0) continue;
        ++feasible;
        const double th = e == kElbowUp ? t : 1 - t, ps = e == kElbowUp ? psi : -psi;
        const double v = std::log((*q)[5]) / c.free.vsa.xi;
        if (std::abs(th - h.t0) < 0.04 && std::abs(wrap_pi(ps - h.psi0)) < 0.6) {
          if (v < h.limit) ++below;
          continue;
        }
        away_min = std::min(away_min, v);
      }
  EXPECT_GT(feasible, 10000);
  EXPECT_GT(below, 4);  // the hole is seen on the grid, on both elbows
  EXPECT_GT(away_min, h.limit + 0.05);
  std::printf("hole t [%.6f, %.6f] around t %.6f psi %.6f, qc3 min %.6f, limit %.6f; %d grid cells below, min elsewhere %.4f (limit %.4f)\n", h.t_split, h.t_merge, h.t0, h.psi0, std::exp(c.free.vsa.xi * h.phi_min), c.limited.q_lo[5], below, away_min, h.limit);
  // The feasible self-motion paths at t = 0 are the same with and without the limit.
  ASSERT_EQ(c.a_free.feasible_t0.size(), c.a_lim.feasible_t0.size());
  for (size_t i = 0; i < c.a_free.feasible_t0.size(); ++i) {
    EXPECT_TRUE(same_self_motion_path(c.a_free.feasible_t0[i], c.a_lim.feasible_t0[i]));
    EXPECT_NEAR(c.a_free.feasible_t0[i].psi_lo, c.a_lim.feasible_t0[i].psi_lo, 1e-9);
    EXPECT_NEAR(c.a_free.feasible_t0[i].psi_hi, c.a_lim.feasible_t0[i].psi_hi, 1e-9);
  }
  EXPECT_TRUE(c.a_free.coregular.empty());
  EXPECT_TRUE(c.a_lim.coregular.empty());
}

TEST(KnownHole, RoadmapSplitsAroundTheHoleAndMergesAfterIt) {
  const Case& c = known();
  const Hole& h = c.hole;
  // Without the limit: no event, every feasible path at t=0 its own cyclic class.
  for (const auto& n : c.rm_free.nodes)
    EXPECT_TRUE(n.kind == NodeKind::kStart || n.kind == NodeKind::kTerminal) << node_kind_name(n.kind);
  for (int e = 0; e < 2; ++e) {
    EXPECT_EQ(c.rm_free.route_count[e], 2);
    EXPECT_EQ(c.rm_free.cyclic_count[e], 2);
  }
  ASSERT_EQ(c.rm_lim.nodes.size(), c.rm_free.nodes.size() + 8);  // 2 events x 2 branches x 2 elbows

  for (int e = 0; e < 2; ++e) {
    SCOPED_TRACE(elbow_name(e));
    const double t_split = e == kElbowUp ? h.t_split : 1 - h.t_merge;
    const double t_merge = e == kElbowUp ? h.t_merge : 1 - h.t_split;
    const auto ev = events_of(c.rm_lim, e);
    ASSERT_EQ(ev.size(), 2u);
    const auto split = event_nodes(c.rm_lim, e, ev[0]), merge = event_nodes(c.rm_lim, e, ev[1]);
    ASSERT_EQ(split.size(), 2u);
    ASSERT_EQ(merge.size(), 2u);
    for (const auto* n : split) {
      EXPECT_EQ(n->kind, NodeKind::kJointLimit);
      EXPECT_NEAR(n->t, t_split, 1e-4);
    }
    for (const auto* n : merge) {
      EXPECT_EQ(n->kind, NodeKind::kJointLimit);
      EXPECT_NEAR(n->t, t_merge, 1e-4);
    }
    // Split 1 -> 2, merge 2 -> 1, the two sides of the hole in between, one manifold.
    EXPECT_EQ(split[0]->back_strip, split[1]->back_strip);
    EXPECT_NE(split[0]->fwd_strip, split[1]->fwd_strip);
    EXPECT_NE(merge[0]->back_strip, merge[1]->back_strip);
    EXPECT_EQ(merge[0]->fwd_strip, merge[1]->fwd_strip);
    EXPECT_EQ((std::set<int>{split[0]->fwd_strip, split[1]->fwd_strip}),
              (std::set<int>{merge[0]->back_strip, merge[1]->back_strip}));
    const int m = split[0]->back_manifold;
    for (const auto* n : {split[0], split[1], merge[0], merge[1]}) {
      EXPECT_EQ(n->back_manifold, m);
      EXPECT_EQ(n->fwd_manifold, m);
    }

    // Routes: the one through the holed strip becomes two, the others are unchanged.
    auto through = [&](const Roadmap& rm) {
      long k = 0;
      for (const auto& r : rm.routes)
        if (r.elbow == e && rm.nodes[r.nodes.front()].fwd_manifold == m) ++k;
      return k;
    };
    EXPECT_EQ(through(c.rm_free), 1);
    EXPECT_EQ(through(c.rm_lim), 2);
    EXPECT_EQ(c.rm_lim.route_count[e], c.rm_free.route_count[e] + 1);
    EXPECT_EQ(c.rm_lim.cyclic_count[e], c.rm_free.cyclic_count[e] + 1);
    std::set<int> sides;
    for (const auto& r : c.rm_lim.routes) {
      if (r.elbow != e || c.rm_lim.nodes[r.nodes.front()].fwd_manifold != m) continue;
      EXPECT_TRUE(r.cyclic);
      int on_split = 0;
      for (int id : r.nodes)
        for (const auto* n : split) on_split += id == n->id ? 1 : 0;
      EXPECT_EQ(on_split, 1) << "a route goes one side of the hole";
      for (int id : r.nodes)
        for (const auto* n : split)
          if (id == n->id) sides.insert(n->fwd_strip);
    }
    EXPECT_EQ(sides.size(), 2u);
    std::printf("elbow %s: split at t %.7f, merge at t %.7f (hole %.7f .. %.7f); routes %ld -> %ld, cyclic %ld -> %ld\n",
                elbow_name(e), split[0]->t, merge[0]->t, t_split, t_merge, c.rm_free.route_count[e],
                c.rm_lim.route_count[e], c.rm_free.cyclic_count[e], c.rm_lim.cyclic_count[e]);

    // The brute-force check: no joint path joins one side of the hole to the other.
    for (const auto* a : split)
      for (const auto* b : merge)
        EXPECT_EQ(nodes_joined_by_planning(c.limited, c.task, c.rm_lim, a->id, b->id), a->fwd_strip == b->back_strip)
            << a->id << " -> " << b->id;
  }
  for (const auto& ed : c.rm_lim.edges)
    EXPECT_TRUE(nodes_joined_by_planning(c.limited, c.task, c.rm_lim, ed.from, ed.to)) << "edge " << ed.from << " -> " << ed.to;
}

TEST(KnownHole, TrackerStartsMissTheInteriorHoleButItsEdgeEndsAtTheEvents) {
  // Spec 4.5 starts tracks only at the boundaries of the feasible paths at t=0,
  // t=1 and coregular values. Here those follow the outer edges of the strips
  // (qc1, qc2 at their lower limits) from t=0 to t=1; the hole's edge (qc3 at its
  // lower limit) is a closed curve that none of them meets, so the tracker sees no
  // termination with or without the limit, and its agreement with the sweep holds
  // trivially. Started on the hole's edge itself, the tracker finds the split and
  // merge: the edge folds back in t exactly there.
  const Case& c = known();
  const Hole& h = c.hole;
  for (const auto* a : {&c.a_free, &c.a_lim}) {
    const Robot& r = a == &c.a_free ? c.free : c.limited;
    const auto tracks = track_all_boundaries(r, c.task, *a);
    EXPECT_EQ(tracks.size(), 4 * a->feasible_t0.size());
    for (const auto& tr : tracks) {
      EXPECT_EQ(tr.end.kind, EndKind::kTaskEnd);
      EXPECT_LT(tr.max_residual, 1e-7);
    }
    EXPECT_TRUE(merge_terminations(r, tracks).empty());
  }
  // A configuration on the hole's edge at t0: qc3 at its new lower limit, psi above psi0.
  double lo = h.psi0, hi = h.psi0 + 0.3;
  for (int i = 0; i < 60; ++i) {
    const double m = (lo + hi) / 2;
    (phi3(c.free, c.task, h.t0, m) < h.limit ? lo : hi) = m;
  }
  const Vec6 q = *self_motion_config(c.limited, c.task.x(h.t0), hi, kElbowUp);
  EXPECT_NEAR(limit_margin(c.limited, q), 0, 1e-9);
  const Track fwd = track_boundary(c.limited, c.task, q, h.t0, +1, 5);
  const Track bwd = track_boundary(c.limited, c.task, q, h.t0, -1, 5);
  EXPECT_EQ(fwd.end.kind, EndKind::kJointLimit);
  EXPECT_EQ(bwd.end.kind, EndKind::kJointLimit);
  EXPECT_NEAR(fwd.end.t, h.t_merge, 1e-5);
  EXPECT_NEAR(bwd.end.t, h.t_split, 1e-5);
  std::printf("tracked hole edge from t %.6f: backwards %s at t %.7f, forwards %s at t %.7f\n", h.t0, end_kind_name(bwd.end.kind),
              bwd.end.t, end_kind_name(fwd.end.kind), fwd.end.t);
}
