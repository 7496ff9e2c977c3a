// Implements boundary_tracker.hpp (PLANNER.md 4.5).
#include "vsaplan/boundary_tracker.hpp"

#include <cmath>

#include "vsaplan/parallel.hpp"

namespace vsaplan {

namespace {

// Signed distance of variable i to limit side `upper` (actuator units), > 0 inside.
double var_margin(const Robot& r, const Vec6& q, int i, bool upper) {
  if (i < 3) return upper ? r.q_hi[i] - q[i] : q[i] - r.q_lo[i];
  if (!(q[i] > 0)) return upper ? 1.0 : -1.0;
  const double p = std::log(q[i]);
  return (upper ? std::log(r.q_hi[i]) - p : p - std::log(r.q_lo[i])) / r.vsa.xi;
}

bool at_upper(const Robot& r, const Vec6& q, int i) {
  return std::abs(var_margin(r, q, i, true)) < std::abs(var_margin(r, q, i, false));
}

// The first unlocked variable outside its limits (and which side), or -1.
int violated(const Robot& r, const Vec6& q, const LockMask& lock, bool* upper) {
  int worst = -1;
  double wm = -1e-12;
  for (int i = 0; i < 6; ++i) {
    if (lock[i]) continue;
    for (bool up : {false, true}) {
      const double m = var_margin(r, q, i, up);
      if (m < wm) {
        wm = m;
        worst = i;
        *upper = up;
      }
    }
  }
  return worst;
}

// Pins a locked variable exactly at its limit (the tracker's pre-saturation).
void pin(const Robot& r, Vec6& q, int i, bool upper) {
  q[i] = upper ? r.q_hi[i] : r.q_lo[i];
}

// Moves along the free self-motion at t by +-h (actuator length) and projects back.
bool self_motion_probe(const Robot& r, const Task& task, double t, const Vec6& q, double h, Vec6* out) {
  const Mat56 J = jacobian(r, q);
  const Vec6 wih = actuator_gain(r, q).cwiseInverse();
  Eigen::FullPivLU<Mat56> lu(J * wih.asDiagonal());
  if (lu.dimensionOfKernel() < 1) return false;
  const Vec6 n = wih.asDiagonal() * lu.kernel().col(0).normalized();
  Vec6 qq = q + h * n;
  if (!(qq.tail<3>().minCoeff() > 0)) return false;
  if (!(project_onto_task(r, task, t, qq, no_locks(), 6) < 1e-10)) return false;
  *out = qq;
  return true;
}

}  // namespace

const char* end_kind_name(EndKind k) {
  switch (k) {
    case EndKind::kTaskEnd: return "task_end";
    case EndKind::kPremature: return "premature";
    case EndKind::kJointLimit: return "joint_limit";
    case EndKind::kFailed: return "failed";
  }
  return "?";
}

Track track_boundary(const Robot& r, const Task& task, const Vec6& q0, double t0, int dir, int var,
                     const TrackerOptions& opt) {
  Track tr;
  tr.t0 = t0;
  tr.dir = dir;
  tr.start_var = var;
  LockMask lock = no_locks();
  lock[var] = true;
  Vec6 q = q0;
  bool up = at_upper(r, q, var);
  pin(r, q, var, up);
  project_onto_task(r, task, t0, q, lock, 6);
  double t = t0, dt = opt.dt;
  tr.t.push_back(t);
  tr.q.push_back(q);
  const double t_end = dir > 0 ? 1.0 : 0.0;
  int locked = var;
  for (int guard = 0; guard < 2000000; ++guard) {
    if ((t_end - t) * dir <= 1e-15) {
      tr.end = {EndKind::kTaskEnd, t, q, {locked}};
      return tr;
    }
    const double h = dir * std::min(dt, std::abs(t_end - t));
    Vec6 qn = q;
    double sig = 0;
    const double res = flow_step(r, task, t, h, qn, lock, &sig);
    const bool bad = !std::isfinite(res) || res > 1e-8 || sig < opt.sigma_tol;
    bool vup = false;
    const int v = bad ? -1 : violated(r, qn, lock, &vup);
    if (bad || v >= 0) {
      if (dt > opt.dt_min) {
        dt *= 0.5;  // locate the event: a fold or another limit
        continue;
      }
      if (v >= 0) {
        // Corner: swap the lock if the first variable then moves back inside.
        LockMask alt = no_locks();
        alt[v] = true;
        Vec6 qs = q;
        const Vec6 vel = sns_velocity(r, task, t, qs, alt) * dir;
        const double dm = up ? -vel[locked] : vel[locked];  // d(margin of old var)/d(dir t)
        if (dm > 0) {
          lock = alt;
          locked = v;
          up = vup;
          dt = opt.dt;
          continue;
        }
        tr.end = {EndKind::kPremature, t, q, {locked, v}};
        return tr;
      }
      // Fold (rank(J S) < 5 with one saturated variable): probe the free self-motion.
      Vec6 qa, qb;
      const double hp = 1e-4;
      const bool okA = self_motion_probe(r, task, t, q, hp, &qa) && limit_margin(r, qa) > 0;
      const bool okB = self_motion_probe(r, task, t, q, -hp, &qb) && limit_margin(r, qb) > 0;
      tr.end = {okA && okB ? EndKind::kJointLimit : EndKind::kPremature, t, q, {locked}};
      return tr;
    }
    t += h;
    q = qn;
    pin(r, q, locked, up);
    tr.max_residual = std::max(tr.max_residual, res);
    tr.t.push_back(t);
    tr.q.push_back(q);
    dt = std::min(opt.dt, dt * 2);
  }
  tr.end = {EndKind::kFailed, t, q, {locked}};
  return tr;
}

std::vector<Track> track_all_boundaries(const Robot& r, const Task& task, const Analysis& a,
                                        const TrackerOptions& opt) {
  // The starts, in report order; the tracks are independent, so they run on all cores.
  struct Start {
    Vec6 q;
    double t;
    int dir, var;
    const char* origin;
  };
  std::vector<Start> starts;
  auto from_paths = [&](const std::vector<FeasiblePath>& paths, double t, int dir, const char* origin) {
    for (const auto& p : paths)
      for (int side = 0; side < 2; ++side) {
        const Saturation& s = side ? p.sat_hi : p.sat_lo;
        if (s.var < 0) continue;
        starts.push_back({side ? p.q_hi : p.q_lo, t, dir, s.var, origin});
      }
  };
  from_paths(a.feasible_t0, 0.0, 1, "t=0");
  from_paths(a.feasible_t1, 1.0, -1, "t=1");
  ManifoldRegistry reg = a.registry;
  for (const auto& cv : a.coregular) {
    std::vector<FeasiblePath> paths = feasible_paths(r, task.x(cv.t), reg);
    // The ends of the compliance-only line, where qc_i or qc_j saturates.
    if (cv.line_feasible)
      for (double s : {cv.s_lo, cv.s_hi}) {
        FeasiblePath p;
        p.q_lo = cv.q_at(s);
        limit_margin(r, p.q_lo, &p.sat_lo.var, &p.sat_lo.upper);
        paths.push_back(p);
      }
    for (int dir : {1, -1}) {
      std::vector<FeasiblePath> near;
      for (const auto& p : paths)
        if (p.elbow == cv.elbow) near.push_back(p);
      from_paths(near, cv.t, dir, "coregular");
    }
  }
  std::vector<Track> out(starts.size());
  parallel_for(starts.size(), 0, [&](size_t i) {
    const Start& st = starts[i];
    out[i] = track_boundary(r, task, st.q, st.t, st.dir, st.var, opt);
    out[i].origin = st.origin;
  });
  return out;
}

std::vector<Termination> merge_terminations(const Robot& r, const std::vector<Track>& tracks) {
  std::vector<Termination> out;
  for (const auto& tr : tracks) {
    if (tr.end.kind == EndKind::kTaskEnd) continue;
    bool merged = false;
    for (auto& m : out)
      if (m.kind == tr.end.kind && std::abs(m.t - tr.end.t) < 1e-5 && actuator_distance(r, m.q, tr.end.q) < 1e-3) {
        m.tracks++;
        merged = true;
        break;
      }
    if (!merged) out.push_back({tr.end.kind, tr.end.t, tr.end.q, tr.end.saturated, 1});
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.t < b.t; });
  return out;
}

BaselineResult instantaneous_plan(const Robot& r, const Task& task, const Vec6& q0, double t0, double t1,
                                  double dt) {
  BaselineResult b;
  b.q0 = q0;
  b.elbow = elbow_of(q0);
  LockMask lock = no_locks();
  std::array<bool, 6> up{};
  Vec6 q = q0;
  double t = t0;
  const double dir = t1 >= t0 ? 1.0 : -1.0;
  auto speed2 = [&](const Vec6& qq, double tt) {
    const Vec6 v = actuator_gain(r, qq).cwiseProduct(sns_velocity(r, task, tt, qq, lock));
    return v.squaredNorm();
  };
  b.t.push_back(t);
  b.q.push_back(q);
  double s_prev = speed2(q, t);
  const int n = static_cast<int>(std::ceil(std::abs(t1 - t0) / dt - 1e-9));
  for (int k = 0; k < n; ++k) {
    const double h = dir * std::min(dt, std::abs(t1 - t));
    // Release saturated variables whose unsaturated motion points back inside (SNS).
    for (int i = 0; i < 6; ++i) {
      if (!lock[i]) continue;
      LockMask l2 = lock;
      l2[i] = false;
      const Vec6 v = dir * sns_velocity(r, task, t, q, l2);
      if (up[i] ? v[i] < 0 : v[i] > 0) lock = l2;
    }
    Vec6 qn = q;
    double sig = 0;
    double res = flow_step(r, task, t, h, qn, lock, &sig);
    bool vup = false;
    int v = std::isfinite(res) ? violated(r, qn, lock, &vup) : -1;
    int tries = 0;
    while (std::isfinite(res) && v >= 0 && tries++ < 6) {
      // Saturate the offending variable and redo the step.
      lock[v] = true;
      up[v] = vup;
      pin(r, q, v, vup);
      project_onto_task(r, task, t, q, lock, 6);
      qn = q;
      res = flow_step(r, task, t, h, qn, lock, &sig);
      v = std::isfinite(res) ? violated(r, qn, lock, &vup) : -1;
    }
    if (!std::isfinite(res) || res > 1e-6 || sig < 1e-9 || v >= 0) {
      b.stopped_because = v >= 0 ? "limits cannot be kept (too many saturated variables)"
                                 : "rank(J S) < 5: no motion keeps the task";
      b.t_end = t;
      return b;
    }
    for (int i = 0; i < 6; ++i)
      if (lock[i]) pin(r, qn, i, up[i]);
    const double s_next = speed2(qn, t + h);
    b.cost += 0.25 * (s_prev + s_next) * std::abs(h);  // trapezoid of 0.5 |dphi/dt|^2
    s_prev = s_next;
    t += h;
    q = qn;
    b.t.push_back(t);
    b.q.push_back(q);
  }
  b.t_end = t1;
  b.completed = true;
  b.closure_error = actuator_distance(r, q, q0);
  b.closed = b.closure_error < 1e-3;
  if (!b.closed) b.stopped_because = "does not close: q(1) != q(0)";
  return b;
}

std::vector<BaselineResult> baseline(const Robot& r, const Task& task, const Analysis& a) {
  // One independent run per feasible path at t = 0, on all cores.
  std::vector<BaselineResult> out(a.feasible_t0.size());
  parallel_for(out.size(), 0, [&](size_t i) {
    const FeasiblePath& p = a.feasible_t0[i];
    // Best start: the least instantaneous actuator speed along the path.
    Vec6 best = p.q_mid;
    double bs = INFINITY;
    for (int k = 1; k < 64; ++k) {
      const double psi = p.psi_lo + (p.psi_hi - p.psi_lo) * k / 64.0;
      const auto q = self_motion_config(r, task.x(0), psi, p.elbow);
      if (!q || !(limit_margin(r, *q) > 0)) continue;
      const double s = actuator_gain(r, *q).cwiseProduct(sns_velocity(r, task, 0, *q, no_locks())).squaredNorm();
      if (s < bs) {
        bs = s;
        best = *q;
      }
    }
    out[i] = instantaneous_plan(r, task, best);
    out[i].manifold = p.manifold;
  });
  return out;
}

}  // namespace vsaplan
