// Implements task.hpp (PLANNER.md section 3).
#include "vsaplan/task.hpp"

#include <cmath>
#include <stdexcept>

namespace vsaplan {

namespace {
double frac(double t) {
  double f = t - std::floor(t);
  return f >= 1.0 ? 0.0 : f;
}
}  // namespace

PeriodicSpline::PeriodicSpline(std::vector<double> t, std::vector<double> y)
    : t_(std::move(t)), y_(std::move(y)) {
  const int n = static_cast<int>(t_.size());
  if (n < 3 || static_cast<int>(y_.size()) != n) throw std::invalid_argument("spline needs >= 3 samples");
  // Periodic natural-spline system for second derivatives m_k (cyclic tridiagonal),
  // solved densely: sample counts are small (a task file), and this runs once.
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(n, n);
  Eigen::VectorXd b(n);
  auto h = [&](int k) {  // interval k -> k+1 (wrapping)
    return k + 1 < n ? t_[k + 1] - t_[k] : 1.0 + t_[0] - t_[n - 1];
  };
  for (int k = 0; k < n; ++k) {
    const int km = (k + n - 1) % n, kp = (k + 1) % n;
    const double h0 = h(km), h1 = h(k);
    M(k, km) += h0 / 6;
    M(k, k) += (h0 + h1) / 3;
    M(k, kp) += h1 / 6;
    b[k] = (y_[kp] - y_[k]) / h1 - (y_[k] - y_[km]) / h0;
  }
  Eigen::VectorXd m = M.fullPivLu().solve(b);
  m_.assign(m.data(), m.data() + n);
}

int PeriodicSpline::locate(double t, double* h, double* a) const {
  const int n = static_cast<int>(t_.size());
  t = frac(t);
  int k;
  if (t < t_[0]) {
    k = n - 1;
    t += 1.0;
  } else {
    k = static_cast<int>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin()) - 1;
  }
  *h = k + 1 < n ? t_[k + 1] - t_[k] : 1.0 + t_[0] - t_[n - 1];
  *a = (t - t_[k]) / *h;
  return k;
}

double PeriodicSpline::value(double t) const {
  double h, a;
  const int k = locate(t, &h, &a), kp = (k + 1) % static_cast<int>(t_.size());
  const double b = 1 - a;
  return b * y_[k] + a * y_[kp] + ((b * b * b - b) * m_[k] + (a * a * a - a) * m_[kp]) * h * h / 6;
}

double PeriodicSpline::deriv(double t) const {
  double h, a;
  const int k = locate(t, &h, &a), kp = (k + 1) % static_cast<int>(t_.size());
  const double b = 1 - a;
  return (y_[kp] - y_[k]) / h + (-(3 * b * b - 1) * m_[k] + (3 * a * a - 1) * m_[kp]) * h / 6;
}

Task Task::crank(const CrankTask& c) {
  Task t;
  t.kind_ = Kind::kCrank;
  t.crank_ = c;
  return t;
}

Task Task::samples(const std::vector<double>& ts, const std::vector<Vec2>& xp,
                   const std::vector<Vec3>& c) {
  Task t;
  t.kind_ = Kind::kSamples;
  for (int d = 0; d < 5; ++d) {
    std::vector<double> y(ts.size());
    for (size_t k = 0; k < ts.size(); ++k) y[k] = d < 2 ? xp[k][d] : c[k][d - 2];
    t.spl_[d] = PeriodicSpline(ts, y);
  }
  return t;
}

Vec5 Task::x(double t) const {
  Vec5 x;
  if (kind_ == Kind::kSamples) {
    for (int d = 0; d < 5; ++d) x[d] = spl_[d].value(t);
    return x;
  }
  const double w = 2 * M_PI * t, c = std::cos(w), s = std::sin(w);
  x.head<2>() = crank_.center + crank_.radius * Vec2(c, s);
  // C = U diag(a, b) U^T with U columns u1 = (-s, c) tangential, u2 = (c, s) radial.
  const double a = crank_.lambda2 / crank_.gamma, b = crank_.lambda2;
  x[2] = a * s * s + b * c * c;
  x[3] = -a * s * c + b * c * s;
  x[4] = a * c * c + b * s * s;
  return x;
}

Vec5 Task::xdot(double t) const {
  Vec5 d;
  if (kind_ == Kind::kSamples) {
    for (int k = 0; k < 5; ++k) d[k] = spl_[k].deriv(t);
    return d;
  }
  const double w = 2 * M_PI * t, c = std::cos(w), s = std::sin(w), W = 2 * M_PI;
  d.head<2>() = crank_.radius * W * Vec2(-s, c);
  const double a = crank_.lambda2 / crank_.gamma, b = crank_.lambda2;
  d[2] = W * 2 * s * c * (a - b);
  d[3] = W * (b - a) * (c * c - s * s);
  d[4] = W * 2 * s * c * (b - a);
  return d;
}

Eigen::Matrix2d Task::C(double t) const {
  const Vec5 v = x(t);
  Eigen::Matrix2d m;
  m << v[2], v[3], v[3], v[4];
  return m;
}

}  // namespace vsaplan
