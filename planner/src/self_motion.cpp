// Implements self_motion.hpp (PLANNER.md 4.1-4.2).
#include "vsaplan/self_motion.hpp"

#include <cmath>

namespace vsaplan {

std::optional<Vec3> ik_psi(const Robot& r, const Vec2& xp, double psi, int elbow) {
  const Vec2 w = xp - r.l[2] * Vec2(std::cos(psi), std::sin(psi));
  const double l1 = r.l[0], l2 = r.l[1];
  const double c2 = (w.squaredNorm() - l1 * l1 - l2 * l2) / (2 * l1 * l2);
  if (!(c2 >= -1.0 && c2 <= 1.0)) return std::nullopt;
  const double s2 = (elbow == kElbowUp ? -1.0 : 1.0) * std::sqrt(1 - c2 * c2);
  const double q2 = std::atan2(s2, c2);
  const double q1 = std::atan2(w.y(), w.x()) - std::atan2(l2 * s2, l1 + l2 * c2);
  return Vec3(wrap_pi(q1), q2, wrap_pi(psi - q1 - q2));
}

Vec3 synthesize_compliance(const Robot& r, const Vec3& qp, const Vec3& xc) {
  return compliance_map(twists(r, qp)).partialPivLu().solve(xc);
}

std::optional<Vec6> self_motion_config(const Robot& r, const Vec5& x, double psi, int elbow) {
  auto qp = ik_psi(r, x.head<2>(), psi, elbow);
  if (!qp) return std::nullopt;
  Vec6 q;
  q.head<3>() = *qp;
  q.tail<3>() = synthesize_compliance(r, *qp, x.tail<3>());
  return q;
}

}  // namespace vsaplan
