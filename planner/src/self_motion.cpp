// Implements self_motion.hpp (PLANNER.md 4.1-4.2).
#include "vsaplan/self_motion.hpp"

#include <cmath>

namespace vsaplan {

namespace {
// A(qp) qc = xc by Cramer's rule: the 3x3 system in closed form (a general LU costs
// more than the rest of a self-motion evaluation); +-inf or NaN where A is singular.
Vec3 solve_compliance(const Mat23& t, const Vec3& xc) {
  const Mat3 a = compliance_map(t);
  const Vec3 c0 = a.col(0), c1 = a.col(1), c2 = a.col(2);
  const Vec3 x12 = c1.cross(c2);
  const double det = c0.dot(x12);
  return Vec3(xc.dot(x12), c0.dot(xc.cross(c2)), c0.dot(c1.cross(xc))) / det;
}
}  // namespace

std::optional<ArmPose> ik_pose(const Robot& r, const Vec2& xp, double psi_any, int elbow) {
  // psi and psi + 2 pi are one configuration, bit for bit (a scan over psi meets
  // both ends of its period in the same point).
  const double psi = wrap_pi(psi_any);
  const Vec2 w = xp - r.l[2] * Vec2(std::cos(psi), std::sin(psi));
  const double l1 = r.l[0], l2 = r.l[1];
  const double c2 = (w.squaredNorm() - l1 * l1 - l2 * l2) / (2 * l1 * l2);
  if (!(c2 >= -1.0 && c2 <= 1.0)) return std::nullopt;
  const double s2 = (elbow == kElbowUp ? -1.0 : 1.0) * std::sqrt(1 - c2 * c2);
  // qp1 = angle(w) - angle(k), k = (l1 + l2 c2, l2 s2) the wrist seen from the upper
  // arm: the upper arm's direction is w turned back by angle(k), u / (|w| |k|).
  const double k1 = l1 + l2 * c2, k2 = l2 * s2;
  const Vec2 u(w.x() * k1 + w.y() * k2, w.y() * k1 - w.x() * k2);
  const double un = std::sqrt(w.squaredNorm() * (k1 * k1 + k2 * k2));
  ArmPose a;
  a.qp[1] = std::atan2(s2, c2);
  if (un > 0) {
    a.qp[0] = std::atan2(u.y(), u.x());
    if (a.qp[0] <= -M_PI) a.qp[0] = M_PI;  // wrap_pi's range (-pi, pi]
    a.p = {Vec2::Zero(), l1 * u / un, w, xp};
  } else {  // wrist on the base with equal links: any upper-arm direction, as ik has always taken
    a.qp[0] = wrap_pi(std::atan2(w.y(), w.x()) - std::atan2(k2, k1));
    a.p = joint_points(r, Vec3(a.qp[0], a.qp[1], 0.0));
    a.p[2] = w;
    a.p[3] = xp;
  }
  a.qp[2] = wrap_pi(psi - a.qp[0] - a.qp[1]);
  return a;
}

std::optional<Vec3> ik_psi(const Robot& r, const Vec2& xp, double psi, int elbow) {
  const auto a = ik_pose(r, xp, psi, elbow);
  if (!a) return std::nullopt;
  return a->qp;
}

std::optional<Mat23> twists_psi(const Robot& r, const Vec2& xp, double psi, int elbow) {
  const auto a = ik_pose(r, xp, psi, elbow);
  if (!a) return std::nullopt;
  return twists_of_points(a->p);
}

Vec3 synthesize_compliance(const Robot& r, const Vec3& qp, const Vec3& xc) { return solve_compliance(twists(r, qp), xc); }

std::optional<Vec6> self_motion_config(const Robot& r, const Vec5& x, double psi, int elbow) {
  const auto a = ik_pose(r, x.head<2>(), psi, elbow);
  if (!a) return std::nullopt;
  Vec6 q;
  q.head<3>() = a->qp;
  q.tail<3>() = solve_compliance(twists_of_points(a->p), x.tail<3>());
  return q;
}

}  // namespace vsaplan
