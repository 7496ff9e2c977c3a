// A proven lower bound of a homotopy class's cost that converges to the class
// optimum (PLANNER.md section 5: "skip a class only on a proven bound"); the
// proof is in planner/REPORT_FORMAT.md, "The lower bound used for culling".
//
// At slice instants t_0 = 0 < t_1 < ... < t_{N-1} < 1 every path of the class is
// on a known set S_k (the route's feasible self-motion path, or the whole
// feasible compliance-only line at a crossing instant). S_k is a curve in
// actuator space; it is sampled so that every point of it lies within eps_k of a
// sample (covering radius). For any path phi(t) of the class, with a_k the sample
// nearest phi(t_k),
//   int_{t_k}^{t_{k+1}} 0.5 |phi'|^2 dt >= 0.5 |phi(t_{k+1}) - phi(t_k)|^2 / dt_k
//                                     >= 0.5 max(0, |a_{k+1} - a_k| - eps_k - eps_{k+1})^2 / dt_k,
// so the cheapest sample sequence under these transition costs (a dynamic
// program; periodic: the sequence returns to its first sample) is below the cost
// of every path of the class. Joint angles are compared modulo 2 pi, which only
// shortens distances. The bound tightens as the slices and the covering radius
// shrink together (level 0, 1, 2, ...); sets are shared across classes that pass
// the same edge at the same instant.
#pragma once
#include <map>
#include <memory>
#include <functional>
#include <mutex>
#include <vector>

#include "vsaplan/class_sets.hpp"

namespace vsaplan {

/// Resolution of one bound level: slice count and covering radius.
struct BoundLevel {
  int slices = 0;      ///< uniform slices over [0, 1) (plus crossing instants)
  double eps = 0;      ///< target covering radius (rad, actuator space)
};

/// The levels used, coarse to fine.
const std::vector<BoundLevel>& bound_levels();

/// A set sampled with a covering radius: every point of the set lies within
/// `eps` (Euclidean, actuator space, angles modulo 2 pi) of a sample.
struct CoverSet {
  double t = 0;
  std::vector<Vec6> q, phi;
  double eps = 0;
};

/// Samples a curve phi(p), p in [a, b], so that consecutive samples are at most
/// 2 eps apart in estimated arclength (the covering radius is half the largest
/// estimated arclength between neighbours; see REPORT_FORMAT.md for the estimate).
/// `config(p, &q)` gives the configuration at p (false: not evaluable, skipped).
CoverSet cover_curve(const Robot& r, const std::function<bool(double, Vec6*)>& config, double a, double b,
                     double eps);

/// Result of one bound evaluation.
struct ClassBound {
  double value = 0;          ///< proven lower bound of G over the class
  int level = -1;
  int slices = 0;            ///< slices used (those where the set was found)
  long samples = 0;          ///< samples over all slices
  int starts = 0;            ///< start samples whose cyclic program was run (periodic)
  std::vector<double> t;     ///< the cheapest sample sequence (a path through the class's sets)
  std::vector<Vec6> q;
};

/// The bound machinery of one task; sets are cached across classes; thread-safe.
class ClassBounds {
 public:
  explicit ClassBounds(const RouteGeometry& g) : g_(g) {}

  /// The bound of route `ro` at `level` (index into bound_levels()) for the boundary
  /// condition. Transitions dearer than `cap` are not searched; the value returned is
  /// then min(program value, cap), still a bound (REPORT_FORMAT.md).
  ClassBound bound(const Route& ro, Boundary boundary, int level, double cap = INFINITY) const;

 private:
  const RouteGeometry& g_;
  mutable std::mutex mu_;
  mutable std::map<std::tuple<int, double, int>, std::shared_ptr<const CoverSet>> sets_;

  std::shared_ptr<const CoverSet> route_set(const Route& ro, double t, int level) const;
  std::shared_ptr<const CoverSet> line_set(int coregular, int level) const;
};

}  // namespace vsaplan
