// Where a homotopy class's paths are (PLANNER.md sections 4.6 and 5): the route's
// feasible self-motion path at any instant, and the compliance-only lines it
// crosses. Shared by the lower bound (class_bound.hpp) and the optimiser
// (class_optimizer.hpp); every class passing an edge at an instant asks for the
// same path, so each (edge, instant) is computed once and cached.
//
// A route's path at t: the edge of the route that covers t (edges join
// consecutive events of one identification number, so between them the path is
// one feasible interval of psi on one open manifold); its trace configuration
// nearest in time is moved to t by the min-norm flow and located on the feasible
// self-motion paths of its manifold arc at t.
#pragma once
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <tuple>
#include <vector>

#include "vsaplan/roadmap.hpp"

namespace vsaplan {

/// Samples of one feasible set at one instant, in order along it.
struct NodeSet {
  double t = 0;
  std::vector<Vec6> samples;
  double spacing = 0;  ///< largest actuator gap (inf-norm) between neighbouring samples
};

/// A route's crossing of a compliance-only line: the coregular value (index into
/// Analysis::coregular) and the half of the line (split at the singular point) it uses.
struct Crossing {
  int coregular = -1;
  bool upper = false;  ///< the half s > s_sing
};

/// The route geometry of one planned task; thread-safe (the caches are locked).
class RouteGeometry {
 public:
  RouteGeometry(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm);

  const Robot& robot() const { return r_; }
  const Task& task() const { return task_; }
  const Analysis& analysis() const { return a_; }
  const Roadmap& roadmap() const { return rm_; }

  /// The edge of `ro` that covers instant t (the last one at t = 1).
  int edge_at(const Route& ro, double t) const;

  /// The feasible self-motion path the route is on at t (FeasiblePath::samples
  /// holds `nsamples` samples evenly in actuator space); empty when the flow or
  /// the location fails.
  std::optional<FeasiblePath> path_at(const Route& ro, double t, int nsamples) const;

  /// path_at() as samples for the optimiser (empty when not found).
  NodeSet node_set(const Route& ro, double t, int nsamples) const;

  /// Samples of one half of a compliance-only line, evenly in actuator space.
  NodeSet line_side(const CoregularValue& cv, bool upper, int nsamples) const;

  /// The compliance-only lines the route crosses, in time order (computed once per route).
  std::vector<Crossing> crossings(const Route& ro) const;

  /// The instants of the route's branch nodes (events), where its path changes.
  std::vector<double> event_times(const Route& ro) const;

  /// The middle instants of the route's edges shorter than `span`: a grid coarser
  /// than an edge would not see which way the class passes there (for example
  /// round a small hole in the feasible region), so grids add them.
  std::vector<double> short_edge_midpoints(const Route& ro, double span) const;

  /// True when configuration q (at t) is on the route's path there.
  bool on_route(const Route& ro, double t, const Vec6& q) const;

 private:
  const Robot& r_;
  const Task& task_;
  const Analysis& a_;
  const Roadmap& rm_;
  mutable std::mutex mu_;
  mutable std::map<std::tuple<int, double, int>, std::shared_ptr<const std::optional<FeasiblePath>>> paths_;
  mutable std::map<std::vector<int>, std::vector<Crossing>> crossings_;
};

/// Smallest actuator distance (inf-norm, angles modulo 2 pi) between two sample sets.
double set_distance(const Robot& r, const NodeSet& a, const NodeSet& b);

}  // namespace vsaplan
