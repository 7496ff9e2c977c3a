// Implements coregular.hpp (PLANNER.md 4.4).
#include "vsaplan/coregular.hpp"

#include <cmath>

#include "vsaplan/feasibility.hpp"

namespace vsaplan {

std::vector<AlignmentCurve> alignment_curves(const Robot& r, const Task& task, int n) {
  std::vector<AlignmentCurve> curves;
  for (int e = 0; e < 2; ++e)
    for (const auto& root : alignment_roots(r, task.x(0), e)) {
      AlignmentCurve c;
      c.elbow = e;
      c.cas = root.cas;
      double psi = root.psi;
      for (int k = 0; k <= n; ++k) {
        const double t = static_cast<double>(k) / n;
        if (k > 0 && !track_alignment(r, task.x(t), e, c.cas, psi, &psi)) break;
        const auto qp = ik_psi(r, task.x(t).head<2>(), psi, e);
        const Mat23 tw = twists(r, *qp);
        c.t.push_back(t);
        c.psi.push_back(psi);
        c.alpha.push_back(tw.col(c.cas.i).dot(tw.col(c.cas.j)) / tw.col(c.cas.i).squaredNorm());
      }
      curves.push_back(std::move(c));
    }
  return curves;
}

double coregular_condition(const Robot& r, const Task& task, int elbow, const AlignmentCase& c,
                           double t, double psi) {
  const Vec5 x = task.x(t);
  const auto qp = ik_psi(r, x.head<2>(), psi, elbow);
  const auto p = joint_points(r, *qp);
  const Vec2 ri = p[3] - p[c.i], rk = p[3] - p[c.k()];
  return ri.dot(task.C(t) * rk);
}

double jacobian_sigma_min(const Robot& r, const Vec6& q) {
  Eigen::JacobiSVD<Mat56> svd(jacobian(r, q));
  return svd.singularValues()[4];
}

Vec6 CoregularValue::q_at(double s) const {
  Vec6 q = q_sing;
  q[3 + cas.i] = s * qc_c;
  q[3 + cas.j] = (1 - s) * qc_c / (alpha * alpha);
  q[3 + cas.k()] = qc_k;
  return q;
}

namespace {
// h(t) with the alignment re-solved at t, following the curve from psi_guess.
double h_at(const Robot& r, const Task& task, int e, const AlignmentCase& c, double t, double* psi) {
  if (!track_alignment(r, task.x(t), e, c, *psi, psi, 0.01)) return std::nan("");
  return coregular_condition(r, task, e, c, t, *psi);
}

CoregularValue build(const Robot& r, const Task& task, int e, const AlignmentCase& c, double t,
                     double psi, ManifoldRegistry& reg) {
  CoregularValue cv;
  cv.elbow = e;
  cv.cas = c;
  cv.t = t;
  cv.psi = psi;
  cv.residual = std::abs(coregular_condition(r, task, e, c, t, psi));
  const Vec5 x = task.x(t);
  const Vec3 qp = *ik_psi(r, x.head<2>(), psi, e);
  const Mat23 tw = twists(r, qp);
  const Mat3 A = compliance_map(tw);
  cv.alpha = tw.col(c.i).dot(tw.col(c.j)) / tw.col(c.i).squaredNorm();
  Eigen::Matrix<double, 3, 2> A2;
  A2.col(0) = A.col(c.i);
  A2.col(1) = A.col(c.k());
  const Eigen::Vector2d sol = A2.colPivHouseholderQr().solve(x.tail<3>());
  cv.qc_c = sol[0];
  cv.qc_k = sol[1];
  // Feasible s: qc_i = s qc_c and qc_j = (1-s) qc_c / alpha^2 within limits.
  const int qi = 3 + c.i, qj = 3 + c.j, qk = 3 + c.k();
  const double a2 = cv.alpha * cv.alpha;
  cv.s_lo = -1e300;
  cv.s_hi = 1e300;
  if (cv.qc_c > 0) {
    cv.s_lo = std::max(r.q_lo[qi] / cv.qc_c, 1 - r.q_hi[qj] * a2 / cv.qc_c);
    cv.s_hi = std::min(r.q_hi[qi] / cv.qc_c, 1 - r.q_lo[qj] * a2 / cv.qc_c);
  } else {
    cv.s_lo = 1;
    cv.s_hi = 0;
  }
  bool kin_ok = true;
  for (int m = 0; m < 3; ++m) kin_ok = kin_ok && qp[m] >= r.q_lo[m] && qp[m] <= r.q_hi[m];
  cv.line_feasible = cv.s_lo < cv.s_hi && kin_ok && cv.qc_k >= r.q_lo[qk] && cv.qc_k <= r.q_hi[qk];
  // Singular configuration: start from the limits of qc(psi* +- eps) on the line and
  // minimise sigma_min(J) along s by golden section in a bracket around them.
  cv.q_sing.head<3>() = qp;
  cv.q_sing.tail<3>().setZero();
  double s_side[2];
  for (int side = 0; side < 2; ++side) {
    const auto q = self_motion_config(r, x, psi + (side ? 1e-6 : -1e-6), e);
    s_side[side] = (*q)[qi] / cv.qc_c;
  }
  const double sm = 0.5 * (s_side[0] + s_side[1]);
  const double w = std::max(0.05 * std::abs(sm), 1e-3) + std::abs(s_side[0] - s_side[1]);
  double a = sm - w, b = sm + w;
  const double g = 0.5 * (std::sqrt(5.0) - 1);
  auto sig = [&](double s) { return jacobian_sigma_min(r, cv.q_at(s)); };
  double x1 = b - g * (b - a), x2 = a + g * (b - a), f1 = sig(x1), f2 = sig(x2);
  for (int it = 0; it < 200 && b - a > 1e-13 * std::max(1.0, std::abs(sm)); ++it) {
    if (f1 < f2) {
      b = x2; x2 = x1; f2 = f1; x1 = b - g * (b - a); f1 = sig(x1);
    } else {
      a = x1; x1 = x2; f1 = f2; x2 = a + g * (b - a); f2 = sig(x2);
    }
  }
  cv.s_sing = 0.5 * (a + b);
  cv.q_sing = cv.q_at(cv.s_sing);
  cv.sigma_min = sig(cv.s_sing);
  cv.singularity_feasible = cv.line_feasible && cv.s_sing >= cv.s_lo && cv.s_sing <= cv.s_hi;
  // The two manifolds this alignment separates on its branch.
  for (const auto& arc : manifold_arcs(r, task.x(t), e, reg)) {
    if (arc.case_hi == c.index() && std::abs(wrap_pi(arc.psi_hi - psi)) < 1e-6) cv.manifold_lo = arc.id;
    if (arc.case_lo == c.index() && std::abs(wrap_pi(arc.psi_lo - psi)) < 1e-6) cv.manifold_hi = arc.id;
  }
  return cv;
}
}  // namespace

std::vector<CoregularValue> coregular_values(const Robot& r, const Task& task,
                                             const std::vector<AlignmentCurve>& curves,
                                             ManifoldRegistry& reg) {
  std::vector<CoregularValue> out;
  for (const auto& c : curves) {
    for (size_t k = 1; k < c.t.size(); ++k) {
      const double ha = coregular_condition(r, task, c.elbow, c.cas, c.t[k - 1], c.psi[k - 1]);
      const double hb = coregular_condition(r, task, c.elbow, c.cas, c.t[k], c.psi[k]);
      if ((ha < 0) == (hb < 0)) continue;
      // Bisection in t (h is continuous along the curve); psi follows the curve.
      double ta = c.t[k - 1], tb = c.t[k], fa = ha, psi = c.psi[k - 1], tm = ta;
      for (int it = 0; it < 200 && tb - ta > 1e-15; ++it) {
        tm = 0.5 * (ta + tb);
        double p = psi;
        const double fm = h_at(r, task, c.elbow, c.cas, tm, &p);
        if (!std::isfinite(fm)) break;
        if ((fm < 0) == (fa < 0)) {
          ta = tm;
          fa = fm;
          psi = p;
        } else {
          tb = tm;
        }
        if (std::abs(fm) < 1e-13) break;
      }
      double p = psi;
      h_at(r, task, c.elbow, c.cas, tm, &p);
      out.push_back(build(r, task, c.elbow, c.cas, tm, p, reg));
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
  return out;
}

}  // namespace vsaplan
