// Implements twist_alignment.hpp (PLANNER.md 4.2).
#include "vsaplan/twist_alignment.hpp"

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

namespace vsaplan {

AlignmentCase AlignmentCase::from_index(int idx) {
  static const int pi[3] = {0, 0, 1}, pj[3] = {1, 2, 2};
  AlignmentCase c;
  c.i = pi[idx / 2];
  c.j = pj[idx / 2];
  c.sign = idx % 2 == 0 ? 1 : -1;
  return c;
}

std::string AlignmentCase::name() const {
  std::ostringstream s;
  s << "t" << i + 1 << "||t" << j + 1 << (sign > 0 ? ",a>0" : ",a<0");
  return s.str();
}

double alignment_function(const Robot& r, const Vec5& x, int elbow, int i, int j, double psi) {
  const auto t = twists_psi(r, x.head<2>(), psi, elbow);
  if (!t) return std::nan("");
  return cross2(t->col(i), t->col(j));
}

double refine_alignment(const Robot& r, const Vec5& x, int elbow, int i, int j, double a, double b) {
  double fa = alignment_function(r, x, elbow, i, j, a);
  for (int it = 0; it < 200 && b - a > 1e-14; ++it) {
    const double m = 0.5 * (a + b), fm = alignment_function(r, x, elbow, i, j, m);
    if ((fm < 0) == (fa < 0)) {
      a = m;
      fa = fm;
    } else {
      b = m;
    }
  }
  return 0.5 * (a + b);
}

namespace {
AlignmentRoot make_root(const Robot& r, const Vec5& x, int elbow, int i, int j, double psi) {
  AlignmentRoot root;
  const Mat23 t = *twists_psi(r, x.head<2>(), psi, elbow);
  root.alpha = t.col(i).dot(t.col(j)) / t.col(i).squaredNorm();
  root.cas.i = i;
  root.cas.j = j;
  root.cas.sign = root.alpha > 0 ? 1 : -1;
  root.psi = wrap_pi(psi);
  if (root.psi >= M_PI) root.psi -= 2 * M_PI;
  return root;
}
}  // namespace

std::vector<AlignmentRoot> alignment_roots(const Robot& r, const Vec5& x, int elbow, int nscan) {
  std::vector<AlignmentRoot> roots;
  // The twists at the scan points once, for all three pairs.
  const double h = 2 * M_PI / nscan;
  std::vector<std::optional<Mat23>> tw(nscan + 1);
  // psi = pi is the configuration at -pi (ik_pose).
  for (int s = 0; s < nscan; ++s) tw[s] = twists_psi(r, x.head<2>(), -M_PI + s * h, elbow);
  tw[nscan] = tw[0];
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) {
      auto f = [&](int s) { return tw[s] ? cross2(tw[s]->col(i), tw[s]->col(j)) : std::nan(""); };
      double a = -M_PI, fa = f(0);
      for (int s = 1; s <= nscan; ++s) {
        const double b = -M_PI + s * h, fb = f(s);
        if (std::isfinite(fa) && std::isfinite(fb) && (fa < 0) != (fb < 0))
          roots.push_back(make_root(r, x, elbow, i, j, refine_alignment(r, x, elbow, i, j, a, b)));
        a = b;
        fa = fb;
      }
    }
  std::sort(roots.begin(), roots.end(), [](const auto& p, const auto& q) { return p.psi < q.psi; });
  return roots;
}

bool track_alignment(const Robot& r, const Vec5& x, int elbow, const AlignmentCase& c,
                     double psi_guess, double* psi_out, double window) {
  for (double w = window; w <= M_PI; w *= 2) {
    // Scan a small bracket around the guess; take the root of the right case nearest it.
    const int n = 16;
    double best = 1e9, bestpsi = 0;
    double a = psi_guess - w, fa = alignment_function(r, x, elbow, c.i, c.j, a);
    for (int s = 1; s <= n; ++s) {
      const double b = psi_guess - w + 2 * w * s / n, fb = alignment_function(r, x, elbow, c.i, c.j, b);
      if (std::isfinite(fa) && std::isfinite(fb) && (fa < 0) != (fb < 0)) {
        const double p = refine_alignment(r, x, elbow, c.i, c.j, a, b);
        const AlignmentRoot root = make_root(r, x, elbow, c.i, c.j, p);
        if (root.cas.sign == c.sign && std::abs(p - psi_guess) < best) {
          best = std::abs(p - psi_guess);
          bestpsi = p;
        }
      }
      a = b;
      fa = fb;
    }
    if (best < 1e9) {
      *psi_out = bestpsi;
      return true;
    }
  }
  return false;
}

int ManifoldRegistry::id(int elbow, int case_lo, int case_hi) {
  const auto key = std::make_tuple(elbow, case_lo, case_hi);
  auto it = ids_.find(key);
  if (it != ids_.end()) return it->second;
  const int n = size();
  ids_[key] = n;
  keys_.push_back(key);
  return n;
}

std::string ManifoldRegistry::name(int id) const {
  const auto [e, lo, hi] = key(id);
  std::ostringstream s;
  s << "M" << id << "(" << elbow_name(e) << ": ";
  if (lo < 0)
    s << "closed";
  else
    s << AlignmentCase::from_index(lo).name() << " .. " << AlignmentCase::from_index(hi).name();
  s << ")";
  return s.str();
}

std::vector<ManifoldArc> manifold_arcs(const Robot& r, const Vec5& x, int elbow, ManifoldRegistry& reg) {
  const auto roots = alignment_roots(r, x, elbow);
  std::vector<ManifoldArc> arcs;
  if (roots.empty()) {
    ManifoldArc a;
    a.elbow = elbow;
    a.id = reg.id(elbow, -1, -1);
    arcs.push_back(a);
    return arcs;
  }
  const size_t n = roots.size();
  for (size_t k = 0; k < n; ++k) {
    const auto& lo = roots[k];
    const auto& hi = roots[(k + 1) % n];
    ManifoldArc a;
    a.elbow = elbow;
    a.case_lo = lo.cas.index();
    a.case_hi = hi.cas.index();
    a.psi_lo = lo.psi;
    a.psi_hi = k + 1 < n ? hi.psi : hi.psi + 2 * M_PI;
    a.id = reg.id(elbow, a.case_lo, a.case_hi);
    arcs.push_back(a);
  }
  return arcs;
}

}  // namespace vsaplan
