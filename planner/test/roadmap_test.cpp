// Tests of the boundary-edge tracker, the roadmap and the baseline
// (PLANNER.md 4.5-4.6): agreement of the sweep with the tracker, the brute-force
// edge check by instantaneous planning, mirror symmetry, and a task whose
// structure is known by construction.
#include <gtest/gtest.h>

#include <algorithm>

#include <map>

#include "vsaplan/boundary_tracker.hpp"
#include "vsaplan/roadmap.hpp"

#include "test_tasks.hpp"

using namespace vsaplan;
using vsaplan::test::crank;

namespace {

struct Built {
  Analysis a;
  Roadmap rm;
  std::vector<Track> tracks;
};

const Built& built(double gamma) {
  static std::map<double, Built> cache;
  auto it = cache.find(gamma);
  if (it != cache.end()) return it->second;
  Robot r;
  Built b;
  b.a = analyze(r, crank(gamma));
  b.rm = build_roadmap(r, crank(gamma), b.a);
  b.tracks = track_all_boundaries(r, crank(gamma), b.a);
  return cache[gamma] = std::move(b);
}
}  // namespace

class ReferenceRoadmap : public ::testing::TestWithParam<double> {};

TEST_P(ReferenceRoadmap, EveryEdgeIsJoinedByAPlannedPathAndUnreachablePairsAreNot) {
  Robot r;
  const Built& b = built(GetParam());
  const Task task = crank(GetParam());
  ASSERT_FALSE(b.rm.edges.empty());
  for (const auto& e : b.rm.edges)
    EXPECT_TRUE(nodes_joined_by_planning(r, task, b.rm, e.from, e.to))
        << "edge " << e.from << " -> " << e.to << " at t " << b.rm.nodes[e.from].t << " .. " << b.rm.nodes[e.to].t;
  // Pairs the roadmap says no route joins: planning must not join them either.
  const int n = static_cast<int>(b.rm.nodes.size());
  std::vector<std::vector<char>> reach(n, std::vector<char>(n, 0));
  for (const auto& e : b.rm.edges) reach[e.from][e.to] = 1;
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i)
      if (reach[i][k])
        for (int j = 0; j < n; ++j) reach[i][j] |= reach[k][j];
  int tested = 0;
  for (int i = 0; i < n && tested < 25; ++i)
    for (int j = 0; j < n && tested < 25; ++j) {
      const auto &A = b.rm.nodes[i], &B = b.rm.nodes[j];
      if (reach[i][j] || A.elbow != B.elbow || !(B.t > A.t + 1e-3) || A.kind == NodeKind::kTerminal || B.kind == NodeKind::kStart)
        continue;
      ++tested;
      EXPECT_FALSE(nodes_joined_by_planning(r, task, b.rm, i, j)) << "non-edge " << i << " -> " << j;
    }
  EXPECT_GT(tested, 5);
}

TEST_P(ReferenceRoadmap, TrackerTerminationsAreRoadmapEvents) {
  Robot r;
  const Built& b = built(GetParam());
  const auto terms = merge_terminations(r, b.tracks);
  EXPECT_FALSE(terms.empty());
  EXPECT_TRUE(unexplained_terminations(b.rm, terms).empty());
  for (const auto& tr : b.tracks) EXPECT_LT(tr.max_residual, 1e-7) << "tracked edge drifted off f(q) = x(t)";
  // Every joint-limit or premature event of the sweep is also where a tracked edge ends.
  for (int i : untracked_events(b.rm, terms)) {
    ADD_FAILURE() << node_kind_name(b.rm.nodes[i].kind) << " at t " << b.rm.nodes[i].t << " where no tracked edge ends";
  }
  int events = 0;
  for (const auto& n : b.rm.nodes) events += n.kind == NodeKind::kJointLimit || n.kind == NodeKind::kPremature;
  EXPECT_GT(events, 0);
  EXPECT_TRUE(tracker_agreement(b.rm, terms).agrees());
  // The check can fail: a roadmap without one of its joint-limit events, or a
  // termination moved off every event, is caught.
  const auto jl = std::find_if(b.rm.nodes.begin(), b.rm.nodes.end(),
                               [](const RoadmapNode& n) { return n.kind == NodeKind::kJointLimit; });
  ASSERT_NE(jl, b.rm.nodes.end());
  Roadmap fewer = b.rm;
  fewer.nodes.clear();  // the roadmap without that event (all its branch nodes)
  for (const auto& n : b.rm.nodes)
    if (!(n.elbow == jl->elbow && std::abs(n.t - jl->t) < 1e-4)) fewer.nodes.push_back(n);
  EXPECT_FALSE(unexplained_terminations(fewer, terms).empty());
  auto moved = terms;
  moved[0].t += 0.01;
  EXPECT_FALSE(tracker_agreement(b.rm, moved).agrees());
}

TEST_P(ReferenceRoadmap, MirrorSymmetryGivesTheSameStructureOnBothElbows) {
  const Built& b = built(GetParam());
  EXPECT_EQ(b.rm.route_count[0], b.rm.route_count[1]);
  EXPECT_EQ(b.rm.cyclic_count[0], b.rm.cyclic_count[1]);
  EXPECT_GT(b.rm.cyclic_count[0], 0);
  // Events map t -> 1 - t onto the other elbow.
  for (const auto& n : b.rm.nodes) {
    if (n.event < 0) continue;
    bool found = false;
    for (const auto& m : b.rm.nodes) found |= m.elbow != n.elbow && m.event >= 0 && std::abs(m.t - (1 - n.t)) < 2e-6;
    EXPECT_TRUE(found) << node_kind_name(n.kind) << " at t " << n.t;
  }
  // Manifold numbers change only at feasible compliance-only lines.
  for (const auto& c : b.rm.id_changes) EXPECT_TRUE(c.at_coregular) << "id change at t " << c.t;
  // Each feasible singularity gives four branch nodes.
  int sing = 0;
  for (const auto& c : b.a.coregular) sing += c.singularity_feasible;
  int branches = 0;
  for (const auto& n : b.rm.nodes) branches += n.kind == NodeKind::kSingularity;
  EXPECT_EQ(branches, 4 * sing);
}

INSTANTIATE_TEST_SUITE_P(Crank, ReferenceRoadmap, ::testing::Values(2.0, 10.0));

TEST(Roadmap, ReferenceRouteCounts) {
  // The counts reported for the reference tasks (README.md, "Results on the
  // reference tasks"); a change here is a change of the planner's answer and must
  // be explained.
  EXPECT_EQ(built(2.0).rm.route_count[0], 9);
  EXPECT_EQ(built(2.0).rm.cyclic_count[0], 5);
  EXPECT_EQ(built(10.0).rm.route_count[0], 60);
  EXPECT_EQ(built(10.0).rm.cyclic_count[0], 30);
}

TEST(Roadmap, AnEventBetweenTwoUniformSlicesIsSweptAgainAtTheTrackersTerminations) {
  // A crank of the generalisation family (tests/planner/test_family.py, family17):
  // on elbow up a region bounded by qc1's limit is born at t = 0.09538 and merges
  // into its neighbour at 0.09550, inside one slice spacing (1/400), so the uniform
  // slices around it are alike and the sweep alone steps over it (mirrored on elbow
  // down at 1 - t); the tracker ends there. Swept again with slices at those
  // terminations, the roadmap explains every one, with the same cyclic classes.
  Robot r;
  CrankTask c;
  c.center = {0.3039, 0.0};
  c.radius = 0.1385;
  c.gamma = 7.036;
  c.lambda2 = 0.0886;
  const Task task = Task::crank(c);
  const Analysis a = analyze(r, task);
  const auto terms = merge_terminations(r, track_all_boundaries(r, task, a));
  const Roadmap first = build_roadmap(r, task, a);
  const auto missed = unexplained_terminations(first, terms);
  ASSERT_FALSE(missed.empty());
  for (int i : missed) EXPECT_NEAR(std::min(terms[i].t, 1 - terms[i].t), 0.09544, 1e-4) << terms[i].t;
  const Roadmap again = resweep_at_terminations(r, task, a, first, terms);
  EXPECT_TRUE(unexplained_terminations(again, terms).empty());
  EXPECT_EQ(again.also_at.size(), 2 * missed.size());
  EXPECT_GT(again.nodes.size(), first.nodes.size());
  EXPECT_EQ(again.cyclic_count[0], first.cyclic_count[0]);
  EXPECT_EQ(again.cyclic_count[1], first.cyclic_count[1]);
  // A roadmap that explains every termination is kept as it is.
  EXPECT_EQ(resweep_at_terminations(r, task, a, again, terms).also_at, again.also_at);
}

TEST(Roadmap, NearlyStaticTaskHasOneCyclicRoutePerFeasiblePath) {
  // A crank of radius 1e-4 barely moves: no coregular value, no bifurcation, and
  // every feasible self-motion path at t=0 is its own cyclic class. Known by construction.
  Robot r;
  const Task task = crank(2.0, 1e-4);
  const Analysis a = analyze(r, task);
  EXPECT_TRUE(a.coregular.empty());
  RoadmapOptions o;
  o.slices = 50;
  const Roadmap rm = build_roadmap(r, task, a, o);
  for (const auto& n : rm.nodes) EXPECT_TRUE(n.kind == NodeKind::kStart || n.kind == NodeKind::kTerminal) << node_kind_name(n.kind);
  EXPECT_EQ(rm.route_count[0] + rm.route_count[1], static_cast<long>(a.feasible_t0.size()));
  EXPECT_EQ(rm.cyclic_count[0] + rm.cyclic_count[1], static_cast<long>(a.feasible_t0.size()));
}

TEST(Baseline, InstantaneousPlannerKeepsTheTaskAndItsCostIsTheIntegral) {
  Robot r;
  const Task task = crank(2.0);
  const Built& b = built(2.0);
  const auto runs = baseline(r, task, b.a);
  ASSERT_EQ(runs.size(), b.a.feasible_t0.size());
  for (const auto& run : runs) {
    for (size_t k = 0; k < run.t.size(); k += 97) {
      EXPECT_LT((forward(r, run.q[k]) - task.x(run.t[k])).norm(), 1e-8);
      EXPECT_GT(limit_margin(r, run.q[k]), -1e-9);
    }
    // Recompute the cost from the samples by finite differences.
    double g = 0;
    for (size_t k = 1; k < run.t.size(); ++k) {
      Vec6 d = actuator(r, run.q[k]) - actuator(r, run.q[k - 1]);
      for (int i = 0; i < 3; ++i) d[i] = wrap_pi(d[i]);
      g += 0.5 * d.squaredNorm() / (run.t[k] - run.t[k - 1]);
    }
    EXPECT_NEAR(g, run.cost, 0.02 * run.cost + 1e-6);
  }
}
