// The bifurcation-branch roadmap (PLANNER.md section 4, item 6).
//
// The feasible solution set is swept in time. At each time slice the feasible
// self-motion paths are computed (feasibility.hpp); consecutive slices are joined
// by *actually moving* interior samples of each path with the instantaneous
// min-norm flow (instantaneous.hpp) forwards and backwards and seeing which path
// of the other slice they land in. A pair of slices whose joining is not one-to-one
// within the same manifold is bisected in time until the event it holds is
// isolated to `min_gap`. Every feasible self-motion path thus carries a fresh
// identification number between events, and its manifold number changes only
// where it crosses a feasible compliance-only coregular path (checked against the
// coregular values of the analysis). The slices, and each pair's bisection, are
// computed on all cores; manifold numbers are given in the order a sequential
// sweep meets them, so the roadmap does not depend on thread timing.
//
// Nodes: start (t=0) and terminal (t=1) feasible self-motion paths; at an event,
// one branch node per (incoming path, outgoing path) pair it joins: four at a
// feasible singularity (2 in, 2 out), two at a joint-limit bifurcation (a split
// 1 -> 2 or a merge 2 -> 1), and a premature-termination node where a path ends
// (1 -> 0) or, seen backwards, begins (0 -> 1). Edges join a node to the next
// nodes its path meets; a route start -> terminal is a homotopy class, cyclic when
// it ends in the self-motion path it started from (t=0 and t=1 are one instant).
#pragma once
#include <string>
#include <vector>

#include "vsaplan/analysis.hpp"

namespace vsaplan {

/// What a roadmap node is (REPORT_FORMAT.md, "analysis.json").
enum class NodeKind {
  kStart,        ///< a feasible self-motion path at t=0
  kTerminal,     ///< a feasible self-motion path at t=1
  kSingularity,  ///< one of the four branches at a feasible singularity
  kJointLimit,   ///< one of the two branches of a joint-limit split or merge
  kPremature,    ///< a path ends (or, seen backwards, begins)
  kComplex,      ///< an event the sweep could not resolve into the above
};

/// The report's name of a kind: "start", "terminal", "singularity", "joint_limit", "premature", "complex".
const char* node_kind_name(NodeKind k);

struct RoadmapNode {
  int id = -1;
  double t = 0;
  NodeKind kind = NodeKind::kComplex;
  int elbow = 0;
  int event = -1;                     ///< branch nodes of one event share this number
  int back_manifold = -1, fwd_manifold = -1;  ///< manifolds of the incoming / outgoing path
  int back_strip = -1, fwd_strip = -1;        ///< identification numbers of those paths
  double psi = 0;  ///< psi of q_mid
  Vec6 q_mid = Vec6::Zero();  ///< a configuration in the middle of the branch
  double t_back = 0, t_fwd = 0;  ///< the slices just before and after the event
  std::vector<Vec6> back_samples, fwd_samples;  ///< the incoming / outgoing paths there
};

struct RoadmapEdge {
  int from = -1, to = -1;
  int strip = -1;               ///< identification number of the path it follows
  std::vector<int> manifolds;   ///< manifold numbers along it (changes at coregular lines)
  std::vector<double> change_t; ///< when each change after the first happens
  std::vector<double> t;        ///< trace: time slices ...
  std::vector<Vec6> q;          ///< ... and the middle configuration of the path there
};

struct Route {
  int elbow = 0;
  std::vector<int> nodes, edges;
  bool cyclic = false;
};

struct RoadmapOptions {
  int slices = 400;         ///< uniform slices before refinement
  double min_gap = 1e-6;    ///< events are isolated to this time width
  int link_samples = 24;    ///< samples per feasible path moved between slices
  long max_routes = 200000; ///< enumeration cap (reported when hit)
  /// Instants the sweep also slices at (resweep_at_terminations()): a pair of
  /// slices around one is split there before it is compared.
  std::vector<double> also_at;
};

struct IdChange {
  double t = 0;
  int elbow = 0, from = -1, to = -1;
  bool at_coregular = false;  ///< a feasible compliance-only line of the analysis lies there
};

struct Roadmap {
  std::vector<RoadmapNode> nodes;  ///< sorted by time
  std::vector<RoadmapEdge> edges;
  std::vector<Route> routes;
  std::vector<IdChange> id_changes;
  long route_count[2] = {0, 0}, cyclic_count[2] = {0, 0};
  bool truncated = false;
  int slices_used = 0;
  std::vector<double> also_at;  ///< RoadmapOptions::also_at of the sweep that built it
  double time_s = 0;
};

/// Builds the roadmap of a task whose analysis is given.
Roadmap build_roadmap(const Robot& r, const Task& task, const Analysis& a, const RoadmapOptions& opt = {},
                      const Progress& progress = {});

/// Indices of tracker terminations (boundary_tracker.hpp) that no roadmap event of
/// the same elbow explains within `tol` in t: the two methods must agree.
struct Termination;
std::vector<int> unexplained_terminations(const Roadmap& rm, const std::vector<Termination>& terms,
                                          double tol = 1e-5);

/// The converse: indices of the roadmap's joint-limit and premature nodes where no
/// tracked boundary edge of the same elbow ends within `tol` in t.
std::vector<int> untracked_events(const Roadmap& rm, const std::vector<Termination>& terms, double tol = 1e-5);

/// The boundary-edge tracker (PLANNER.md 4.5) against the sweep's events (4.6).
/// Every tracker termination must be a sweep event: one that is not is an event
/// the sweep missed. The converse need not hold: the tracker starts only on the
/// boundaries of the feasible paths at t = 0, t = 1 and the coregular values, so
/// a limit-bounded region born and gone inside the cycle (a hole opening in a
/// manifold, say) has edges no track runs along, and its events only the sweep
/// sees; those are counted, not failed.
struct TrackerAgreement {
  int terminations = 0, events = 0;  ///< tracker terminations; the sweep's joint-limit and premature nodes
  std::vector<int> unexplained;      ///< unexplained_terminations()
  std::vector<int> untracked;        ///< untracked_events()
  bool agrees() const { return unexplained.empty(); }
};
TrackerAgreement tracker_agreement(const Roadmap& rm, const std::vector<Termination>& terms);

/// The roadmap swept again with slices just either side of every tracker
/// termination no event of `rm` explains, or `rm` itself when every one is
/// explained. Such a termination is an event the uniform slices stepped over: a
/// limit-bounded region born and merged within one slice spacing leaves the
/// slices around it alike. With the slices the sweep resolves it, so the roadmap
/// holds the events of both methods.
Roadmap resweep_at_terminations(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                const std::vector<Termination>& terms, RoadmapOptions opt = {},
                                const Progress& progress = {});

/// The brute-force check of an edge or a non-edge: plan instantaneously (SNS)
/// forwards from the path leaving node `from` and backwards from the path entering
/// node `to`, and see whether the two meet on one feasible self-motion path at some
/// instant between them. Returns true when they do (a joint path joins the nodes).
bool nodes_joined_by_planning(const Robot& r, const Task& task, const Roadmap& rm, int from, int to);

/// True when two feasible self-motion paths at the same task instant are the same
/// (same elbow and manifold, overlapping psi intervals modulo 2 pi).
bool same_self_motion_path(const FeasiblePath& a, const FeasiblePath& b);

}  // namespace vsaplan
