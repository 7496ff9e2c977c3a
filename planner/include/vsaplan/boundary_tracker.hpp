// The boundary-edge tracker and the instantaneous baseline planner
// (PLANNER.md section 4, item 5, and section 5's baseline).
//
// Both integrate qdot = J_SNS^+ xdot (instantaneous.hpp). The tracker starts
// *pre-saturated* at a boundary configuration of a feasible self-motion path (the
// saturated variable locked) and follows the edge of the feasible region in t.
// When another variable reaches its limit the edge may turn a corner: the tracker
// continues with that variable locked if the first one then moves back inside,
// otherwise two variables are saturated and the region ends: a premature
// termination. When rank(J S) < 5 with one variable saturated the edge folds back
// in t; the tracker then steps along the free self-motion at that instant: if a
// feasible path continues on both sides, it is a joint-limit bifurcation (two
// branches), otherwise a premature termination (the region's tip).
//
// The baseline starts unsaturated from a chosen configuration and saturates and
// releases variables as they reach and leave their limits (SNS): the classic
// instantaneous planner a user would otherwise have.
#pragma once
#include <string>
#include <vector>

#include "vsaplan/analysis.hpp"
#include "vsaplan/instantaneous.hpp"

namespace vsaplan {

/// How a track ends.
enum class EndKind {
  kTaskEnd,     ///< reached t=1 (forwards) or t=0 (backwards)
  kPremature,   ///< the feasible region ends: a premature termination
  kJointLimit,  ///< a fold with the region continuing on both sides: a joint-limit bifurcation
  kFailed,      ///< gave up (step guard)
};

/// The report's name: "task_end", "premature", "joint_limit", "failed".
const char* end_kind_name(EndKind k);

struct TrackEnd {
  EndKind kind = EndKind::kFailed;
  double t = 0;
  Vec6 q = Vec6::Zero();
  std::vector<int> saturated;  ///< variables at a limit where it ended
};

struct Track {
  double t0 = 0;
  int dir = 1;  ///< +1 forwards, -1 backwards in t
  int start_var = -1;
  std::string origin;  ///< "t=0", "t=1", "coregular"
  TrackEnd end;
  double max_residual = 0;  ///< largest |f(q) - x(t)| along the track
  std::vector<double> t;
  std::vector<Vec6> q;
};

struct TrackerOptions {
  double dt = 2e-4;        ///< nominal step
  double dt_min = 1e-10;   ///< a fold is located to this step
  double sigma_tol = 1e-7; ///< rank(J S) < 5 below this smallest singular value
};

/// Tracks the edge from boundary configuration q0 (variable `var` saturated) at t0.
Track track_boundary(const Robot& r, const Task& task, const Vec6& q0, double t0, int dir, int var,
                     const TrackerOptions& opt = {});

/// Every track of spec 4.5: from each boundary configuration of the feasible
/// self-motion paths at t=0 (forwards), t=1 (backwards) and at each coregular value
/// (both ways, including the ends of its compliance-only line).
std::vector<Track> track_all_boundaries(const Robot& r, const Task& task, const Analysis& a,
                                        const TrackerOptions& opt = {});

/// Terminations of tracks merged when they are the same point (kind, t, q).
struct Termination {
  EndKind kind = EndKind::kFailed;
  double t = 0;
  Vec6 q = Vec6::Zero();
  std::vector<int> saturated;
  int tracks = 0;  ///< how many tracks ended here
};
std::vector<Termination> merge_terminations(const Robot& r, const std::vector<Track>& tracks);

struct BaselineResult {
  int elbow = 0;
  int manifold = -1;
  bool completed = false;  ///< reached t=1 without rank loss
  bool closed = false;     ///< q(1) equals q(0) (joint angles modulo 2 pi)
  double cost = 0;         ///< int 0.5 |dphi/dt|^2 dt over what it covered
  double t_end = 0;        ///< where it stopped
  double closure_error = 0;  ///< |phi(1) - phi(0)| (rad, angles wrapped)
  std::string stopped_because;
  Vec6 q0 = Vec6::Zero();
  std::vector<double> t;
  std::vector<Vec6> q;
};

/// Runs the instantaneous SNS planner from q0 at t0 to t1 (either direction).
BaselineResult instantaneous_plan(const Robot& r, const Task& task, const Vec6& q0, double t0 = 0.0,
                                  double t1 = 1.0, double dt = 1e-4);

/// The baseline of the product: from the best start (least instantaneous actuator
/// speed) of every feasible self-motion path at t=0.
std::vector<BaselineResult> baseline(const Robot& r, const Task& task, const Analysis& a);

}  // namespace vsaplan
