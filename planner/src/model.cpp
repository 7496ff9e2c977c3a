// Implements model.hpp; equation numbers refer to PLANNER.md section 2.
#include "vsaplan/model.hpp"

#include <cmath>

namespace vsaplan {

std::array<Vec2, 4> joint_points(const Robot& r, const Vec3& qp) {
  std::array<Vec2, 4> p;
  p[0].setZero();
  double th = 0;
  for (int i = 0; i < 3; ++i) {
    th += qp[i];
    p[i + 1] = p[i] + r.l[i] * Vec2(std::cos(th), std::sin(th));
  }
  return p;
}

Mat23 twists_of_points(const std::array<Vec2, 4>& p) {
  Mat23 t;
  for (int i = 0; i < 3; ++i) {
    const Vec2 ri = p[3] - p[i];
    t.col(i) = Vec2(-ri.y(), ri.x());
  }
  return t;
}

Mat23 twists(const Robot& r, const Vec3& qp) { return twists_of_points(joint_points(r, qp)); }

Mat3 compliance_map(const Mat23& t) {
  Mat3 a;
  for (int i = 0; i < 3; ++i) a.col(i) = Vec3(t(0, i) * t(0, i), t(0, i) * t(1, i), t(1, i) * t(1, i));
  return a;
}

Vec3 task_compliance(const Mat23& t, const Vec3& qc) { return compliance_map(t) * qc; }

namespace {
Vec5 forward_of_points(const std::array<Vec2, 4>& p, const Vec3& qc) {
  Vec5 x;
  x.head<2>() = p[3];
  x.tail<3>() = task_compliance(twists_of_points(p), qc);
  return x;
}
// r_m = xp - p_{m-1}: the lever from joint m to the hand; dt_i/dqp_j = -r_max(i,j).
std::array<Vec2, 3> levers(const std::array<Vec2, 4>& p) { return {p[3] - p[0], p[3] - p[1], p[3] - p[2]}; }
// d/dt of column A_i given t_i and its derivative dt_i.
Vec3 dcol(const Vec2& t, const Vec2& dt) {
  return Vec3(2 * t.x() * dt.x(), dt.x() * t.y() + t.x() * dt.y(), 2 * t.y() * dt.y());
}
Mat56 jacobian_of_points(const std::array<Vec2, 4>& p, const Vec3& qc) {
  const auto rl = levers(p);
  const Mat23 t = twists_of_points(p);
  Mat56 J = Mat56::Zero();
  J.topLeftCorner<2, 3>() = t;
  J.bottomRightCorner<3, 3>() = compliance_map(t);
  for (int j = 0; j < 3; ++j) {
    Vec3 col = Vec3::Zero();
    for (int i = 0; i < 3; ++i) col += qc[i] * dcol(t.col(i), -rl[std::max(i, j)]);
    J.block<3, 1>(2, j) = col;
  }
  return J;
}
}  // namespace

Vec5 forward(const Robot& r, const Vec6& q) { return forward_of_points(joint_points(r, q.head<3>()), q.tail<3>()); }

Mat56 jacobian(const Robot& r, const Vec6& q) { return jacobian_of_points(joint_points(r, q.head<3>()), q.tail<3>()); }

void forward_and_jacobian(const Robot& r, const Vec6& q, Vec5* x, Mat56* J) {
  const auto p = joint_points(r, q.head<3>());
  *x = forward_of_points(p, q.tail<3>());
  *J = jacobian_of_points(p, q.tail<3>());
}

Mat56 jacobian_dot(const Robot& r, const Vec6& q, const Vec6& qdot) {
  // dr_m/dt = rot90(r_m) * (sum of joint rates from m on), dt_i/dt = -r_i * w_i with
  // w_m = sum_{k>=m} ... : derived from th_k = qp1+..+qp_k, so every lever r_m turns
  // piecewise with its links. Exact but simplest written as a per-link sum.
  const Vec3 qp = q.head<3>(), qc = q.tail<3>(), qpd = qdot.head<3>(), qcd = qdot.tail<3>();
  std::array<Vec2, 3> seg;  // link vectors l_k (cos th_k, sin th_k)
  std::array<double, 3> w;  // absolute link rates dth_k/dt
  double th = 0, wk = 0;
  for (int k = 0; k < 3; ++k) {
    th += qp[k];
    wk += qpd[k];
    seg[k] = r.l[k] * Vec2(std::cos(th), std::sin(th));
    w[k] = wk;
  }
  auto rot = [](const Vec2& v) { return Vec2(-v.y(), v.x()); };
  std::array<Vec2, 3> rl, drl;
  for (int m = 0; m < 3; ++m) {
    rl[m].setZero();
    drl[m].setZero();
    for (int k = m; k < 3; ++k) {
      rl[m] += seg[k];
      drl[m] += w[k] * rot(seg[k]);
    }
  }
  std::array<Vec2, 3> t, dt;
  for (int i = 0; i < 3; ++i) {
    t[i] = rot(rl[i]);
    dt[i] = rot(drl[i]);
  }
  Mat56 Jd = Mat56::Zero();
  for (int i = 0; i < 3; ++i) {
    Jd.block<2, 1>(0, i) = dt[i];
    // d/dt A_i(t_i) = dcol(t_i, dt_i)
    Jd.block<3, 1>(2, 3 + i) = dcol(t[i], dt[i]);
  }
  for (int j = 0; j < 3; ++j) {
    Vec3 col = Vec3::Zero();
    for (int i = 0; i < 3; ++i) {
      const int m = std::max(i, j);
      const Vec2 a = t[i], da = dt[i], b = -rl[m], db = -drl[m];
      // d/dt [qc_i * dcol(a, b)]
      const Vec3 c(2 * a.x() * b.x(), b.x() * a.y() + a.x() * b.y(), 2 * a.y() * b.y());
      const Vec3 dc(2 * (da.x() * b.x() + a.x() * db.x()),
                    db.x() * a.y() + b.x() * da.y() + da.x() * b.y() + a.x() * db.y(),
                    2 * (da.y() * b.y() + a.y() * db.y()));
      col += qcd[i] * c + qc[i] * dc;
    }
    Jd.block<3, 1>(2, j) = col;
  }
  return Jd;
}

Vec6 actuator(const Robot& r, const Vec6& q) {
  Vec6 phi = q;
  for (int i = 3; i < 6; ++i) phi[i] = std::log(q[i] / r.vsa.c0) / r.vsa.xi;
  return phi;
}

Vec6 from_actuator(const Robot& r, const Vec6& phi) {
  Vec6 q = phi;
  for (int i = 3; i < 6; ++i) q[i] = r.vsa.c0 * std::exp(r.vsa.xi * phi[i]);
  return q;
}

Vec6 actuator_gain(const Robot& r, const Vec6& q) {
  Vec6 g = Vec6::Ones();
  for (int i = 3; i < 6; ++i) g[i] = 1.0 / (r.vsa.xi * q[i]);
  return g;
}

Eigen::Matrix<double, 6, 5> weighted_pinv(const Robot& r, const Vec6& q) {
  // W^-1/2 (J W^-1/2)^#: in actuator coordinates the weighted problem is the plain
  // minimum-norm one; an orthogonal decomposition keeps it accurate near singularities.
  const Vec6 wih = actuator_gain(r, q).cwiseInverse();  // W^-1/2
  const Mat56 Jw = jacobian(r, q) * wih.asDiagonal();
  return wih.asDiagonal() * Jw.completeOrthogonalDecomposition().pseudoInverse();
}

void actuator_limits(const Robot& r, Vec6* lo, Vec6* hi) {
  for (int i = 0; i < 6; ++i) {
    (*lo)[i] = i < 3 ? r.q_lo[i] : std::log(r.q_lo[i] / r.vsa.c0) / r.vsa.xi;
    (*hi)[i] = i < 3 ? r.q_hi[i] : std::log(r.q_hi[i] / r.vsa.c0) / r.vsa.xi;
  }
}

double limit_margin(const Robot& r, const Vec6& q, int* which, bool* upper) {
  double best = std::numeric_limits<double>::infinity();
  int bi = -1;
  bool bu = false;
  for (int i = 0; i < 6; ++i) {
    double lo, hi;
    if (i < 3) {
      lo = q[i] - r.q_lo[i];
      hi = r.q_hi[i] - q[i];
    } else {
      // Measured in actuator space, so margins are comparable across variables.
      if (!(q[i] > 0)) {
        lo = -1.0 - std::abs(q[i]);
        hi = 1.0;
      } else {
        const double p = std::log(q[i]) / r.vsa.xi;
        lo = p - std::log(r.q_lo[i]) / r.vsa.xi;
        hi = std::log(r.q_hi[i]) / r.vsa.xi - p;
      }
    }
    if (lo < best) { best = lo; bi = i; bu = false; }
    if (hi < best) { best = hi; bi = i; bu = true; }
  }
  if (which) *which = bi;
  if (upper) *upper = bu;
  return best;
}

double actuator_distance(const Robot& r, const Vec6& qa, const Vec6& qb) {
  Vec6 d = actuator(r, qa) - actuator(r, qb);
  for (int i = 0; i < 3; ++i) d[i] = wrap_pi(d[i]);
  return d.cwiseAbs().maxCoeff();
}

double wrap_pi(double a) {
  a = std::fmod(a + M_PI, 2 * M_PI);
  if (a <= 0) a += 2 * M_PI;
  return a - M_PI;
}

}  // namespace vsaplan
