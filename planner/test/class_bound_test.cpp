// Tests of the class lower bound (class_bound.hpp, REPORT_FORMAT.md "The lower
// bound used for culling"): the covering radius holds on a dense check, the bound
// grows with the level and stays below a cost known from a feasible path, mirror
// classes get the same bound, the cap keeps it a bound, and its cheapest sample
// sequence lies on the class's sets.
#include <gtest/gtest.h>

#include <cmath>

#include "vsaplan/class_bound.hpp"
#include "vsaplan/class_optimizer.hpp"

#include "test_tasks.hpp"

using namespace vsaplan;
using vsaplan::test::crank;

namespace {

struct Built {
  Robot r;
  Task task = crank(2);
  Analysis a;
  Roadmap rm;
};

const Built& gamma2() {
  static Built b = [] {
    Built x;
    x.a = analyze(x.r, x.task);
    x.rm = build_roadmap(x.r, x.task, x.a);
    return x;
  }();
  return b;
}

double wrapped_distance(const Vec6& a, const Vec6& b) {
  Vec6 d = a - b;
  for (int j = 0; j < 3; ++j) d[j] = wrap_pi(d[j]);
  return d.norm();
}

}  // namespace

TEST(CoverCurve, EveryPointOfTheCurveIsWithinTheCoveringRadiusOfASample) {
  const Robot r;
  const Task task = crank(2);
  const Vec5 x = task.x(0.3);
  // A self-motion of the crank at t = 0.3, on a stretch where it is defined.
  auto config = [&](double psi, Vec6* q) {
    const auto qq = self_motion_config(r, x, psi, kElbowUp);
    if (qq) *q = *qq;
    return qq.has_value() && qq->tail<3>().minCoeff() > 0;
  };
  double a = 1.2, b = 1.9;
  for (double eps : {0.02, 0.006, 0.002}) {
    const CoverSet cs = cover_curve(r, config, a, b, eps);
    ASSERT_FALSE(cs.phi.empty());
    EXPECT_LE(cs.eps, eps * (1 + 1e-12));
    EXPECT_GT(cs.eps, 0.2 * eps);  // not needlessly dense
    double worst = 0;
    for (int k = 0; k <= 20000; ++k) {
      Vec6 q;
      ASSERT_TRUE(config(a + (b - a) * k / 20000, &q));
      Vec6 p = actuator(r, q);
      double best = INFINITY;
      for (const auto& s : cs.phi) best = std::min(best, wrapped_distance(p, s));
      worst = std::max(worst, best);
    }
    EXPECT_LE(worst, cs.eps) << "eps " << eps;
  }
}

TEST(ClassBound, GrowsWithTheLevelStaysBelowTheOptimumAndIsMirrored) {
  const Built& b = gamma2();
  const RouteGeometry g(b.r, b.task, b.a, b.rm);
  const ClassBounds cb(g);
  // The gamma = 2 optimum, 7.90714 (discretised; its path's true cost 7.9078), is
  // in one class per elbow: every bound of every class is at most the true cost of
  // the optimum's class, and at least one class per elbow has a bound below it.
  std::vector<std::vector<double>> by_level;
  for (int level = 0; level < static_cast<int>(bound_levels().size()); ++level) {
    std::vector<double> v;
    for (const auto& ro : b.rm.routes)
      if (ro.cyclic) v.push_back(cb.bound(ro, Boundary::kPeriodic, level).value);
    by_level.push_back(v);
  }
  const size_t n = by_level[0].size();
  ASSERT_EQ(n, 10u);
  for (size_t i = 0; i < n; ++i)
    for (size_t l = 1; l < by_level.size(); ++l) EXPECT_GE(by_level[l][i], 0.97 * by_level[l - 1][i]) << i;
  for (int e = 0; e < 2; ++e) {
    double lowest = INFINITY;
    size_t k = 0;
    for (const auto& ro : b.rm.routes)
      if (ro.cyclic) {
        if (ro.elbow == e) lowest = std::min(lowest, by_level.back()[k]);
        ++k;
      }
    EXPECT_LT(lowest, 7.9078) << elbow_name(e);
    EXPECT_GT(lowest, 0.85 * 7.9078) << elbow_name(e);  // the finest level is tight
  }
  // Mirror symmetry: the multiset of bounds is the same on both elbows.
  for (const auto& v : by_level) {
    std::vector<double> up, down;
    size_t k = 0;
    for (const auto& ro : b.rm.routes)
      if (ro.cyclic) (ro.elbow == kElbowUp ? up : down).push_back(v[k++]);
    std::sort(up.begin(), up.end());
    std::sort(down.begin(), down.end());
    ASSERT_EQ(up.size(), down.size());
    for (size_t i = 0; i < up.size(); ++i) EXPECT_NEAR(up[i], down[i], 1e-6 * std::max(1.0, up[i]));
  }
}

TEST(ClassBound, CapKeepsItABoundAndTheSequenceIsOnTheClassSets) {
  const Built& b = gamma2();
  const RouteGeometry g(b.r, b.task, b.a, b.rm);
  const ClassBounds cb(g);
  for (const auto& ro : b.rm.routes) {
    if (!ro.cyclic) continue;
    const ClassBound full = cb.bound(ro, Boundary::kPeriodic, 1);
    for (double cap : {0.5 * full.value, 2 * full.value}) {
      const ClassBound capped = cb.bound(ro, Boundary::kPeriodic, 1, cap);
      EXPECT_LE(capped.value, std::min(full.value, cap) * (1 + 1e-12) + 1e-12);
      if (cap > full.value) {
        EXPECT_NEAR(capped.value, full.value, 1e-9 * full.value);
      }
    }
    // The cheapest sequence: on the task at its instants, on the route's path there.
    ASSERT_EQ(full.t.size(), full.q.size());
    ASSERT_GE(full.t.size(), 20u);
    for (size_t k = 0; k < full.t.size(); ++k) {
      EXPECT_LT((forward(b.r, full.q[k]) - b.task.x(full.t[k])).norm(), 1e-9);
      bool on_line = false;
      for (const auto& cv : b.a.coregular) on_line |= cv.t == full.t[k];
      if (!on_line) {
        EXPECT_TRUE(g.on_route(ro, full.t[k], full.q[k])) << "t " << full.t[k];
      }
    }
  }
}
