// Implements task.hpp (PLANNER.md section 3).
#include "vsaplan/task.hpp"

#include <cmath>
#include <stdexcept>

#include "periodic_spline.h"

namespace vsaplan {

namespace {
double frac(double t) {
  double f = t - std::floor(t);
  return f >= 1.0 ? 0.0 : f;
}
}  // namespace

const char* boundary_name(Boundary b) {
  switch (b) {
    case Boundary::kPeriodic: return "periodic";
    case Boundary::kFree: return "free";
    case Boundary::kFixed: return "fixed";
  }
  return "?";
}

bool parse_boundary(const std::string& s, Boundary* b) {
  for (Boundary c : {Boundary::kPeriodic, Boundary::kFree, Boundary::kFixed})
    if (s == boundary_name(c)) {
      *b = c;
      return true;
    }
  return false;
}

struct PeriodicSpline::Data {
  std::vector<double> u;  // the knots t_0 .. t_{n-1}, t_0 + 1
  vsa_pspline s{};
  Data() = default;
  Data(const Data&) = delete;
  Data& operator=(const Data&) = delete;
  ~Data() { vsa_pspline_free(&s); }
};

PeriodicSpline::PeriodicSpline(const std::vector<double>& t, const std::vector<double>& y, int nch) {
  const size_t n = t.size();
  if (n < 3 || nch < 1 || y.size() != n * static_cast<size_t>(nch) || t.front() < 0 || !(t.back() < 1))
    throw std::invalid_argument("spline needs >= 3 samples at t in [0, 1)");
  auto d = std::make_shared<Data>();
  d->u = t;
  d->u.push_back(t.front() + 1.0);
  if (vsa_pspline_build(&d->s, d->u.data(), n, static_cast<size_t>(nch), y.data(), nullptr) != 0)
    throw std::invalid_argument("spline needs strictly increasing sample times");
  d_ = std::move(d);
}

void PeriodicSpline::eval(double t, double* value, double* deriv) const {
  // One period starting at the first knot: [t_0, t_0 + 1).
  double f = frac(t);
  if (f < d_->u.front()) f += 1.0;
  vsa_pspline_eval(&d_->s, f, value, deriv);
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
  std::vector<double> y;
  for (size_t k = 0; k < ts.size(); ++k) {
    y.insert(y.end(), {xp[k][0], xp[k][1]});
    y.insert(y.end(), {c[k][0], c[k][1], c[k][2]});
  }
  t.spl_ = PeriodicSpline(ts, y, 5);
  return t;
}

Vec5 Task::x(double t) const {
  Vec5 x;
  if (kind_ == Kind::kSamples) {
    spl_.eval(t, x.data(), nullptr);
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
    spl_.eval(t, nullptr, d.data());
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
