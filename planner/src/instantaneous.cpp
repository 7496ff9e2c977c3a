// Implements instantaneous.hpp (PLANNER.md 4.5).
#include "vsaplan/instantaneous.hpp"

#include <cmath>

namespace vsaplan {

namespace {
using Mat5 = Eigen::Matrix<double, 5, 5>;

// L^-1 of the Cholesky factor L (lower triangle of `llt`), and then A^-1 = L^-T L^-1:
// the forward and back substitutions of Eigen's LLT::solve(Identity) in its order of
// operations (multiply by the reciprocal pivot, subtract in index order), so the
// same numbers bit for bit (test/model_test.cpp), without its blocked
// multi-right-hand-side kernel, whose packing dominates at 5 x 5.
void lower_inverse(const Mat5& llt, Mat5& X) {
  X.setIdentity();
  for (int i = 0; i < 5; ++i) {
    const double a = 1.0 / llt(i, i);
    for (int j = 0; j < 5; ++j) {
      X(i, j) *= a;
      const double b = X(i, j);
      for (int m = i + 1; m < 5; ++m) X(m, j) -= b * llt(m, i);
    }
  }
}
void upper_solve_in_place(const Mat5& llt, Mat5& X) {
  for (int i = 4; i >= 0; --i) {
    const double a = 1.0 / llt(i, i);
    for (int j = 0; j < 5; ++j) {
      double b = 0;
      for (int m = i + 1; m < 5; ++m) b += llt(m, i) * X(m, j);
      X(i, j) = (X(i, j) - b) * a;
    }
  }
}
}  // namespace

Eigen::Matrix<double, 6, 5> sns_pinv(const Robot& r, const Vec6& q, const LockMask& lock, double* sigma_min) {
  Vec6 wih = actuator_gain(r, q).cwiseInverse();  // W^-1/2
  for (int i = 0; i < 6; ++i)
    if (lock[i]) wih[i] = 0;  // S
  const Mat56 Jw = jacobian(r, q) * wih.asDiagonal();
  const Eigen::Matrix<double, 5, 5> A = Jw * Jw.transpose();
  // sigma_5(Jw)^2 is the smallest eigenvalue of A = Jw Jw^T; callers compare it
  // with thresholds far below kSigmaExact, so above that a cheap lower bound
  // (lambda_min >= 1 / trace(A^-1) = 1 / |L^-1|_F^2, A = L L^T) stands in for it.
  constexpr double kSigmaExact = 1e-4;
  const Eigen::LLT<Mat5> llt(A);
  const bool factored = llt.info() == Eigen::Success;
  // A^-1 = L^-T (L^-1): L^-1, computed for the bound below, is reused for it.
  Mat5 Li;
  bool have_li = false;
  if (sigma_min) {
    double lb = 0;
    if (factored) {
      lower_inverse(llt.matrixLLT(), Li);
      have_li = true;
      lb = 1.0 / Li.norm();
    }
    if (lb > kSigmaExact && std::isfinite(lb)) {
      *sigma_min = lb;
    } else {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 5, 5>> es(A, Eigen::EigenvaluesOnly);
      *sigma_min = std::sqrt(std::max(0.0, es.eigenvalues()[0]));
    }
  }
  // Full row rank (the common case): Jw^# = Jw^T (Jw Jw^T)^-1 by Cholesky, ten
  // times cheaper than an orthogonal decomposition. Near rank loss (the factor's
  // pivots spread over more than 1e-6 in size, i.e. cond(Jw) > 1e6) the complete
  // orthogonal decomposition gives the minimum-norm least-squares solution.
  if (factored) {
    const Vec5 d = llt.matrixLLT().diagonal();
    if (d.minCoeff() > 1e-6 * d.maxCoeff()) {
      if (!have_li) lower_inverse(llt.matrixLLT(), Li);
      upper_solve_in_place(llt.matrixLLT(), Li);
      return wih.asDiagonal() * (Jw.transpose() * Li);
    }
  }
  return wih.asDiagonal() * Jw.completeOrthogonalDecomposition().pseudoInverse();
}

Vec6 sns_velocity(const Robot& r, const Task& task, double t, const Vec6& q, const LockMask& lock,
                  double* sigma_min) {
  return sns_pinv(r, q, lock, sigma_min) * task.xdot(t);
}

double project_onto_task(const Robot& r, const Task& task, double t, Vec6& q, const LockMask& lock,
                         int iterations) {
  const Vec5 x = task.x(t);
  Vec5 f = forward(r, q);  // once per iterate: the residual and the step share it
  double res = (f - x).norm();
  for (int it = 0; it < iterations && res > 1e-14; ++it) {
    const Vec6 dq = sns_pinv(r, q, lock) * (x - f);
    Vec6 qn = q + dq;
    if (!(qn.tail<3>().minCoeff() > 0) || !qn.allFinite()) return INFINITY;
    q = qn;
    f = forward(r, q);
    res = (f - x).norm();
  }
  return res;
}

double flow_step(const Robot& r, const Task& task, double t, double dt, Vec6& q, const LockMask& lock,
                 double* sigma_min) {
  auto ok = [](const Vec6& v) { return v.allFinite() && v.tail<3>().minCoeff() > 0; };
  const Vec6 k1 = sns_velocity(r, task, t, q, lock, sigma_min);
  const Vec6 q2 = q + 0.5 * dt * k1;
  if (!ok(q2)) return INFINITY;
  const Vec6 k2 = sns_velocity(r, task, t + 0.5 * dt, q2, lock);
  const Vec6 q3 = q + 0.5 * dt * k2;
  if (!ok(q3)) return INFINITY;
  const Vec6 k3 = sns_velocity(r, task, t + 0.5 * dt, q3, lock);
  const Vec6 q4 = q + dt * k3;
  if (!ok(q4)) return INFINITY;
  const Vec6 k4 = sns_velocity(r, task, t + dt, q4, lock);
  Vec6 qn = q + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
  if (!ok(qn)) return INFINITY;
  const double res = project_onto_task(r, task, t + dt, qn, lock, 3);
  if (!std::isfinite(res)) return INFINITY;
  q = qn;
  return res;
}

double flow(const Robot& r, const Task& task, double t0, double t1, Vec6& q, const LockMask& lock, double max_dt) {
  const int n = std::max(1, static_cast<int>(std::ceil(std::abs(t1 - t0) / max_dt)));
  const double dt = (t1 - t0) / n;
  double worst = 0;
  for (int k = 0; k < n; ++k) {
    const double res = flow_step(r, task, t0 + k * dt, dt, q, lock);
    if (!std::isfinite(res)) return INFINITY;
    worst = std::max(worst, res);
  }
  return worst;
}

}  // namespace vsaplan
