// The task manipulation path x(t) = [xp(t); C_x(t)] of PLANNER.md section 3.
//
// Two kinds, both periodic in normalised time t (period 1):
//  - crank: xp = c + rho (cos 2 pi t, sin 2 pi t),
//           C_x = U diag(lambda2/gamma, lambda2) U^T, U = [[-s, c], [c, s]] (eq. 3.1);
//  - samples: xp(t_k), C_x(t_k) given at increasing t_k in [0,1), interpolated by a
//    periodic cubic spline per component (C2, so xdot is continuous across the wrap).
#pragma once
#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "vsaplan/model.hpp"

namespace vsaplan {

/// Boundary condition of a joint path over one period (PLANNER.md section 3).
enum class Boundary {
  kPeriodic,  ///< q(1) = q(0) (joint angles modulo whole turns)
  kFree,      ///< both ends free
  kFixed,     ///< both ends held at one given configuration
};

/// "periodic", "free" or "fixed".
const char* boundary_name(Boundary b);

/// The boundary named `s`; false (b untouched) for any other string.
bool parse_boundary(const std::string& s, Boundary* b);

struct CrankTask {
  Vec2 center{0.5, 0.0};
  double radius = 0.2;
  double lambda2 = 0.1;  ///< larger eigenvalue, radial
  double gamma = 2.0;    ///< ratio radial / tangential compliance
};

/// Periodic cubic splines of several channels through samples at t_k in [0,1),
/// period 1: the project's one periodic spline (executor/host/periodic_spline.h),
/// held immutably so copies share it.
class PeriodicSpline {
 public:
  PeriodicSpline() = default;
  /// Requires t increasing in [0,1), at least 3 points; y[k * nch + c] is channel
  /// c at t[k]. Throws std::invalid_argument otherwise.
  PeriodicSpline(const std::vector<double>& t, const std::vector<double>& y, int nch);
  /// Values and first derivatives of every channel at t (taken modulo 1); either may be null.
  void eval(double t, double* value, double* deriv) const;

 private:
  struct Data;
  std::shared_ptr<const Data> d_;
};

/// Task path x(t); value and derivative at any t (taken modulo 1).
class Task {
 public:
  Task() = default;
  static Task crank(const CrankTask& c);
  /// Samples: t in [0,1) increasing, xp rows [x y], c rows [C11 C12 C22].
  static Task samples(const std::vector<double>& t, const std::vector<Vec2>& xp,
                      const std::vector<Vec3>& c);
  Vec5 x(double t) const;
  Vec5 xdot(double t) const;
  /// 2x2 task compliance matrix C_x(t).
  Eigen::Matrix2d C(double t) const;
  bool is_crank() const { return kind_ == Kind::kCrank; }
  const CrankTask& crank_params() const { return crank_; }

 private:
  enum class Kind { kCrank, kSamples } kind_ = Kind::kCrank;
  CrankTask crank_;
  PeriodicSpline spl_;  ///< samples: the 5 components of x
};

}  // namespace vsaplan
