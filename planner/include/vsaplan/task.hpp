// The task manipulation path x(t) = [xp(t); C_x(t)] of PLANNER.md section 3.
//
// Two kinds, both periodic in normalised time t (period 1):
//  - crank: xp = c + rho (cos 2 pi t, sin 2 pi t),
//           C_x = U diag(lambda2/gamma, lambda2) U^T, U = [[-s, c], [c, s]] (eq. 3.1);
//  - samples: xp(t_k), C_x(t_k) given at increasing t_k in [0,1), interpolated by a
//    periodic cubic spline (C2, so xdot is continuous across the wrap).
#pragma once
#include <Eigen/Dense>
#include <vector>

#include "vsaplan/model.hpp"

namespace vsaplan {

struct CrankTask {
  Vec2 center{0.5, 0.0};
  double radius = 0.2;
  double lambda2 = 0.1;  ///< larger eigenvalue, radial
  double gamma = 2.0;    ///< ratio radial / tangential compliance
};

/// A periodic 1-D cubic spline through (t_k, y_k), period 1.
class PeriodicSpline {
 public:
  PeriodicSpline() = default;
  /// Requires t increasing in [0,1), at least 3 points.
  PeriodicSpline(std::vector<double> t, std::vector<double> y);
  double value(double t) const;
  double deriv(double t) const;

 private:
  std::vector<double> t_, y_, m_;  // knots, values, second derivatives
  int locate(double t, double* h, double* a) const;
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
  std::array<PeriodicSpline, 5> spl_;
};

}  // namespace vsaplan
