// Tests of the solution-space analysis (PLANNER.md 4.1-4.4) against brute force:
// alignment roots against dense sampling, coregular values against a dense scan
// of the condition's sign, the compliance-only line against f(q) = x(t*), the
// singularity against the rank of J, and the mirror symmetry of the crank.
#include <gtest/gtest.h>

#include <set>

#include "vsaplan/analysis.hpp"

#include "test_tasks.hpp"

using namespace vsaplan;
using vsaplan::test::crank;

TEST(TwistAlignment, RootsMatchDenseSampling) {
  Robot r;
  for (double gamma : {2.0, 10.0})
    for (double t : {0.0, 0.13, 0.37, 0.5, 0.81}) {
      const Task task = crank(gamma);
      const Vec5 x = task.x(t);
      for (int e = 0; e < 2; ++e) {
        const auto roots = alignment_roots(r, x, e);
        // Brute force: 200k samples of the pairwise cross products, every pair.
        std::vector<std::pair<int, double>> brute;
        const int N = 200000;
        for (int i = 0; i < 3; ++i)
          for (int j = i + 1; j < 3; ++j) {
            double prev = alignment_function(r, x, e, i, j, -M_PI);
            for (int k = 1; k <= N; ++k) {
              const double psi = -M_PI + 2 * M_PI * k / N;
              const double v = alignment_function(r, x, e, i, j, psi);
              if ((v < 0) != (prev < 0)) brute.push_back({3 * i + j, psi});
              prev = v;
            }
          }
        ASSERT_EQ(roots.size(), brute.size()) << "gamma " << gamma << " t " << t << " elbow " << e;
        for (const auto& b : brute) {
          bool found = false;
          for (const auto& rt : roots)
            found |= (3 * rt.cas.i + rt.cas.j == b.first) && std::abs(wrap_pi(rt.psi - b.second)) < 2 * M_PI / N;
          EXPECT_TRUE(found) << "brute root at psi " << b.second;
        }
        // The twists really are parallel there, with the reported alpha.
        for (const auto& rt : roots) {
          const Mat23 tw = twists(r, *ik_psi(r, x.head<2>(), rt.psi, e));
          EXPECT_LT((tw.col(rt.cas.j) - rt.alpha * tw.col(rt.cas.i)).norm(), 1e-10);
        }
      }
    }
}

TEST(TwistAlignment, CrankHasFourOpenManifoldsPerBranch) {
  Robot r;
  ManifoldRegistry reg;
  for (int e = 0; e < 2; ++e) {
    const auto arcs = manifold_arcs(r, crank(2).x(0), e, reg);
    EXPECT_EQ(arcs.size(), 4u);
    const auto roots = alignment_roots(r, crank(2).x(0), e);
    std::set<int> cases;
    for (const auto& rt : roots) cases.insert(rt.cas.index());
    // t2||t3 and t1||t3, each with alpha > 0 and alpha < 0 (PLANNER.md 4.2).
    EXPECT_EQ(cases, (std::set<int>{AlignmentCase{0, 2, 1}.index(), AlignmentCase{0, 2, -1}.index(),
                                    AlignmentCase{1, 2, 1}.index(), AlignmentCase{1, 2, -1}.index()}));
  }
  EXPECT_EQ(reg.size(), 8);
}

TEST(TwistAlignment, ManifoldIdsAreStableOverTheTask) {
  Robot r;
  for (double gamma : {2.0, 10.0}) {
    ManifoldRegistry reg;
    for (int k = 0; k <= 100; ++k)
      for (int e = 0; e < 2; ++e) manifold_arcs(r, crank(gamma).x(k / 100.0), e, reg);
    EXPECT_EQ(reg.size(), 8) << "a manifold appeared that t=0 did not have";
  }
}

TEST(Feasibility, IntervalsMatchDenseSampling) {
  Robot r;
  for (double gamma : {2.0, 10.0})
    for (double t : {0.0, 0.25, 0.55, 0.9}) {
      ManifoldRegistry reg;
      const Vec5 x = crank(gamma).x(t);
      const auto paths = feasible_paths(r, x, reg);
      for (const auto& p : paths) {
        EXPECT_LT(std::abs(limit_margin(r, p.q_lo)), 1e-8);
        EXPECT_LT(std::abs(limit_margin(r, p.q_hi)), 1e-8);
        EXPECT_GT(limit_margin(r, p.q_mid), 0);
        EXPECT_GE(p.sat_lo.var, 0);
        EXPECT_LT((forward(r, p.q_lo) - x).norm(), 1e-9);
      }
      const int N = 100000;
      for (int e = 0; e < 2; ++e)
        for (int k = 0; k < N; ++k) {
          const double psi = -M_PI + 2 * M_PI * (k + 0.5) / N;
          const auto q = self_motion_config(r, x, psi, e);
          const bool feas = q && limit_margin(r, *q) > 1e-9;
          bool inside = false;
          for (const auto& p : paths)
            inside |= p.elbow == e && (std::abs(wrap_pi(psi - 0.5 * (p.psi_lo + p.psi_hi))) < 0.5 * (p.psi_hi - p.psi_lo) + 1e-9);
          if (feas) {
            EXPECT_TRUE(inside) << "feasible psi " << psi << " not in any path, t " << t;
          }
        }
    }
}

class Coregular : public ::testing::TestWithParam<double> {};

TEST_P(Coregular, MatchDenseScanAndSatisfyTheTask) {
  Robot r;
  const Task task = crank(GetParam());
  ManifoldRegistry reg;
  const auto curves = alignment_curves(r, task, 1000);
  const auto cvs = coregular_values(r, task, curves, reg);
  // Dense independent scan: re-find the alignment from scratch at each t (no tracking).
  int brute = 0;
  const int N = 5000;
  for (int e = 0; e < 2; ++e)
    for (int ci = 0; ci < 6; ++ci) {
      const AlignmentCase c = AlignmentCase::from_index(ci);
      double prev = NAN;
      double psi = 0;
      bool have = false;
      for (int k = 0; k <= N; ++k) {
        const double t = static_cast<double>(k) / N;
        const auto roots = alignment_roots(r, task.x(t), e, 240);
        double h = NAN;
        int count = 0;
        for (const auto& rt : roots)
          if (rt.cas.index() == ci) {
            if (have && std::abs(wrap_pi(rt.psi - psi)) > 0.3) continue;
            psi = rt.psi;
            h = coregular_condition(r, task, e, c, t, rt.psi);
            ++count;
          }
        if (count == 0) continue;
        have = true;
        if (std::isfinite(prev) && (h < 0) != (prev < 0)) ++brute;
        prev = h;
      }
    }
  EXPECT_EQ(static_cast<int>(cvs.size()), brute);
  for (const auto& c : cvs) {
    EXPECT_LT(c.residual, 1e-10);
    const Vec5 x = task.x(c.t);
    // The whole compliance-only line realises the task at t*.
    for (int k = 0; k <= 20; ++k) {
      const double s = c.s_lo + (c.s_hi - c.s_lo) * k / 20.0;
      EXPECT_LT((forward(r, c.q_at(s)) - x).norm(), 1e-10) << c.cas.name() << " t* " << c.t << " s " << s;
    }
    // The singular point drops the rank of J, and it is where the self-motion crosses.
    const Eigen::JacobiSVD<Mat56> svd(jacobian(r, c.q_sing));
    EXPECT_LT(svd.singularValues()[4] / svd.singularValues()[0], 1e-9);
    // qc(psi* + d) = regular part + (pole ~ residual / d): the mean of both sides
    // cancels the pole and leaves the crossing point to O(d^2).
    const double d = 1e-5;
    const Vec6 qa = *self_motion_config(r, x, c.psi + d, c.elbow), qb = *self_motion_config(r, x, c.psi - d, c.elbow);
    Vec6 mean = 0.5 * (qa + qb);
    for (int m = 0; m < 3; ++m)
      mean[m] = c.q_sing[m] + 0.5 * (wrap_pi(qa[m] - c.q_sing[m]) + wrap_pi(qb[m] - c.q_sing[m]));
    EXPECT_LT((mean - c.q_sing).norm(), 1e-6) << c.cas.name() << " t* " << c.t;
    // Away from the crossing the line is regular.
    const Eigen::JacobiSVD<Mat56> off(jacobian(r, c.q_at(c.s_sing + 0.2)));
    EXPECT_GT(off.singularValues()[4] / off.singularValues()[0], 1e-4);
  }
}

TEST_P(Coregular, MirrorSymmetryMapsElbowUpOntoDown) {
  // y -> -y with t -> 1-t maps the crank onto itself and elbow-up onto elbow-down.
  Robot r;
  const Task task = crank(GetParam());
  ManifoldRegistry reg;
  const auto cvs = coregular_values(r, task, alignment_curves(r, task, 1000), reg);
  for (const auto& c : cvs) {
    bool found = false;
    for (const auto& m : cvs)
      found |= m.elbow != c.elbow && m.cas.index() == c.cas.index() && std::abs(m.t - (1 - c.t)) < 1e-9 &&
               std::abs(wrap_pi(m.psi + c.psi)) < 1e-7 && m.singularity_feasible == c.singularity_feasible;
    EXPECT_TRUE(found) << c.cas.name() << " at t " << c.t << " has no mirror image";
  }
}

INSTANTIATE_TEST_SUITE_P(ReferenceTasks, Coregular, ::testing::Values(2.0, 10.0));

TEST(Analysis, ReferenceTaskFigures) {
  // The figures the analysis reports (analysis_summary, README.md), checked for internal consistency:
  // each coregular value separates two distinct neighbouring manifolds.
  Robot r;
  for (double gamma : {2.0, 10.0}) {
    const Analysis a = analyze(r, crank(gamma));
    EXPECT_EQ(a.registry.size(), 8);
    EXPECT_EQ(a.curves.size(), 8u);
    for (const auto& c : a.coregular) {
      EXPECT_GE(c.manifold_lo, 0);
      EXPECT_GE(c.manifold_hi, 0);
      EXPECT_NE(c.manifold_lo, c.manifold_hi);
    }
    EXPECT_EQ(a.feasible_t0.size(), a.feasible_t1.size());
  }
}
