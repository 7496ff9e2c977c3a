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

namespace {
// The 2R triangle of the wrist w = xp - l3 (cos psi, sin psi): cos and sin of qp2,
// and the upper arm's direction. qp1 = angle(w) - angle(k), k = (l1 + l2 c2, l2 s2)
// the wrist seen from the upper arm, so the upper arm points along w turned back by
// angle(k): u / (|w| |k|). un = 0 only with the wrist on the base (equal links).
struct Triangle {
  double psi, c2, s2, k1, k2, un;
  Vec2 w, u;
};

std::optional<Triangle> triangle(const Robot& r, const Vec2& xp, double psi_any, int elbow) {
  Triangle tr;
  // psi and psi + 2 pi are one configuration, bit for bit (a scan over psi meets
  // both ends of its period in the same point).
  tr.psi = wrap_pi(psi_any);
  tr.w = xp - r.l[2] * Vec2(std::cos(tr.psi), std::sin(tr.psi));
  const double l1 = r.l[0], l2 = r.l[1];
  tr.c2 = (tr.w.squaredNorm() - l1 * l1 - l2 * l2) / (2 * l1 * l2);
  if (!(tr.c2 >= -1.0 && tr.c2 <= 1.0)) return std::nullopt;
  tr.s2 = (elbow == kElbowUp ? -1.0 : 1.0) * std::sqrt(1 - tr.c2 * tr.c2);
  tr.k1 = l1 + l2 * tr.c2;
  tr.k2 = l2 * tr.s2;
  tr.u = Vec2(tr.w.x() * tr.k1 + tr.w.y() * tr.k2, tr.w.y() * tr.k1 - tr.w.x() * tr.k2);
  tr.un = std::sqrt(tr.w.squaredNorm() * (tr.k1 * tr.k1 + tr.k2 * tr.k2));
  return tr;
}

double upper_arm_angle(const Triangle& tr) {
  if (!(tr.un > 0)) return wrap_pi(std::atan2(tr.w.y(), tr.w.x()) - std::atan2(tr.k2, tr.k1));
  const double q1 = std::atan2(tr.u.y(), tr.u.x());
  return q1 <= -M_PI ? M_PI : q1;  // wrap_pi's range (-pi, pi]
}

std::array<Vec2, 4> points_of(const Robot& r, const Triangle& tr, const Vec2& xp) {
  if (tr.un > 0) return {Vec2::Zero(), r.l[0] * tr.u / tr.un, tr.w, xp};
  // Wrist on the base: the upper arm's direction is the angles' (any is a solution).
  auto p = joint_points(r, Vec3(upper_arm_angle(tr), std::atan2(tr.s2, tr.c2), 0.0));
  p[2] = tr.w;
  p[3] = xp;
  return p;
}
}  // namespace

std::optional<ArmPose> ik_pose(const Robot& r, const Vec2& xp, double psi, int elbow) {
  const auto tr = triangle(r, xp, psi, elbow);
  if (!tr) return std::nullopt;
  ArmPose a;
  a.qp[0] = upper_arm_angle(*tr);
  a.qp[1] = std::atan2(tr->s2, tr->c2);
  a.qp[2] = wrap_pi(tr->psi - a.qp[0] - a.qp[1]);
  a.p = points_of(r, *tr, xp);
  return a;
}

std::optional<Vec3> ik_psi(const Robot& r, const Vec2& xp, double psi, int elbow) {
  const auto a = ik_pose(r, xp, psi, elbow);
  if (!a) return std::nullopt;
  return a->qp;
}

std::optional<Mat23> twists_psi(const Robot& r, const Vec2& xp, double psi, int elbow) {
  const auto tr = triangle(r, xp, psi, elbow);
  if (!tr) return std::nullopt;
  return twists_of_points(points_of(r, *tr, xp));
}

std::optional<Vec3> self_motion_compliance(const Robot& r, const Vec5& x, double psi, int elbow) {
  const auto t = twists_psi(r, x.head<2>(), psi, elbow);
  if (!t) return std::nullopt;
  return solve_compliance(*t, x.tail<3>());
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
