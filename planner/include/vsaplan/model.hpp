// The robot model of PLANNER.md section 2: planar 3R arm with VSA joints.
//
// Everything that is mathematics about the arm lives here and nowhere else:
// forward map f(q) = [fp(qp); fc(qp, qc)] (eq. 2.1), the twists t_i (eq. 2.2),
// the compliance map xc = A(qp) qc (eq. 2.3), the analytic total Jacobian
// J = df/dq (eq. 2.4), the VSA actuator map phi(q) (eq. 2.5) and the metric W
// of the cost G = int 0.5 qdot' W qdot dt = int 0.5 |dphi/dt|^2 dt (eq. 2.6).
//
// Conventions: q = [qp1 qp2 qp3 qc1 qc2 qc3] (relative joint angles in rad,
// joint compliances normalised by 1/(f_g L)); x = [x y C11 C12 C22].
#pragma once
#include <Eigen/Dense>
#include <array>
#include <limits>

namespace vsaplan {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec5 = Eigen::Matrix<double, 5, 1>;
using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat23 = Eigen::Matrix<double, 2, 3>;
using Mat3 = Eigen::Matrix3d;
using Mat56 = Eigen::Matrix<double, 5, 6>;

/// Exponential VSA profile: qc = c0 exp(xi phi_c)  (spec eq. 2.5).
struct VsaParams {
  double xi = 5.86;
  double c0 = 0.001;
};

/// Robot parameters; defaults are the spec's arm (PLANNER.md section 2).
/// Limits are on q: qp limits default to none (+-inf), qc to [0.001, 10].
struct Robot {
  Vec3 l{0.46, 0.43, 0.11};
  Vec6 q_lo = (Vec6() << -kInf, -kInf, -kInf, 0.001, 0.001, 0.001).finished();
  Vec6 q_hi = (Vec6() << kInf, kInf, kInf, 10.0, 10.0, 10.0).finished();
  VsaParams vsa;
  static constexpr double kInf = std::numeric_limits<double>::infinity();

  /// True when kinematic joint j (0..2) has a finite angle limit.
  bool has_angle_limit(int j) const { return std::isfinite(q_lo[j]) || std::isfinite(q_hi[j]); }
};

/// Points p0..p3 of the arm (p0 = base, p3 = end effector) for joint angles qp.
std::array<Vec2, 4> joint_points(const Robot& r, const Vec3& qp);

/// Twists t_i = rot90(xp - p_{i-1}) as columns: the 2x3 position Jacobian Jp (eq. 2.2).
Mat23 twists(const Robot& r, const Vec3& qp);

/// The same twists from the arm's points p0..p3 (eq. 2.2 itself; twists() is this of joint_points()).
Mat23 twists_of_points(const std::array<Vec2, 4>& p);

/// Compliance map A(qp), columns A_i = [t_ix^2, t_ix t_iy, t_iy^2] (eq. 2.3).
Mat3 compliance_map(const Mat23& t);

/// Task compliance [C11 C12 C22] of C_x = sum qc_i t_i t_i^T.
Vec3 task_compliance(const Mat23& t, const Vec3& qc);

/// Forward map f(q) = [xp; A(qp) qc] (eq. 2.1).
Vec5 forward(const Robot& r, const Vec6& q);

/// Analytic total Jacobian J = df/dq, 5x6 (eq. 2.4): dt_i/dqp_j = -r_max(i,j).
Mat56 jacobian(const Robot& r, const Vec6& q);

/// f(q) and J(q) at one q from one evaluation of the joint points: the numbers of
/// forward() and jacobian(), bit for bit.
void forward_and_jacobian(const Robot& r, const Vec6& q, Vec5* x, Mat56* J);

/// Time derivative of J along qdot (dJ/dt = sum_k dJ/dq_k qdot_k), analytic.
Mat56 jacobian_dot(const Robot& r, const Vec6& q, const Vec6& qdot);

/// Actuator positions phi = [qp; ln(qc/c0)/xi] (eq. 2.5). qc must be > 0.
Vec6 actuator(const Robot& r, const Vec6& q);

/// The joint limits in actuator units: lo = phi(q_lo), hi = phi(q_hi) (infinite
/// where a joint angle has no limit).
void actuator_limits(const Robot& r, Vec6* lo, Vec6* hi);

/// Inverse of actuator(): q from phi.
Vec6 from_actuator(const Robot& r, const Vec6& phi);

/// Diagonal of dphi/dq = [1 1 1 1/(xi qc)]; W = diag(this)^2 (eq. 2.6).
Vec6 actuator_gain(const Robot& r, const Vec6& q);

/// Weighted pseudo-inverse J_W^+ = W^-1 J^T (J W^-1 J^T)^-1 (minimum actuator-velocity norm).
Eigen::Matrix<double, 6, 5> weighted_pinv(const Robot& r, const Vec6& q);

/// Signed distance to the limits in actuator units (rad): > 0 strictly inside,
/// min over variables; `which` gets the index of the closest variable and `upper`
/// whether it is the upper limit. Negative or zero qc counts as below its limit.
double limit_margin(const Robot& r, const Vec6& q, int* which = nullptr, bool* upper = nullptr);

/// Largest actuator-space difference between two configurations, joint angles
/// compared modulo 2 pi (rad).
double actuator_distance(const Robot& r, const Vec6& qa, const Vec6& qb);

/// 2-D cross product a x b = ax by - ay bx.
inline double cross2(const Vec2& a, const Vec2& b) { return a.x() * b.y() - a.y() * b.x(); }

/// Wraps an angle to (-pi, pi].
double wrap_pi(double a);

}  // namespace vsaplan
