// The instantaneous (pseudo-inverse) motion of PLANNER.md 4.5, written once and
// used by the boundary-edge tracker, the instantaneous baseline planner and the
// roadmap's sweep:
//
//   qdot = J_SNS^+ xdot,   J_SNS^+ = S W^-1/2 (J W^-1/2 S)^#            (eq. 4.5)
//
// S is diagonal with 0 for locked (saturated) variables; with S = I this is the
// minimum actuator-velocity-norm solution (W^-1/2 = diag(dq/dphi)). Integration is
// classic RK4 in t followed by Newton corrections q += J_SNS^+ (x(t) - f(q)), so
// drift off f(q) = x(t) is removed at every step; the residual is reported.
#pragma once
#include <array>

#include "vsaplan/model.hpp"
#include "vsaplan/task.hpp"

namespace vsaplan {

/// Which variables are locked at their current value (true = saturated, S_ii = 0).
using LockMask = std::array<bool, 6>;
inline LockMask no_locks() { return {false, false, false, false, false, false}; }

/// J_SNS^+ at q with the given locks (6x5); `sigma_min` gets the smallest of the
/// m = 5 singular values of J W^-1/2 S (0 when rank(J S) < 5), exact up to 1e-4,
/// above that a lower bound that is itself above 1e-4 (for rank thresholds).
Eigen::Matrix<double, 6, 5> sns_pinv(const Robot& r, const Vec6& q, const LockMask& lock,
                                     double* sigma_min = nullptr);

/// qdot = J_SNS^+ xdot(t) (eq. 4.5).
Vec6 sns_velocity(const Robot& r, const Task& task, double t, const Vec6& q, const LockMask& lock,
                  double* sigma_min = nullptr);

/// Newton-projects q onto f(q) = x(t) moving only unlocked variables; returns the
/// final residual |f(q) - x(t)|.
double project_onto_task(const Robot& r, const Task& task, double t, Vec6& q, const LockMask& lock,
                         int iterations = 4);

/// One RK4 step from (t, q) to t + dt followed by projection; returns the residual,
/// or +inf when the step produced a non-finite or non-positive-compliance state.
double flow_step(const Robot& r, const Task& task, double t, double dt, Vec6& q, const LockMask& lock,
                 double* sigma_min = nullptr);

/// Flows q from t0 to t1 (either direction) in steps of at most max_dt; returns
/// the largest residual seen (+inf on failure).
double flow(const Robot& r, const Task& task, double t0, double t1, Vec6& q, const LockMask& lock,
            double max_dt = 2e-4);

}  // namespace vsaplan
