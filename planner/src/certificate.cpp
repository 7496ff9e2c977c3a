// Implements certificate.hpp: the independent DP certificate (PLANNER.md section 5).
//
// Deliberately self-contained: alignments, coregular instants and feasible
// intervals are recomputed here with simple scans and bisection, so that an error
// in the analysis code cannot hide in the certificate. Only the robot model
// (model.hpp), the task (task.hpp) and the self-motion parameterisation
// (self_motion.hpp: ik_psi, ik_pose, twists_psi, self_motion_config and
// self_motion_compliance) are shared.
#include "vsaplan/certificate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <mutex>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <time.h>

#include "vsaplan/self_motion.hpp"

namespace vsaplan {

namespace {

constexpr double kInfD = std::numeric_limits<double>::infinity();
constexpr double kTwoPi = 2 * M_PI;
// Pairs of twists (0-based): t1||t2, t1||t3, t2||t3. Case id = 2 * pair + (alpha > 0).
constexpr int kPairI[3] = {0, 0, 1};
constexpr int kPairJ[3] = {1, 2, 2};
constexpr int kPsiScan = 256;    // psi grid of the alignment scan
constexpr double kUMax = 25.0;   // logit range of an arc: reaches 1e-11 of its ends
constexpr double kUStep = 0.1;   // logit grid of the feasibility scan
constexpr double kLineReach = 0.03;  // actuator distance of a line half to its continuation at t* +- dt/1024
constexpr int kChainDepth = 5;       // step halvings when following a feasible interval in time

double now_s() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

// CPU time of the calling thread (each elbow branch runs in its own thread).
double thread_cpu_s() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

double sigmoid(double u) { return 1.0 / (1.0 + std::exp(-u)); }

// Joint angles with a finite limit are represented inside [lo, lo + 2 pi) (or
// (hi - 2 pi, hi]) and compared without wrapping; free joints modulo 2 pi.
void normalise_angles(const Robot& r, Vec6* q) {
  for (int j = 0; j < 3; ++j) {
    if (std::isfinite(r.q_lo[j])) {
      (*q)[j] = r.q_lo[j] + std::fmod(std::fmod((*q)[j] - r.q_lo[j], kTwoPi) + kTwoPi, kTwoPi);
    } else if (std::isfinite(r.q_hi[j])) {
      (*q)[j] = r.q_hi[j] - std::fmod(std::fmod(r.q_hi[j] - (*q)[j], kTwoPi) + kTwoPi, kTwoPi);
    }
  }
}

// Strictly inside every limit: limit_margin(r, q) > 0 decided by comparing the
// variables with their limits directly (the margins of qc are differences of
// logarithms, monotone in qc; NaN and infinities fail the comparisons).
bool feasible(const Robot& r, const Vec6& q) {
  for (int i = 0; i < 6; ++i)
    if (!(q[i] > r.q_lo[i] && q[i] < r.q_hi[i])) return false;
  return q[3] > 0 && q[4] > 0 && q[5] > 0;
}

// d wrapped to (-pi, pi] (any number of turns): the rare case of Wrap::diff.
[[gnu::noinline]] double wrap_turns(double d) {
  if (d > M_PI) return d - kTwoPi * std::ceil((d - M_PI) / kTwoPi);
  return d + kTwoPi * std::ceil((-M_PI - d) / kTwoPi);
}

struct Wrap {
  std::array<bool, 3> w{{true, true, true}};
  explicit Wrap(const Robot& r) {
    for (int j = 0; j < 3; ++j) w[j] = !r.has_angle_limit(j);
  }
  // a - b in actuator space, free joint angles wrapped to (-pi, pi].
  // The innermost operation of the DP: inlined, the wrap itself out of line.
  [[gnu::always_inline]] Vec6 diff(const Vec6& a, const Vec6& b) const {
    Vec6 d = a - b;
    for (int j = 0; j < 3; ++j)
      if (w[j] && (d[j] > M_PI || d[j] <= -M_PI)) d[j] = wrap_turns(d[j]);
    return d;
  }
};

// ---------------------------------------------------------------- alignments

struct Root {
  double psi;
  int cas;  // 2 * pair + (alpha > 0)
  double alpha;
};

bool cross_at(const Robot& r, const Vec2& xp, double psi, int e, int pair, double* v) {
  const auto t = twists_psi(r, xp, psi, e);
  if (!t) return false;
  *v = cross2(t->col(kPairI[pair]), t->col(kPairJ[pair]));
  return std::isfinite(*v);
}

// All alignment roots on the psi circle: sign changes of t_i x t_j on a uniform
// grid, bisected to machine precision. Sorted by psi in [-pi, pi).
std::vector<Root> alignment_roots(const Robot& r, const Vec2& xp, int e) {
  std::vector<Root> out;
  std::array<std::vector<double>, 3> val;
  std::vector<char> ok(kPsiScan);
  for (int p = 0; p < 3; ++p) val[p].resize(kPsiScan);
  for (int m = 0; m < kPsiScan; ++m) {
    const double psi = -M_PI + kTwoPi * m / kPsiScan;
    const auto t = twists_psi(r, xp, psi, e);
    ok[m] = t.has_value();
    if (!t) continue;
    for (int p = 0; p < 3; ++p) val[p][m] = cross2(t->col(kPairI[p]), t->col(kPairJ[p]));
  }
  for (int p = 0; p < 3; ++p)
    for (int m = 0; m < kPsiScan; ++m) {
      const int m1 = (m + 1) % kPsiScan;
      if (!ok[m] || !ok[m1]) continue;
      const double v0 = val[p][m], v1 = val[p][m1];
      if ((v0 < 0) == (v1 < 0)) continue;
      double a = -M_PI + kTwoPi * m / kPsiScan, b = a + kTwoPi / kPsiScan, va = v0;
      for (int it = 0; it < 80 && b - a > 1e-15; ++it) {
        const double c = 0.5 * (a + b);
        double vc;
        if (!cross_at(r, xp, c, e, p, &vc)) break;
        if ((vc < 0) == (va < 0)) {
          a = c;
          va = vc;
        } else {
          b = c;
        }
      }
      const double psi = 0.5 * (a + b);
      const auto t = twists_psi(r, xp, psi, e);
      if (!t) continue;
      const Vec2 ti = t->col(kPairI[p]), tj = t->col(kPairJ[p]);
      const double alpha = ti.dot(tj) / ti.squaredNorm();
      double w = psi;
      if (w >= M_PI) w -= kTwoPi;
      out.push_back({w, 2 * p + (alpha > 0 ? 1 : 0), alpha});
    }
  std::sort(out.begin(), out.end(), [](const Root& a, const Root& b) { return a.psi < b.psi; });
  return out;
}

// --------------------------------------------------------------- coregular

// r_i^T C_x r_k on the alignment configuration (levers r_m = xp - p_m, 0-based).
double coregular_condition(const Robot& r, const Task& task, double t, int e, int i, int k, double psi,
                           bool* ok) {
  const Vec5 x = task.x(t);
  const auto a = ik_pose(r, x.head<2>(), psi, e);
  *ok = a.has_value();
  if (!a) return 0;
  const auto& p = a->p;
  const Vec2 ri = p[3] - p[i], rk = p[3] - p[k];
  return ri.dot(task.C(t) * rk);
}

// The root of case `cas` at time t nearest to psi0 (wrapped), if any within 0.5 rad.
bool track_root(const Robot& r, const Task& task, double t, int e, int cas, double psi0, Root* out) {
  const auto roots = alignment_roots(r, task.x(t).head<2>(), e);
  double best = 0.5;
  bool found = false;
  for (const auto& rt : roots)
    if (rt.cas == cas && std::abs(wrap_pi(rt.psi - psi0)) < best) {
      best = std::abs(wrap_pi(rt.psi - psi0));
      *out = rt;
      found = true;
    }
  return found;
}

void fill_line(const Robot& r, const Task& task, CertificateCoregular* c) {
  const Vec5 x = task.x(c->t);
  const auto qpo = ik_psi(r, x.head<2>(), c->psi, c->elbow);
  c->line_feasible = false;
  if (!qpo) return;
  const Vec3 qp = *qpo;
  const Mat23 tw = twists(r, qp);
  const Vec2 ti = tw.col(c->i), tk = tw.col(c->k);
  Eigen::Matrix<double, 3, 2> M;
  M.col(0) << ti.x() * ti.x(), ti.x() * ti.y(), ti.y() * ti.y();
  M.col(1) << tk.x() * tk.x(), tk.x() * tk.y(), tk.y() * tk.y();
  const Eigen::Vector2d cc = M.colPivHouseholderQr().solve(x.tail<3>());
  const double qcc = cc[0], qck = cc[1], a2 = c->alpha * c->alpha;
  const int i = 3 + c->i, j = 3 + c->j, k = 3 + c->k;
  c->s_lo = std::max(r.q_lo[i] / qcc, 1 - r.q_hi[j] * a2 / qcc);
  c->s_hi = std::min(r.q_hi[i] / qcc, 1 - r.q_lo[j] * a2 / qcc);
  // Singular point: the common limit of qc(psi) from both sides of psi*.
  Vec3 qs = Vec3::Zero();
  for (double d : {-1e-7, 1e-7}) {
    const auto q2 = ik_psi(r, x.head<2>(), c->psi + d, c->elbow);
    if (q2) qs += 0.5 * synthesize_compliance(r, *q2, x.tail<3>());
  }
  c->s_sing = qs[c->i] / qcc;
  // Which half-line each side continues into just after / before t*: on the branch
  // at psi*(t) - d (d -> 0), s = qc_i / qc_c runs off to +-infinity; its sign relative
  // to s_sing says which half of the line that side's manifold carries.
  for (int side = 0; side < 2; ++side) {
    const double tt = c->t + (side == 0 ? 1e-7 : -1e-7);
    Root rt;
    int sign = 0;
    const int pair = c->i == 0 ? (c->j == 1 ? 0 : 1) : 2;
    if (track_root(r, task, tt, c->elbow, 2 * pair + (c->alpha > 0 ? 1 : 0), c->psi, &rt)) {
      const Vec5 xt = task.x(tt);
      const auto q2 = ik_psi(r, xt.head<2>(), rt.psi - 1e-10, c->elbow);
      if (q2) {
        const double sv = synthesize_compliance(r, *q2, xt.tail<3>())[c->i] / qcc;
        if (std::isfinite(sv) && std::abs(sv - c->s_sing) > 1.0) sign = sv > c->s_sing ? 1 : -1;
      }
    }
    (side == 0 ? c->below_after : c->below_before) = sign;
  }
  Vec6 q;
  q.head<3>() = qp;
  q[i] = 0.5 * (c->s_lo + c->s_hi) * qcc;
  q[j] = (1 - 0.5 * (c->s_lo + c->s_hi)) * qcc / a2;
  q[k] = qck;
  normalise_angles(r, &q);
  c->line_feasible = qcc > 0 && c->s_lo < c->s_hi && feasible(r, q);
}

}  // namespace

std::vector<CertificateCoregular> certificate_coregular(const Robot& r, const Task& task, int elbow,
                                                        int nt_scan) {
  struct Sample {
    Root root;
    double g;
  };
  std::vector<std::vector<Sample>> grid(nt_scan);
  for (int m = 0; m < nt_scan; ++m) {
    const double t = double(m) / nt_scan;
    for (const auto& rt : alignment_roots(r, task.x(t).head<2>(), elbow)) {
      const int p = rt.cas / 2;
      bool ok;
      const double g = coregular_condition(r, task, t, elbow, kPairI[p], 3 - kPairI[p] - kPairJ[p], rt.psi, &ok);
      if (ok) grid[m].push_back({rt, g});
    }
  }
  std::vector<CertificateCoregular> out;
  for (int m = 0; m < nt_scan; ++m) {
    const int m1 = (m + 1) % nt_scan;
    for (const auto& a : grid[m]) {
      // Continuation of this root at the next grid time: same case, nearest psi.
      const Sample* b = nullptr;
      for (const auto& s : grid[m1])
        if (s.root.cas == a.root.cas && std::abs(wrap_pi(s.root.psi - a.root.psi)) < 0.5 &&
            (!b || std::abs(wrap_pi(s.root.psi - a.root.psi)) < std::abs(wrap_pi(b->root.psi - a.root.psi))))
          b = &s;
      if (!b || (a.g < 0) == (b->g < 0)) continue;
      const int p = a.root.cas / 2, i = kPairI[p], j = kPairJ[p], k = 3 - i - j;
      double ta = double(m) / nt_scan, tb = ta + 1.0 / nt_scan;
      Root ra = a.root;
      double ga = a.g;
      bool lost = false;
      while (tb - ta > 1e-13) {
        const double tc = 0.5 * (ta + tb);
        Root rc;
        if (!track_root(r, task, tc, elbow, a.root.cas, ra.psi, &rc)) {
          lost = true;
          break;
        }
        bool ok;
        const double gc = coregular_condition(r, task, tc, elbow, i, k, rc.psi, &ok);
        if (!ok) {
          lost = true;
          break;
        }
        if ((gc < 0) == (ga < 0)) {
          ta = tc;
          ra = rc;
          ga = gc;
        } else {
          tb = tc;
        }
      }
      if (lost) continue;
      CertificateCoregular c;
      c.elbow = elbow;
      c.i = i;
      c.j = j;
      c.k = k;
      c.t = 0.5 * (ta + tb);
      if (c.t >= 1) c.t -= 1;
      Root rc;
      if (!track_root(r, task, c.t, elbow, a.root.cas, ra.psi, &rc)) continue;
      c.psi = rc.psi;
      c.alpha = rc.alpha;
      fill_line(r, task, &c);
      out.push_back(c);
    }
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
  return out;
}

namespace {

// ----------------------------------------------------------------- the graph

struct Strip {
  int label = -1;          // open manifold: elbow*1000 + case_lo*10 + case_hi; -1 for a line
  int mA = -1, mB = -1;    // line: the manifolds meeting at its alignment
  int cor = -1;            // line: index into the coregular list
  double p_lo = 0, p_hi = 0;  // parameter interval (u for self-motion strips, s for lines)
  double psi_a = 0, delta = 0;  // arc: psi = psi_a + delta * sigmoid(u)
  int first = 0, n = 0;    // global node range
  int iv = -1;             // self-motion strip: index in its slice's intervals of `label`
};

struct Arc {  // an open manifold's psi range at one instant: psi in (a, b)
  double a = 0, b = 0;
  int label = -1;
};

using Intervals = std::vector<std::pair<double, double>>;

bool overlaps(const std::pair<double, double>& a, const std::pair<double, double>& b) {
  return std::max(a.first, b.first) <= std::min(a.second, b.second) + 1e-9;
}

std::string case_name(int cas) {
  const int p = cas / 2;
  std::ostringstream os;
  os << "t" << kPairI[p] + 1 << "||t" << kPairJ[p] + 1 << (cas % 2 ? ",a>0" : ",a<0");
  return os.str();
}

std::string manifold_name(int label) {
  const int e = label / 1000, lo = (label / 10) % 10, hi = label % 10;
  if (label % 1000 == 999) return std::string(elbow_name(e)) + ": closed";
  return std::string(elbow_name(e)) + ": " + case_name(lo) + " .. " + case_name(hi);
}

std::string line_name(const CertificateCoregular& c) {
  std::ostringstream os;
  os << elbow_name(c.elbow) << ": line " << case_name(2 * (c.i == 0 ? (c.j == 1 ? 0 : 1) : 2) + (c.alpha > 0 ? 1 : 0))
     << " at t " << c.t;
  return os.str();
}

struct Slice {
  double t = 0;
  Vec5 x = Vec5::Zero();  // the task at t
  int cor = -1;  // coregular index when this is a coregular slice
  int node0 = 0, nnodes = 0;
  std::vector<Strip> strips;
  std::map<int, Intervals> ivs;  // feasible u-intervals of each open manifold
};

using Conn = std::vector<std::vector<char>>;  // connectivity of intervals at two instants

struct Pair {
  int from = 0, to = 0;  // strip indices in slice k and k+1
  std::vector<int> lo, hi;    // window (sample range, relative) in `to` of each `from` sample
  std::vector<int> rlo, rhi;  // window in `from` of each `to` sample
};

// The samples b = l .. h of the other strip proven within the window bound of one
// sample (make_windows), except `unproven` (its nearest sample, kept in the range
// when merely within reach).
struct WindowRun {
  int l = 1, h = 0, unproven = -1;
  bool has(int b) const { return b >= l && b <= h && b != unproven; }
};

struct Point {  // a point on a strip polyline: node j (relative) + sigma toward j+1
  int strip = 0, j = 0;
  double sigma = 0;
};

class ElbowSolver {
 public:
  ElbowSolver(const Robot& r, const Task& task, const CertificateOptions& opt, int elbow,
              const std::vector<CertificateCoregular>& cor, const CertificateProgress& progress)
      : r_(r), task_(task), opt_(opt), e_(elbow), cor_(cor), progress_(progress), wrap_(r) {}

  CertificatePath run();
  void solve(CertificatePath* out, double t0);

 private:
  const Robot& r_;
  const Task& task_;
  const CertificateOptions& opt_;
  int e_;
  const std::vector<CertificateCoregular>& cor_;
  const CertificateProgress& progress_;
  Wrap wrap_;

  std::vector<Slice> sl_;
  std::vector<Vec6> phi_;
  std::vector<double> par_;
  std::vector<std::vector<Pair>> pairs_;  // pairs_[k]: slice k -> slice k+1 (N -> slice 0)
  std::vector<double> dt_;
  long edges_ = 0;
  mutable long refined_ = 0;  // extra instants scanned by connect()

  int N() const { return static_cast<int>(sl_.size()); }
  bool stopped() const { return opt_.stop && opt_.stop->load(std::memory_order_relaxed); }
  const Slice& slice(int k) const { return sl_[k % N()]; }
  double vmax_ = 40;  // speed bound of the current attempt
  double bound(int k) const { return std::max(vmax_ * dt_[k], 3 * opt_.dphi); }

  void say(const std::string& s) const {
    if (progress_) progress_(std::string("certificate ") + elbow_name(e_) + ": " + s);
  }

  bool strip_config(const Slice& s, const Strip& st, double p, Vec6* q) const;
  std::vector<Arc> arcs_at(double t, std::vector<Root>* roots) const;
  Intervals feasible_intervals(double t, const Arc& arc) const;
  Intervals intervals_of(double t, int label) const;
  Conn connect(int label, double ta, const Intervals& Ia, double tb, const Intervals& Ib, int depth) const;
  std::set<std::pair<int, int>> line_reach(int kline, const Strip& line, bool after) const;
  void build_time_grid();
  void build_slice(Slice* s);
  void add_polyline_strip(Slice* s, Strip st, const std::function<bool(double, Vec6*)>& cfg);
  void build_pairs();
  void make_windows(const Strip& A, const Strip& B, double Bd, std::vector<int>* lo, std::vector<int>* hi,
                    std::vector<WindowRun>* runs, const std::vector<WindowRun>* known) const;

  using Values = std::vector<std::vector<double>>;
  void backward(Values* V, const Values* F, const Values* Bk, double ub, int only_start) const;
  void forward(Values* F) const;
  double window_min(const Vec6& p, int first, int lo, int hi, const double* val, double dt) const;
  std::vector<Point> extract(const Values& V, int start) const;
  void finish_path(const std::vector<Point>& pts, CertificatePath* out) const;
  int nearest_sample(int k, const Vec6& q) const;
};

bool ElbowSolver::strip_config(const Slice& s, const Strip& st, double p, Vec6* q) const {
  if (st.label >= 0) {
    const auto qo = self_motion_config(r_, s.x, st.psi_a + st.delta * sigmoid(p), e_);
    if (!qo) return false;
    *q = *qo;
  } else {
    const auto& c = cor_[st.cor];
    const Vec5& x = s.x;
    const auto qp = ik_psi(r_, x.head<2>(), c.psi, e_);
    if (!qp) return false;
    const Mat23 tw = twists(r_, *qp);
    const Vec2 ti = tw.col(c.i), tk = tw.col(c.k);
    Eigen::Matrix<double, 3, 2> M;
    M.col(0) << ti.x() * ti.x(), ti.x() * ti.y(), ti.y() * ti.y();
    M.col(1) << tk.x() * tk.x(), tk.x() * tk.y(), tk.y() * tk.y();
    const Eigen::Vector2d cc = M.colPivHouseholderQr().solve(x.tail<3>());
    q->head<3>() = *qp;
    (*q)[3 + c.i] = p * cc[0];
    (*q)[3 + c.j] = (1 - p) * cc[0] / (c.alpha * c.alpha);
    (*q)[3 + c.k] = cc[1];
  }
  normalise_angles(r_, q);
  return feasible(r_, *q);
}

void ElbowSolver::build_time_grid() {
  std::vector<std::pair<double, int>> fixed{{0.0, -1}};
  for (int c = 0; c < static_cast<int>(cor_.size()); ++c)
    if (cor_[c].elbow == e_) {
      if (cor_[c].t < 1e-12 || cor_[c].t > 1 - 1e-12) fixed[0].second = c;
      else fixed.push_back({cor_[c].t, c});
    }
  std::sort(fixed.begin(), fixed.end());
  sl_.clear();
  for (size_t f = 0; f < fixed.size(); ++f) {
    const double a = fixed[f].first, b = f + 1 < fixed.size() ? fixed[f + 1].first : 1.0;
    const int n = std::max(1, static_cast<int>(std::ceil((b - a) * opt_.nt - 1e-9)));
    for (int m = 0; m < n; ++m) {
      Slice s;
      s.t = m == 0 ? a : a + (b - a) * m / n;
      s.x = task_.x(s.t);
      s.cor = m == 0 ? fixed[f].second : -1;
      sl_.push_back(s);
    }
  }
  dt_.resize(sl_.size());
  for (int k = 0; k < N(); ++k) dt_[k] = (k + 1 < N() ? sl_[k + 1].t : 1.0) - sl_[k].t;
}

// Samples along a feasible parameter interval [p_lo, p_hi] of `st`, evenly in
// actuator arclength: a polyline refined until its segments are < dphi / 2, then
// ceil(L / dphi) + 1 samples placed by arclength and evaluated exactly.
void ElbowSolver::add_polyline_strip(Slice* s, Strip st, const std::function<bool(double, Vec6*)>& cfg) {
  std::vector<double> p;
  std::vector<Vec6> ph;
  auto eval = [&](double u, Vec6* out) {
    Vec6 q;
    if (!cfg(u, &q)) return false;
    *out = actuator(r_, q);
    return true;
  };
  Vec6 a;
  if (!eval(st.p_lo, &a)) return;
  p.push_back(st.p_lo);
  ph.push_back(a);
  const int ngrid = std::max(1, static_cast<int>(std::ceil((st.p_hi - st.p_lo) / (st.label >= 0 ? kUStep : 0.02))));
  const double hmin = (st.p_hi - st.p_lo) * 1e-9;
  for (int m = 1; m <= ngrid; ++m) {
    const double u = st.p_lo + (st.p_hi - st.p_lo) * m / ngrid;
    Vec6 b;
    if (!eval(u, &b)) continue;  // a notch the scan missed: skip the point
    // Refine [p.back(), u] until actuator steps are < dphi / 2.
    std::vector<std::pair<double, Vec6>> stack{{u, b}};
    while (!stack.empty()) {
      const auto [ub, pb] = stack.back();
      const double ua = p.back();
      if (wrap_.diff(pb, ph.back()).norm() > 0.5 * opt_.dphi && ub - ua > hmin) {
        Vec6 pm;
        const double um = 0.5 * (ua + ub);
        if (eval(um, &pm)) {
          stack.push_back({um, pm});
          continue;
        }
      }
      p.push_back(ub);
      ph.push_back(pb);
      stack.pop_back();
    }
  }
  std::vector<double> L(p.size(), 0.0);
  for (size_t m = 1; m < p.size(); ++m) L[m] = L[m - 1] + wrap_.diff(ph[m], ph[m - 1]).norm();
  const double len = L.back();
  const int ns = len > 1e-12 ? static_cast<int>(std::ceil(len / opt_.dphi)) + 1 : 1;
  st.first = static_cast<int>(phi_.size());
  size_t seg = 0;
  for (int m = 0; m < ns; ++m) {
    const double target = ns > 1 ? len * m / (ns - 1) : 0.0;
    while (seg + 2 < p.size() && L[seg + 1] < target) ++seg;
    double u = p[seg];
    if (seg + 1 < p.size() && L[seg + 1] > L[seg])
      u = p[seg] + (p[seg + 1] - p[seg]) * std::clamp((target - L[seg]) / (L[seg + 1] - L[seg]), 0.0, 1.0);
    Vec6 q;
    if (!cfg(u, &q)) {  // numerically outside: use the nearer polyline vertex
      u = (seg + 1 < p.size() && target - L[seg] > L[seg + 1] - target) ? p[seg + 1] : p[seg];
      if (!cfg(u, &q)) continue;
    }
    phi_.push_back(actuator(r_, q));
    par_.push_back(u);
  }
  st.n = static_cast<int>(phi_.size()) - st.first;
  if (st.n > 0) s->strips.push_back(st);
}

std::vector<Arc> ElbowSolver::arcs_at(double t, std::vector<Root>* roots_out) const {
  const auto roots = alignment_roots(r_, task_.x(t).head<2>(), e_);
  const int nr = static_cast<int>(roots.size());
  std::vector<Arc> arcs;
  if (nr == 0) arcs.push_back({-M_PI, M_PI, e_ * 1000 + 999});
  for (int m = 0; m < nr; ++m) {
    const Root& ra = roots[m];
    const Root& rb = roots[(m + 1) % nr];
    arcs.push_back({ra.psi, rb.psi + (m + 1 == nr ? kTwoPi : 0.0), e_ * 1000 + ra.cas * 10 + rb.cas});
  }
  if (roots_out) *roots_out = roots;
  return arcs;
}

// Feasible runs of the logit grid on an arc, ends bisected to the feasible side.
Intervals ElbowSolver::feasible_intervals(double t, const Arc& arc) const {
  Strip st;
  st.label = arc.label;
  st.psi_a = arc.a;
  st.delta = arc.b - arc.a;
  Slice sl;
  sl.t = t;
  sl.x = task_.x(t);
  // Without angle limits only qc decides (strip_config()'s verdict, without the angles).
  const bool qc_only = !r_.has_angle_limit(0) && !r_.has_angle_limit(1) && !r_.has_angle_limit(2);
  auto cfg = [&](double u) {
    if (qc_only) {
      const auto qc = self_motion_compliance(r_, sl.x, st.psi_a + st.delta * sigmoid(u), e_);
      Vec6 q = Vec6::Zero();
      if (qc) q.tail<3>() = *qc;
      return qc && feasible(r_, q);
    }
    Vec6 q;
    return strip_config(sl, st, u, &q);
  };
  const int M = static_cast<int>(std::round(2 * kUMax / kUStep));
  std::vector<char> f(M + 1);
  for (int m = 0; m <= M; ++m) f[m] = cfg(-kUMax + kUStep * m);
  auto edge = [&](double ufeas, double uinf) {
    for (int it = 0; it < 60 && std::abs(ufeas - uinf) > 1e-13; ++it) {
      const double c = 0.5 * (ufeas + uinf);
      (cfg(c) ? ufeas : uinf) = c;
    }
    return ufeas;
  };
  Intervals out;
  for (int m = 0; m <= M; ++m) {
    if (!f[m] || (m > 0 && f[m - 1])) continue;
    int m2 = m;
    while (m2 < M && f[m2 + 1]) ++m2;
    out.push_back({m == 0 ? -kUMax : edge(-kUMax + kUStep * m, -kUMax + kUStep * (m - 1)),
                   m2 == M ? kUMax : edge(-kUMax + kUStep * m2, -kUMax + kUStep * (m2 + 1))});
  }
  return out;
}

Intervals ElbowSolver::intervals_of(double t, int label) const {
  for (const auto& arc : arcs_at(t, nullptr))
    if (arc.label == label) return feasible_intervals(t, arc);
  return {};
}

// Connectivity of the feasible u-intervals Ia of manifold `label` at ta with Ib at
// tb through the feasible region of the (t, u) plane. A single step is trusted when
// both instants have the same number of intervals and every boundary moves by less
// than half the narrowest interval or gap; then connected = overlapping. Otherwise
// the step is halved (up to kChainDepth times) and the two halves composed, so a
// narrow band or a narrow infeasible gap that moves faster than its width is
// followed, and splits / merges are located to dt / 2^kChainDepth.
Conn ElbowSolver::connect(int label, double ta, const Intervals& Ia, double tb, const Intervals& Ib,
                          int depth) const {
  bool trust = false;
  if (Ia.size() == Ib.size()) {
    double wmin = kInfD, motion = 0;
    for (const Intervals* I : {&Ia, &Ib})
      for (size_t i = 0; i < I->size(); ++i) {
        wmin = std::min(wmin, (*I)[i].second - (*I)[i].first);
        if (i + 1 < I->size()) wmin = std::min(wmin, (*I)[i + 1].first - (*I)[i].second);
      }
    for (size_t i = 0; i < Ia.size(); ++i)
      motion = std::max({motion, std::abs(Ia[i].first - Ib[i].first), std::abs(Ia[i].second - Ib[i].second)});
    trust = motion < 0.5 * wmin;
  }
  Conn c(Ia.size(), std::vector<char>(Ib.size(), 0));
  if (trust || depth >= kChainDepth) {
    for (size_t i = 0; i < Ia.size(); ++i)
      for (size_t j = 0; j < Ib.size(); ++j) c[i][j] = overlaps(Ia[i], Ib[j]);
    return c;
  }
  const double tm = 0.5 * (ta + tb);
  const Intervals Im = intervals_of(tm, label);
  ++refined_;
  const Conn c1 = connect(label, ta, Ia, tm, Im, depth + 1);
  const Conn c2 = connect(label, tm, Im, tb, Ib, depth + 1);
  for (size_t i = 0; i < Ia.size(); ++i)
    for (size_t m = 0; m < Im.size(); ++m)
      if (c1[i][m])
        for (size_t j = 0; j < Ib.size(); ++j) c[i][j] |= c2[m][j];
  return c;
}

void ElbowSolver::build_slice(Slice* s) {
  s->node0 = static_cast<int>(phi_.size());
  std::vector<Root> roots;
  const auto arcs = arcs_at(s->t, &roots);
  const int nr = static_cast<int>(roots.size());
  for (const auto& arc : arcs) {
    Strip st;
    st.label = arc.label;
    st.psi_a = arc.a;
    st.delta = arc.b - arc.a;
    const Intervals ivs = feasible_intervals(s->t, arc);
    s->ivs[arc.label] = ivs;
    for (size_t m = 0; m < ivs.size(); ++m) {
      const auto& iv = ivs[m];
      Strip sp = st;
      sp.iv = static_cast<int>(m);
      sp.p_lo = iv.first;
      sp.p_hi = iv.second;
      add_polyline_strip(s, sp, [&](double u, Vec6* q) { return strip_config(*s, sp, u, q); });
    }
  }
  if (s->cor >= 0 && cor_[s->cor].line_feasible) {
    const auto& c = cor_[s->cor];
    Strip ln;
    ln.cor = s->cor;
    // The manifolds meeting at this alignment: the arcs that end / start at it.
    int best = -1;
    double dbest = 1e9;
    for (int m = 0; m < nr; ++m)
      if (kPairI[roots[m].cas / 2] == c.i && kPairJ[roots[m].cas / 2] == c.j &&
          std::abs(wrap_pi(roots[m].psi - c.psi)) < dbest) {
        dbest = std::abs(wrap_pi(roots[m].psi - c.psi));
        best = m;
      }
    if (best >= 0) {
      ln.mB = arcs[best].label;
      ln.mA = arcs[(best + nr - 1) % nr].label;
      const double w = (c.s_hi - c.s_lo) * 1e-12;
      std::vector<std::pair<double, double>> halves;
      if (c.s_sing > c.s_lo + w && c.s_sing < c.s_hi - w)
        halves = {{c.s_lo + w, c.s_sing}, {c.s_sing, c.s_hi - w}};
      else
        halves = {{c.s_lo + w, c.s_hi - w}};
      for (const auto& h : halves) {
        Strip sp = ln;
        sp.p_lo = h.first;
        sp.p_hi = h.second;
        add_polyline_strip(s, sp, [&](double u, Vec6* q) { return strip_config(*s, sp, u, q); });
      }
    }
  }
  s->nnodes = static_cast<int>(phi_.size()) - s->node0;
}

// Window of each sample of A in B: the contiguous range around its nearest sample
// (local descent from the previous sample's nearest) with |dphi|_inf <= Bd, plus
// one bordering segment each side. Empty (lo > hi) when nothing is within reach.
// `runs` (if given) receives, per sample of A, the samples of B proven within Bd
// (WindowRun); `known` (if given) is the runs of the reverse call (B in A), whose
// pairs need no evaluation: |dphi|_inf is symmetric, bit for bit (Wrap::diff of
// the negated difference has the same magnitude), so the windows are the same.
void ElbowSolver::make_windows(const Strip& A, const Strip& B, double Bd, std::vector<int>* lo,
                               std::vector<int>* hi, std::vector<WindowRun>* runs,
                               const std::vector<WindowRun>* known) const {
  lo->assign(A.n, 1);
  hi->assign(A.n, 0);
  if (runs) runs->assign(A.n, WindowRun{});
  auto d2 = [&](int a, int b) { return wrap_.diff(phi_[B.first + b], phi_[A.first + a]).squaredNorm(); };
  auto dinf = [&](int a, int b) { return wrap_.diff(phi_[B.first + b], phi_[A.first + a]).cwiseAbs().maxCoeff(); };
  // Upper bounds on dinf(a, b) carried from the sample a0 of A where it was last
  // evaluated, by the triangle inequality (the wrapped difference is a metric in
  // each component): dinf(a, b) <= dinf(a0, b) + S[a] - S[a0], S the running sum of
  // A's own steps. A pair bounded below Bd by a margin far above the rounding of
  // these sums (1e-9 against ~1e-14) is within Bd without evaluation; the verdict
  // is the evaluation's. Any other pair is evaluated, and its bound restarts there.
  std::vector<double> S(A.n, 0.0), bound_at(B.n, kInfD);
  std::vector<int> at(B.n, 0);
  for (int a = 1; a < A.n; ++a)
    S[a] = S[a - 1] + wrap_.diff(phi_[A.first + a], phi_[A.first + a - 1]).cwiseAbs().maxCoeff();
  const double proven = Bd - 1e-9;
  auto within = [&](int a, int b) {
    if (known && (*known)[b].has(a)) return true;
    if (bound_at[b] + (S[a] - S[at[b]]) <= proven) return true;
    const double d = dinf(a, b);
    bound_at[b] = d;
    at[b] = a;
    return d <= Bd;
  };
  auto scan = [&](int a) {
    int best = 0;
    double bd = kInfD;
    for (int b = 0; b < B.n; ++b) {
      const double v = d2(a, b);
      if (v < bd) {
        bd = v;
        best = b;
      }
    }
    return best;
  };
  auto descend = [&](int a, int j) {
    double dj = d2(a, j);
    for (;;) {
      if (j > 0 && d2(a, j - 1) < dj) {
        --j;
        dj = d2(a, j);
      } else if (j + 1 < B.n && d2(a, j + 1) < dj) {
        ++j;
        dj = d2(a, j);
      } else {
        return j;
      }
    }
  };
  int j = scan(0);
  const double reach = Bd + 2 * opt_.dphi;
  for (int a = 0; a < A.n; ++a) {
    j = descend(a, j);
    double dj = dinf(a, j);
    if (dj > reach) {
      j = descend(a, scan(a));
      dj = dinf(a, j);
      if (dj > reach) continue;
    }
    int l = j, h = j;
    while (l > 0 && within(a, l - 1)) --l;
    while (h + 1 < B.n && within(a, h + 1)) ++h;
    (*lo)[a] = std::max(0, l - 1);
    (*hi)[a] = std::min(B.n - 1, h + 1);
    if (runs) (*runs)[a] = WindowRun{l, h, dj <= Bd ? -1 : j};
  }
}

// Intervals at the neighbouring slice (after: k+1, else k-1) reached from line half
// `line` of coregular slice kline. Just after (before) t* the half-line is carried
// by one manifold's branch (CertificateCoregular::below_after / below_before): at
// t* +- dt/1024 the intervals of that manifold passing within kLineReach of the
// middle half of the line half are the start, then they are followed with
// propagate() through t* +- dt 2^-m, m = 9 .. 1, to the neighbouring slice.
std::set<std::pair<int, int>> ElbowSolver::line_reach(int kline, const Strip& line, bool after) const {
  const auto& c = cor_[line.cor];
  const int below = after ? c.below_after : c.below_before;
  const int half = 0.5 * (line.p_lo + line.p_hi) > c.s_sing ? 1 : -1;
  std::vector<int> labels;
  if (below == 0) labels = {line.mA, line.mB};
  else labels = {below == half ? line.mA : line.mB};
  const int kn = after ? (kline + 1) % N() : (kline + N() - 1) % N();
  const double dt = after ? dt_[kline] : dt_[kn];
  const double sg = after ? 1.0 : -1.0, ts = slice(kline).t;
  std::set<std::pair<int, int>> out;
  for (int label : labels) {
    const auto nb = slice(kn).ivs.find(label);
    if (nb == slice(kn).ivs.end()) continue;
    double h = dt / 1024;
    Strip st;
    st.label = label;
    Slice sl;
    sl.t = ts + sg * h;
    sl.x = task_.x(sl.t);
    Intervals Ia;
    std::vector<char> mask;
    for (const auto& arc : arcs_at(sl.t, nullptr)) {
      if (arc.label != label) continue;
      st.psi_a = arc.a;
      st.delta = arc.b - arc.a;
      Ia = feasible_intervals(sl.t, arc);
      for (const auto& iv : Ia) {
        bool carries = false;
        for (int m = 0; m <= 100 && !carries; ++m) {
          Vec6 q;
          if (!strip_config(sl, st, iv.first + (iv.second - iv.first) * m / 100, &q)) continue;
          const Vec6 p = actuator(r_, q);
          for (int a = line.n / 4; a <= (3 * line.n) / 4 && a < line.n && !carries; ++a)
            carries = wrap_.diff(p, phi_[line.first + a]).cwiseAbs().maxCoeff() <= kLineReach;
        }
        mask.push_back(carries);
      }
    }
    double ta = sl.t;
    bool any = std::find(mask.begin(), mask.end(), 1) != mask.end();
    while (any && h < dt) {
      h *= 2;
      const bool last = h >= dt;  // the last step lands on the neighbouring slice's intervals
      const double tb = ts + sg * std::min(h, dt);
      const Intervals Ib = last ? nb->second : intervals_of(tb, label);
      const Conn cn = connect(label, ta, Ia, tb, Ib, 0);
      std::vector<char> mb(Ib.size(), 0);
      for (size_t i = 0; i < Ia.size(); ++i)
        if (mask[i])
          for (size_t j = 0; j < Ib.size(); ++j) mb[j] |= cn[i][j];
      Ia = Ib;
      mask = mb;
      ta = tb;
      any = std::find(mask.begin(), mask.end(), 1) != mask.end();
    }
    if (h >= dt)
      for (size_t j = 0; j < mask.size(); ++j)
        if (mask[j]) out.insert({label, static_cast<int>(j)});
  }
  return out;
}

void ElbowSolver::build_pairs() {
  pairs_.assign(N(), {});
  edges_ = 0;
  std::vector<WindowRun> runs;
  for (int k = 0; k < N(); ++k) {
    const Slice& s0 = slice(k);
    const Slice& s1 = slice(k + 1);
    const double Bd = bound(k);
    // Line halves of slice k (continued forwards) and of slice k+1 (backwards):
    // the intervals they reach at the other slice, computed once per half.
    std::vector<std::set<std::pair<int, int>>> reach0(s0.strips.size()), reach1(s1.strips.size());
    for (size_t a = 0; a < s0.strips.size(); ++a)
      if (s0.strips[a].label < 0) reach0[a] = line_reach(k, s0.strips[a], true);
    for (size_t b = 0; b < s1.strips.size(); ++b)
      if (s1.strips[b].label < 0) reach1[b] = line_reach((k + 1) % N(), s1.strips[b], false);
    // Interval connectivity of each manifold over the step.
    const double tb = k + 1 < N() ? s1.t : 1.0;
    std::map<int, Conn> conn_of;
    for (const auto& [label, Ia] : s0.ivs) {
      const auto it = s1.ivs.find(label);
      if (it != s1.ivs.end()) conn_of[label] = connect(label, s0.t, Ia, tb, it->second, 0);
    }
    for (int a = 0; a < static_cast<int>(s0.strips.size()); ++a)
      for (int b = 0; b < static_cast<int>(s1.strips.size()); ++b) {
        const Strip& A = s0.strips[a];
        const Strip& B = s1.strips[b];
        bool conn = false;
        if (A.label >= 0 && B.label >= 0 && A.label == B.label) {
          const auto it = conn_of.find(A.label);
          conn = it != conn_of.end() && it->second[A.iv][B.iv];
        } else if (A.label < 0 && B.label >= 0) {
          conn = reach0[a].count({B.label, B.iv}) > 0;
        } else if (A.label >= 0 && B.label < 0) {
          conn = reach1[b].count({A.label, A.iv}) > 0;
        }
        if (!conn) continue;
        Pair P;
        P.from = a;
        P.to = b;
        make_windows(A, B, Bd, &P.lo, &P.hi, &runs, nullptr);
        make_windows(B, A, Bd, &P.rlo, &P.rhi, nullptr, &runs);
        for (int i = 0; i < A.n; ++i) edges_ += std::max(0, P.hi[i] - P.lo[i]) + 1;
        pairs_[k].push_back(std::move(P));
      }
  }
}

// min over sigma in [0,1] of 0.5 |d0 + sigma (d1 - d0)|^2 / dt + v0 + sigma (v1 - v0).
[[gnu::always_inline]] inline double seg_min(const Vec6& d0, const Vec6& d1, double v0, double v1, double dt, double* sig) {
  if (!(v0 < kInfD)) {
    *sig = 1;
    return v1 < kInfD ? 0.5 * d1.squaredNorm() / dt + v1 : kInfD;
  }
  if (!(v1 < kInfD)) {
    *sig = 0;
    return 0.5 * d0.squaredNorm() / dt + v0;
  }
  const Vec6 e = d1 - d0;
  // sigma = clamp(num / ee, 0, 1), dividing only when the minimum is inside the
  // segment (most segments of a window end clamped). At sigma = 0 the general
  // formula below gives 0.5 |d0|^2 / dt + v0 exactly (it adds signed zeros only).
  const double num = -(d0.dot(e) + (v1 - v0) * dt);
  if (!(num > 0)) {
    *sig = 0;
    return 0.5 * d0.squaredNorm() / dt + v0;
  }
  const double ee = e.squaredNorm();
  const double s = ee > 0 ? (num >= ee ? 1.0 : std::min(num / ee, 1.0)) : 0.0;
  *sig = s;
  const Vec6 d = d0 + s * e;
  return 0.5 * d.squaredNorm() / dt + v0 + s * (v1 - v0);
}

// Cheapest step from point p onto the polyline of strip nodes first+lo .. first+hi
// carrying values val[lo..hi] (indexed as the strip): seg_min on each segment, the
// node itself when the window is one node wide; +inf when nothing is reachable.
// The one relaxation both passes use (backward: p in slice k, the polyline in k+1;
// forward: the reverse).
// A segment with +inf at both ends (unreachable, or outside the tube of a pruned
// pass) costs +inf (seg_min): it is skipped without computing its differences;
// the minimum over the rest is the same number.
double ElbowSolver::window_min(const Vec6& p, int first, int lo, int hi, const double* val, double dt) const {
  if (lo == hi) return val[lo] < kInfD ? 0.5 * wrap_.diff(phi_[first + lo], p).squaredNorm() / dt + val[lo] : kInfD;
  double best = kInfD;
  Vec6 dprev = Vec6::Zero();
  int have = -1;  // the node whose difference dprev holds
  for (int j = lo; j < hi; ++j) {
    if (!(val[j] < kInfD) && !(val[j + 1] < kInfD)) continue;
    if (have != j) dprev = wrap_.diff(phi_[first + j], p);
    const Vec6 dnext = wrap_.diff(phi_[first + j + 1], p);
    double sg;
    best = std::min(best, seg_min(dprev, dnext, val[j], val[j + 1], dt, &sg));
    dprev = dnext;
    have = j + 1;
  }
  return best;
}

// Backward semi-Lagrangian pass: V[k] from V[k+1], k = N-1 .. 0 (V[N] given).
// With F and Bk: nodes outside the tube F + Bk <= ub, and values with F + V > ub,
// are set to +inf. only_start >= 0: at slice 0 only that node is computed.
void ElbowSolver::backward(Values* V, const Values* F, const Values* Bk, double ub, int only_start) const {
  const double tol = ub * (1 + 1e-9) + 1e-12;
  for (int k = N() - 1; k >= 0; --k) {
    const Slice& s0 = slice(k);
    const Slice& s1 = slice(k + 1);
    std::vector<double>& v = (*V)[k];
    const std::vector<double>& vn = (*V)[k + 1];
    v.assign(s0.nnodes, kInfD);
    const double dt = dt_[k];
    for (const Pair& P : pairs_[k]) {
      const Strip& A = s0.strips[P.from];
      const Strip& B = s1.strips[P.to];
      for (int a = 0; a < A.n; ++a) {
        const int ga = A.first + a, la = ga - s0.node0;
        if (k == 0 && only_start >= 0 && la != only_start) continue;
        if (F && (*F)[k][la] + (*Bk)[k][la] > tol) continue;
        const int lo = P.lo[a], hi = P.hi[a];
        if (lo > hi) continue;
        const double* vb = vn.data() + (B.first - s1.node0);
        v[la] = std::min(v[la], window_min(phi_[ga], B.first, lo, hi, vb, dt));
      }
    }
    if (F)
      for (int la = 0; la < s0.nnodes; ++la)
        if ((*F)[k][la] + v[la] > tol) v[la] = kInfD;
  }
}

// Forward pass with free start: F[0] given, F[k+1] from F[k].
void ElbowSolver::forward(Values* F) const {
  for (int k = 0; k < N(); ++k) {
    const Slice& s0 = slice(k);
    const Slice& s1 = slice(k + 1);
    const std::vector<double>& f = (*F)[k];
    std::vector<double>& fn = (*F)[k + 1];
    fn.assign(s1.nnodes, kInfD);
    const double dt = dt_[k];
    for (const Pair& P : pairs_[k]) {
      const Strip& A = s0.strips[P.from];
      const Strip& B = s1.strips[P.to];
      const double* fa = f.data() + (A.first - s0.node0);
      for (int b = 0; b < B.n; ++b) {
        const int lb = B.first + b - s1.node0;
        const int lo = P.rlo[b], hi = P.rhi[b];
        if (lo > hi) continue;
        fn[lb] = std::min(fn[lb], window_min(phi_[B.first + b], A.first, lo, hi, fa, dt));
      }
    }
  }
}

// Forward extraction of the path that follows the value V from start node `start`
// (local index at slice 0): at each slice the continuous polyline point minimising
// step cost + interpolated value of the next slice.
std::vector<Point> ElbowSolver::extract(const Values& V, int start) const {
  std::vector<Point> pts;
  const Slice& s0 = slice(0);
  Point cur;
  for (int a = 0; a < static_cast<int>(s0.strips.size()); ++a) {
    const Strip& st = s0.strips[a];
    if (start >= st.first - s0.node0 && start < st.first - s0.node0 + st.n) {
      cur.strip = a;
      cur.j = start - (st.first - s0.node0);
      cur.sigma = 0;
    }
  }
  pts.push_back(cur);
  for (int k = 0; k < N(); ++k) {
    const Slice& sa = slice(k);
    const Slice& sb = slice(k + 1);
    const Strip& A = sa.strips[cur.strip];
    const int j1 = std::min(cur.j + 1, A.n - 1);
    const Vec6 pa = phi_[A.first + cur.j] + cur.sigma * wrap_.diff(phi_[A.first + j1], phi_[A.first + cur.j]);
    const double dt = dt_[k];
    double best = kInfD;
    Point nb = cur;
    for (const Pair& P : pairs_[k]) {
      if (P.from != cur.strip) continue;
      const Strip& B = sb.strips[P.to];
      int lo = P.lo[cur.j], hi = P.hi[cur.j];
      if (P.lo[j1] <= P.hi[j1]) {
        lo = lo <= hi ? std::min(lo, P.lo[j1]) : P.lo[j1];
        hi = std::max(hi, P.hi[j1]);
      }
      if (lo > hi) continue;
      const double* vb = V[k + 1].data() + (B.first - sb.node0);
      for (int j = lo; j <= hi; ++j) {
        const int jn = std::min(j + 1, hi);
        const Vec6 d0 = wrap_.diff(phi_[B.first + j], pa), d1 = wrap_.diff(phi_[B.first + jn], pa);
        double sg;
        const double c = seg_min(d0, d1, vb[j], vb[jn], dt, &sg);
        if (c < best) {
          best = c;
          nb.strip = P.to;
          nb.j = sg >= 1 ? jn : j;
          nb.sigma = sg >= 1 ? 0.0 : (jn == j ? 0.0 : sg);
        }
      }
    }
    if (!(best < kInfD)) return {};
    cur = nb;
    pts.push_back(cur);
  }
  return pts;
}

void ElbowSolver::finish_path(const std::vector<Point>& pts, CertificatePath* out) const {
  out->t.clear();
  out->q.clear();
  out->manifold.clear();
  for (int k = 0; k <= N(); ++k) {
    const Slice& s = slice(k);
    const Strip& st = s.strips[pts[k].strip];
    const int j = pts[k].j, j1 = std::min(j + 1, st.n - 1);
    double p = par_[st.first + j] + pts[k].sigma * (par_[st.first + j1] - par_[st.first + j]);
    Vec6 q;
    if (!strip_config(s, st, p, &q)) {
      p = par_[st.first + (pts[k].sigma > 0.5 ? j1 : j)];
      strip_config(s, st, p, &q);
    }
    out->t.push_back(k < N() ? s.t : 1.0);
    out->q.push_back(q);
    out->manifold.push_back(st.label >= 0 ? manifold_name(st.label) : line_name(cor_[st.cor]));
  }
  if (opt_.boundary == Boundary::kPeriodic) out->q.back() = out->q.front();
  out->cost = certificate_path_cost(r_, out->t, out->q);
  for (int jj = 0; jj < 3; ++jj) {
    double tot = 0;
    for (size_t m = 1; m < out->q.size(); ++m) {
      const double d = out->q[m][jj] - out->q[m - 1][jj];
      tot += wrap_.w[jj] ? wrap_pi(d) : d;
    }
    out->winding[jj] = static_cast<int>(std::lround(tot / kTwoPi));
  }
}

int ElbowSolver::nearest_sample(int k, const Vec6& q) const {
  const Slice& s = slice(k);
  const Vec6 p = actuator(r_, q);
  int best = -1;
  double bd = kInfD;
  for (int a = 0; a < s.nnodes; ++a) {
    const double d = wrap_.diff(phi_[s.node0 + a], p).squaredNorm();
    if (d < bd) {
      bd = d;
      best = a;
    }
  }
  return best;
}

// Builds the slices once, then solves with the speed bound vmax; when no path
// exists under it (a class may need a fast passage, e.g. with angle limits) it
// retries with 4 vmax and 16 vmax before reporting found = false.
CertificatePath ElbowSolver::run() {
  const double t0 = now_s();
  CertificatePath out;
  out.elbow = e_;
  const double c0 = thread_cpu_s();
  build_time_grid();
  for (int k = 0; k < N(); ++k) {
    if (stopped()) return out;
    build_slice(&sl_[k]);
  }
  const double slices_cpu = thread_cpu_s() - c0;
  for (int attempt = 0; attempt < 3; ++attempt) {
    vmax_ = opt_.vmax * std::pow(4.0, attempt);
    out = CertificatePath();
    out.elbow = e_;
    out.vmax = vmax_;
    const double s0 = thread_cpu_s();
    solve(&out, t0);
    out.slices_cpu_s = slices_cpu;
    out.dp_cpu_s = thread_cpu_s() - s0 - out.pairs_cpu_s;
    if (out.found || slice(0).nnodes == 0) break;
    say("no path within the speed bound; retrying with a larger one");
  }
  out.time_s = now_s() - t0;
  return out;
}

void ElbowSolver::solve(CertificatePath* outp, double t0) {
  CertificatePath& out = *outp;
  const double c0 = thread_cpu_s();
  build_pairs();
  out.pairs_cpu_s = thread_cpu_s() - c0;
  out.nodes = static_cast<long>(phi_.size());
  out.edges = edges_;
  out.slices = N();
  {
    std::ostringstream os;
    os << N() << " slices, " << out.nodes << " samples, " << out.edges << " segments per pass, "
       << refined_ << " instants refined for connectivity ("
       << now_s() - t0 << " s)";
    say(os.str());
  }
  const int n0 = slice(0).nnodes;
  Values V(N() + 1);
  if (n0 == 0) {
    return;
  }
  auto finish = [&](const Values& Vv, int start, double value) {
    const auto pts = extract(Vv, start);
    if (pts.empty()) return;
    out.found = true;
    out.value = value;
    finish_path(pts, &out);
  };
  if (opt_.boundary != Boundary::kPeriodic) {
    V[N()].assign(n0, opt_.boundary == Boundary::kFree ? 0.0 : kInfD);
    int start = 0;
    if (opt_.boundary == Boundary::kFixed) {
      V[N()][nearest_sample(0, opt_.q_end)] = 0;
      start = nearest_sample(0, opt_.q_start);
    }
    backward(&V, nullptr, nullptr, kInfD, -1);
    if (opt_.boundary == Boundary::kFree)
      start = static_cast<int>(std::min_element(V[0].begin(), V[0].end()) - V[0].begin());
    if (V[0][start] < kInfD) finish(V, start, V[0][start]);
    return;
  }
  // Periodic: lower bounds from a free-end backward and a free-start forward pass.
  Values F(N() + 1), Bk(N() + 1);
  Bk[N()].assign(n0, 0.0);
  backward(&Bk, nullptr, nullptr, kInfD, -1);
  F[0].assign(n0, 0.0);
  forward(&F);
  std::vector<int> order(n0);
  std::iota(order.begin(), order.end(), 0);
  std::vector<double> lb(n0);
  for (int s = 0; s < n0; ++s) lb[s] = std::max(Bk[0][s], F[N()][s]);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return lb[a] < lb[b]; });
  double ub = kInfD;
  int tried = 0;
  double last_say = now_s();
  for (int s : order) {
    if (!(lb[s] < kInfD)) break;
    if (!opt_.exhaustive && lb[s] >= ub) break;
    if (stopped()) {
      out.found = false;
      break;
    }
    ++tried;
    V[N()].assign(n0, kInfD);
    V[N()][s] = 0;
    if (opt_.exhaustive) backward(&V, nullptr, nullptr, kInfD, s);
    else backward(&V, &F, &Bk, ub, s);
    if (V[0][s] < ub) {
      ub = V[0][s];
      finish(V, s, ub);
    }
    if (now_s() - last_say > 2) {
      last_say = now_s();
      std::ostringstream os;
      os << tried << " starts tried, best " << ub << ", next bound " << lb[s];
      say(os.str());
    }
  }
  out.starts_tried = tried;
  out.time_s = now_s() - t0;
  std::ostringstream os;
  os << "cost " << out.cost << " (value " << out.value << "), " << tried << " of " << n0 << " starts, "
     << out.time_s << " s";
  say(os.str());
}

}  // namespace

double certificate_path_cost(const Robot& r, const std::vector<double>& t, const std::vector<Vec6>& q) {
  if (t.size() != q.size()) throw std::invalid_argument("certificate_path_cost: t and q differ in length");
  const Wrap w(r);
  double g = 0;
  for (size_t m = 1; m < q.size(); ++m) {
    const Vec6 d = w.diff(actuator(r, q[m]), actuator(r, q[m - 1]));
    g += 0.5 * d.squaredNorm() / (t[m] - t[m - 1]);
  }
  return g;
}

namespace {
void validate(const CertificateOptions& opt) {
  if (opt.nt < 4) throw std::invalid_argument("certify: nt must be >= 4");
  if (!(opt.dphi > 0) || !std::isfinite(opt.dphi)) throw std::invalid_argument("certify: dphi must be > 0");
  if (!(opt.vmax > 0) || !std::isfinite(opt.vmax)) throw std::invalid_argument("certify: vmax must be > 0");
}
}  // namespace

CertificateResult certify(const Robot& r, const Task& task, const CertificateOptions& opt,
                          const CertificateProgress& progress) {
  return certify_resolutions(r, task, {opt}, progress).front();
}

std::vector<CertificateOptions> certificate_resolutions(const CertificateOptions& base, int base_nt, double c) {
  std::vector<CertificateOptions> out;
  for (int f : {1, 2, 4}) {
    CertificateOptions o = base;
    o.nt = base_nt * f;
    o.dphi = c / o.nt;
    out.push_back(o);
  }
  return out;
}

std::vector<CertificateResult> certify_resolutions(const Robot& r, const Task& task,
                                                   const std::vector<CertificateOptions>& resolutions,
                                                   const CertificateProgress& progress) {
  if (resolutions.empty()) throw std::invalid_argument("certify: no resolution");
  for (const auto& o : resolutions) validate(o);
  const CertificateOptions& first = resolutions.front();
  std::mutex mu;
  CertificateProgress safe;
  if (progress)
    safe = [&](const std::string& s) {
      std::lock_guard<std::mutex> lock(mu);
      progress(s);
    };
  const size_t nres = resolutions.size();
  std::vector<CertificateResult> out(nres);
  for (size_t m = 0; m < nres; ++m) {
    out[m].nt = resolutions[m].nt;
    out[m].dphi = resolutions[m].dphi;
    out[m].per_elbow.resize(2);
    out[m].per_elbow[0].elbow = kElbowUp;
    out[m].per_elbow[1].elbow = kElbowDown;
  }
  // The branches are independent problems: each finds its own coregular instants,
  // then runs every resolution, coarse to fine, without waiting for the other.
  std::vector<CertificateCoregular> cor_of[2];
  auto branch = [&](int e) {
    const double t0 = now_s();
    if (safe) safe(std::string("certificate ") + elbow_name(e) + ": coregular instants...");
    cor_of[e] = certificate_coregular(r, task, e);
    const double tc = now_s() - t0;
    for (size_t m = 0; m < nres; ++m) {
      if (first.stop && first.stop->load()) return;
      if (safe) {
        std::ostringstream os;
        os << "certificate " << elbow_name(e) << ": resolution " << m + 1 << "/" << nres << " (nt "
           << resolutions[m].nt << ", dphi " << resolutions[m].dphi << ")";
        safe(os.str());
      }
      out[m].per_elbow[e] = ElbowSolver(r, task, resolutions[m], e, cor_of[e], safe).run();
      if (m == 0) out[m].per_elbow[e].time_s += tc;  // the coregular search is billed once
    }
  };
  std::vector<int> elbows;
  for (int e : {kElbowUp, kElbowDown})
    if (first.elbow < 0 || first.elbow == e) elbows.push_back(e);
  if (first.threads > 1 && elbows.size() > 1) {
    std::vector<std::thread> th;
    std::vector<std::exception_ptr> err(2);
    for (int e : elbows)
      th.emplace_back([&, e] {
        try {
          branch(e);
        } catch (...) {
          err[e] = std::current_exception();
        }
      });
    for (auto& t : th) t.join();
    for (const auto& x : err)
      if (x) std::rethrow_exception(x);
  } else {
    for (int e : elbows) branch(e);
  }
  for (size_t m = 0; m < nres; ++m) {
    CertificateResult& res = out[m];
    res.coregular = cor_of[0];
    res.coregular.insert(res.coregular.end(), cor_of[1].begin(), cor_of[1].end());
    for (const auto& p : res.per_elbow) {
      res.nodes += p.nodes;
      res.edges += p.edges;
      // The branches run side by side: a resolution takes as long as its slower branch.
      res.time_s = std::max(res.time_s, p.time_s);
      if (p.found && (!res.found || p.cost < res.cost)) {
        res.found = true;
        res.cost = p.cost;
        res.value = p.value;
        res.elbow = p.elbow;
        res.t = p.t;
        res.q = p.q;
        res.winding = p.winding;
      }
    }
  }
  return out;
}

}  // namespace vsaplan
