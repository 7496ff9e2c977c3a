// Tests of the DP certificate (certificate.hpp, PLANNER.md section 5): its own
// coregular search against the condition and the crank's mirror symmetry, the path
// it returns (on f(q) = x(t), inside the limits, closed, cost recomputed), pruned
// search against exhaustive search, convergence across resolutions, the mirror
// symmetry of the per-elbow optimum, and a static task whose optimum is 0.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>

#include "vsaplan/certificate.hpp"
#include "vsaplan/self_motion.hpp"

#include "test_tasks.hpp"

using namespace vsaplan;
using vsaplan::test::crank;

namespace {

CertificateOptions coarse(int nt = 50) {
  CertificateOptions o;
  o.nt = nt;
  o.dphi = 2.0 / nt;
  return o;
}

// One certificate run per (gamma, nt), shared by the tests.
const CertificateResult& cached(double gamma, int nt) {
  static std::map<std::pair<double, int>, CertificateResult> cache;
  auto it = cache.find({gamma, nt});
  if (it == cache.end()) it = cache.emplace(std::make_pair(gamma, nt), certify(Robot{}, crank(gamma), coarse(nt))).first;
  return it->second;
}

}  // namespace

TEST(CertificateCoregular, SatisfiesTheConditionAndIsMirrored) {
  const Robot r;
  for (double gamma : {2.0, 10.0}) {
    const Task task = crank(gamma);
    std::vector<CertificateCoregular> by[2];
    for (int e = 0; e < 2; ++e) {
      by[e] = certificate_coregular(r, task, e);
      EXPECT_GE(by[e].size(), 4u) << "gamma " << gamma;
      for (const auto& c : by[e]) {
        const Vec5 x = task.x(c.t);
        const auto qp = ik_psi(r, x.head<2>(), c.psi, e);
        ASSERT_TRUE(qp.has_value());
        const Mat23 tw = twists(r, *qp);
        // Aligned twists, t_j = alpha t_i ...
        EXPECT_LT((tw.col(c.j) - c.alpha * tw.col(c.i)).norm(), 1e-9);
        // ... and the 2R condition r_i^T C_x r_k = 0 (levers are rot(-90) of twists).
        const Vec2 ri(tw(1, c.i), -tw(0, c.i)), rk(tw(1, c.k), -tw(0, c.k));
        EXPECT_LT(std::abs(ri.dot(task.C(c.t) * rk)), 1e-10) << "t " << c.t;
        if (c.line_feasible) {
          EXPECT_LT(c.s_lo, c.s_hi);
        }
      }
    }
    // Mirror y -> -y, t -> 1 - t maps elbow up onto elbow down.
    ASSERT_EQ(by[0].size(), by[1].size());
    for (const auto& u : by[0]) {
      bool found = false;
      for (const auto& d : by[1]) found |= std::abs(d.t - (1 - u.t)) < 1e-9 && d.i == u.i && d.j == u.j;
      EXPECT_TRUE(found) << "no mirror of up instant " << u.t;
    }
  }
}

TEST(Certificate, PathIsOnTheTaskInsideLimitsClosedAndCostConsistent) {
  const Robot r;
  const Task task = crank(2);
  const auto& res = cached(2, 50);
  ASSERT_TRUE(res.found);
  for (const auto& p : res.per_elbow) {
    ASSERT_TRUE(p.found) << elbow_name(p.elbow);
    ASSERT_EQ(p.t.size(), p.q.size());
    ASSERT_GE(p.t.size(), 51u);
    EXPECT_EQ(p.t.front(), 0.0);
    EXPECT_EQ(p.t.back(), 1.0);
    for (size_t m = 0; m < p.q.size(); ++m) {
      EXPECT_LT((forward(r, p.q[m]) - task.x(p.t[m])).norm(), 1e-8) << "slice " << m;
      EXPECT_GT(limit_margin(r, p.q[m]), 0.0) << "slice " << m;
      EXPECT_EQ(elbow_of(p.q[m]), p.elbow);
      if (m > 0) {
        EXPECT_GT(p.t[m], p.t[m - 1]);
      }
    }
    EXPECT_EQ(p.q.front(), p.q.back());  // periodic: the same sample
    EXPECT_NEAR(certificate_path_cost(r, p.t, p.q), p.cost, 1e-9 * p.cost);
    EXPECT_NEAR(p.value, p.cost, 0.02 * p.cost);  // polyline chord error only
    // Every coregular instant of the branch is a slice.
    for (const auto& c : res.coregular)
      if (c.elbow == p.elbow) {
        bool on_grid = false;
        for (double t : p.t) on_grid |= std::abs(t - c.t) < 1e-15;
        EXPECT_TRUE(on_grid) << "coregular instant " << c.t << " is not a slice";
      }
  }
  EXPECT_EQ(res.cost, std::min(res.per_elbow[0].cost, res.per_elbow[1].cost));
}

TEST(Certificate, ElbowsHaveTheSameOptimumByMirrorSymmetry) {
  for (double gamma : {2.0, 10.0}) {
    const auto& res = cached(gamma, 50);
    ASSERT_TRUE(res.per_elbow[0].found && res.per_elbow[1].found);
    EXPECT_NEAR(res.per_elbow[0].cost, res.per_elbow[1].cost, 5e-3 * res.cost) << "gamma " << gamma;
    // Mirror: qp -> -qp with t -> 1 - t, so the windings agree (up to sign conventions).
    for (int j = 0; j < 3; ++j) EXPECT_EQ(std::abs(res.per_elbow[0].winding[j]), std::abs(res.per_elbow[1].winding[j]));
    // ... and the instants where the optimum crosses a compliance-only line mirror.
    std::vector<double> cross[2];
    for (int e = 0; e < 2; ++e) {
      const auto& p = res.per_elbow[e];
      ASSERT_EQ(p.manifold.size(), p.t.size());
      for (size_t m = 0; m < p.t.size(); ++m)
        if (p.manifold[m].find("line") != std::string::npos) cross[e].push_back(e == 0 ? p.t[m] : 1 - p.t[m]);
      std::sort(cross[e].begin(), cross[e].end());
    }
    ASSERT_EQ(cross[0].size(), cross[1].size()) << "gamma " << gamma;
    for (size_t m = 0; m < cross[0].size(); ++m) EXPECT_NEAR(cross[0][m], cross[1][m], 1e-9);
    // gamma 10: the hand turns with the crank through all four manifolds; gamma 2:
    // the optimum stays on one manifold.
    EXPECT_EQ(cross[0].size(), gamma == 10 ? 4u : 0u);
  }
}

TEST(Certificate, PrunedSearchFindsTheExhaustiveOptimum) {
  CertificateOptions o = coarse(25);
  o.elbow = kElbowUp;
  const auto pruned = certify(Robot{}, crank(2), o);
  o.exhaustive = true;
  const auto all = certify(Robot{}, crank(2), o);
  ASSERT_TRUE(pruned.found && all.found);
  EXPECT_NEAR(pruned.value, all.value, 1e-9 * all.value);
  EXPECT_LE(pruned.per_elbow[kElbowUp].starts_tried, all.per_elbow[kElbowUp].starts_tried);
  EXPECT_FALSE(pruned.per_elbow[kElbowDown].found);  // not searched
}

TEST(Certificate, ValueConvergesAcrossResolutions) {
  CertificateOptions base;
  base.elbow = kElbowDown;
  const auto res = certify_resolutions(Robot{}, crank(2), certificate_resolutions(base, 40));
  ASSERT_EQ(res.size(), 3u);
  for (const auto& r : res) ASSERT_TRUE(r.found);
  EXPECT_EQ(res[0].nt, 40);
  EXPECT_EQ(res[2].nt, 160);
  EXPECT_DOUBLE_EQ(res[2].dphi * res[2].nt, res[0].dphi * res[0].nt);  // dphi proportional to dt
  const double d1 = std::abs(res[1].cost - res[0].cost), d2 = std::abs(res[2].cost - res[1].cost);
  EXPECT_LT(d2, d1 + 1e-3 * res[2].cost);
  EXPECT_LT(d2, 5e-3 * res[2].cost);
  EXPECT_GT(res[2].nodes, res[0].nodes);
}

TEST(Certificate, StaticTaskCostsNothing) {
  // x(t) constant: staying put is optimal and costs exactly nothing.
  const Task crank_task = crank(2);
  const Vec5 x0 = crank_task.x(0.1);
  const std::vector<double> ts{0.0, 0.3, 0.6};
  const std::vector<Vec2> xp(3, x0.head<2>());
  const std::vector<Vec3> c(3, x0.tail<3>());
  const Task still = Task::samples(ts, xp, c);
  CertificateOptions o = coarse(20);
  const auto res = certify(Robot{}, still, o);
  ASSERT_TRUE(res.found);
  EXPECT_LT(res.cost, 1e-9);
  EXPECT_EQ(res.winding, (std::array<int, 3>{{0, 0, 0}}));
}

TEST(Certificate, FreeAndFixedBoundaries) {
  const Robot r;
  const auto& per = cached(2, 50);
  CertificateOptions o = coarse(50);
  o.elbow = kElbowUp;
  o.boundary = Boundary::kFree;
  const auto fr = certify(r, crank(2), o);
  ASSERT_TRUE(fr.found);
  EXPECT_LE(fr.value, per.per_elbow[kElbowUp].value + 1e-9);
  // Fixed at the periodic optimum's own start and end: the same problem again.
  o.boundary = Boundary::kFixed;
  o.q_start = o.q_end = per.per_elbow[kElbowUp].q.front();
  const auto fx = certify(r, crank(2), o);
  ASSERT_TRUE(fx.found);
  EXPECT_NEAR(fx.value, per.per_elbow[kElbowUp].value, 1e-9 * fx.value);
  EXPECT_EQ(fx.q.front(), per.per_elbow[kElbowUp].q.front());
}

TEST(Certificate, AngleLimitForbidsWinding) {
  // gamma = 10: the unconstrained optimum turns the hand joint once; with qp3
  const auto& free_joint = cached(10, 50);
  Robot r;
  r.q_lo[2] = -3.1;
  r.q_hi[2] = 3.1;
  // limited to (-3.1, 3.1) it cannot, and it costs more. That class needs a fast
  // passage, so the default speed bound is raised once for it (CertificatePath::vmax).
  const auto lim = certify(r, crank(10), coarse(50));
  ASSERT_TRUE(lim.found);
  EXPECT_EQ(lim.winding, (std::array<int, 3>{{0, 0, 0}}));
  EXPECT_GT(lim.cost, free_joint.cost);
  for (const auto& q : lim.q) {
    EXPECT_GT(limit_margin(r, q), 0.0);
    EXPECT_LT(std::abs(q[2]), 3.1);
  }
}

TEST(Certificate, RejectsBadOptions) {
  CertificateOptions o = coarse(50);
  o.dphi = 0;
  EXPECT_THROW(certify(Robot{}, crank(2), o), std::invalid_argument);
  o = coarse(2);
  EXPECT_THROW(certify(Robot{}, crank(2), o), std::invalid_argument);
}
