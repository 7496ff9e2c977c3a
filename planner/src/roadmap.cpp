// Implements roadmap.hpp (PLANNER.md 4.6).
#include "vsaplan/roadmap.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <atomic>
#include <map>
#include <memory>
#include <mutex>
#include <set>

#include "vsaplan/boundary_tracker.hpp"
#include "vsaplan/elapsed.hpp"
#include "vsaplan/instantaneous.hpp"
#include "vsaplan/parallel.hpp"

namespace vsaplan {

namespace {

struct Slice {
  double t = 0;
  std::vector<FeasiblePath> paths;
  std::vector<ManifoldArc> arcs;  ///< both elbows
};

using Links = std::set<std::pair<int, int>>;

Slice make_slice(const Robot& r, const Task& task, ManifoldRegistry& reg, double t, int samples) {
  Slice s;
  s.t = t;
  FeasibilityOptions fo;
  fo.keep_samples = samples;
  for (int e = 0; e < 2; ++e)
    for (const auto& arc : manifold_arcs(r, task.x(t), e, reg)) {
      s.arcs.push_back(arc);
      auto p = feasible_paths(r, task.x(t), arc, fo);
      s.paths.insert(s.paths.end(), p.begin(), p.end());
    }
  return s;
}

int locate(const Robot& r, const Slice& s, const Vec6& q) { return locate_on_paths(r, s.arcs, s.paths, q); }

Links link(const Robot& r, const Task& task, const Slice& a, const Slice& b) {
  Links L;
  auto move = [&](const Slice& from, const Slice& to, bool fwd) {
    for (size_t i = 0; i < from.paths.size(); ++i)
      for (const Vec6& q0 : from.paths[i].samples) {
        Vec6 q = q0;
        if (!std::isfinite(flow(r, task, from.t, to.t, q, no_locks(), std::abs(to.t - from.t) + 1)))
          continue;
        const int j = locate(r, to, q);
        if (j < 0) continue;
        if (fwd) L.insert({static_cast<int>(i), j});
        else L.insert({j, static_cast<int>(i)});
      }
  };
  move(a, b, true);
  move(b, a, false);
  return L;
}

bool trivial(const Slice& a, const Slice& b, const Links& L) {
  std::vector<int> na(a.paths.size(), 0), nb(b.paths.size(), 0);
  for (const auto& [i, j] : L) {
    na[i]++;
    nb[j]++;
    if (a.paths[i].manifold != b.paths[j].manifold) return false;
  }
  for (int v : na) if (v != 1) return false;
  for (int v : nb) if (v != 1) return false;
  return true;
}

struct Pair {
  Slice a, b;
  Links links;
};

}  // namespace

const char* node_kind_name(NodeKind k) {
  switch (k) {
    case NodeKind::kStart: return "start";
    case NodeKind::kTerminal: return "terminal";
    case NodeKind::kSingularity: return "singularity";
    case NodeKind::kJointLimit: return "joint_limit";
    case NodeKind::kPremature: return "premature";
    case NodeKind::kComplex: return "complex";
  }
  return "?";
}

std::vector<int> unexplained_terminations(const Roadmap& rm, const std::vector<Termination>& terms, double tol) {
  std::vector<int> out;
  for (size_t k = 0; k < terms.size(); ++k) {
    bool found = false;
    for (const auto& n : rm.nodes)
      found |= n.event >= 0 && n.elbow == elbow_of(terms[k].q) && std::abs(n.t - terms[k].t) < tol;
    if (!found) out.push_back(static_cast<int>(k));
  }
  return out;
}

std::vector<int> untracked_events(const Roadmap& rm, const std::vector<Termination>& terms, double tol) {
  std::vector<int> out;
  for (size_t i = 0; i < rm.nodes.size(); ++i) {
    const RoadmapNode& n = rm.nodes[i];
    if (n.kind != NodeKind::kJointLimit && n.kind != NodeKind::kPremature) continue;
    bool found = false;
    for (const auto& m : terms) found |= elbow_of(m.q) == n.elbow && std::abs(m.t - n.t) < tol;
    if (!found) out.push_back(static_cast<int>(i));
  }
  return out;
}

TrackerAgreement tracker_agreement(const Roadmap& rm, const std::vector<Termination>& terms) {
  TrackerAgreement a;
  a.terminations = static_cast<int>(terms.size());
  for (const auto& n : rm.nodes) a.events += n.kind == NodeKind::kJointLimit || n.kind == NodeKind::kPremature;
  a.unexplained = unexplained_terminations(rm, terms);
  a.untracked = untracked_events(rm, terms);
  return a;
}

Roadmap resweep_at_terminations(const Robot& r, const Task& task, const Analysis& a, const Roadmap& rm,
                                const std::vector<Termination>& terms, RoadmapOptions opt, const Progress& progress) {
  const std::vector<int> missed = unexplained_terminations(rm, terms);
  if (missed.empty()) return rm;
  // Either side, closer than the events' matching tolerance (1e-5) is wide: the
  // region the termination bounds exists on one side of it.
  for (int i : missed)
    for (double d : {-5e-6, 5e-6}) {
      const double t = terms[i].t + d;
      if (t > 0 && t < 1) opt.also_at.push_back(t);
    }
  std::sort(opt.also_at.begin(), opt.also_at.end());
  if (progress)
    progress("roadmap: " + std::to_string(missed.size()) +
             " tracker terminations between the sweep's slices, sweeping again with slices at them");
  return build_roadmap(r, task, a, opt, progress);
}

bool nodes_joined_by_planning(const Robot& r, const Task& task, const Roadmap& rm, int from, int to) {
  const RoadmapNode &A = rm.nodes[from], &B = rm.nodes[to];
  if (A.elbow != B.elbow || !(B.t_back > A.t_fwd)) return false;
  ManifoldRegistry reg;
  // Meeting instants inside the span, and several starts on each path.
  for (double frac : {0.5, 0.25, 0.75}) {
    const double tm = A.t_fwd + frac * (B.t_back - A.t_fwd);
    Slice s = make_slice(r, task, reg, tm, 0);
    std::set<int> fwd, bwd;
    const size_t na = A.fwd_samples.size(), nb = B.back_samples.size();
    for (size_t k = 0; k < std::min<size_t>(na, 5); ++k) {
      const Vec6& q0 = A.fwd_samples[(k * (na - 1)) / std::max<size_t>(1, std::min<size_t>(na, 5) - 1)];
      const BaselineResult p = instantaneous_plan(r, task, q0, A.t_fwd, tm, 5e-4);
      if (p.completed) fwd.insert(locate(r, s, p.q.back()));
    }
    for (size_t k = 0; k < std::min<size_t>(nb, 5); ++k) {
      const Vec6& q0 = B.back_samples[(k * (nb - 1)) / std::max<size_t>(1, std::min<size_t>(nb, 5) - 1)];
      const BaselineResult p = instantaneous_plan(r, task, q0, B.t_back, tm, 5e-4);
      if (p.completed) bwd.insert(locate(r, s, p.q.back()));
    }
    for (int f : fwd)
      if (f >= 0 && bwd.count(f)) return true;
  }
  return false;
}

bool same_self_motion_path(const FeasiblePath& a, const FeasiblePath& b) {
  if (a.elbow != b.elbow || a.manifold != b.manifold) return false;
  const double ma = 0.5 * (a.psi_lo + a.psi_hi), mb = 0.5 * (b.psi_lo + b.psi_hi);
  return std::abs(wrap_pi(ma - mb)) < 0.5 * ((a.psi_hi - a.psi_lo) + (b.psi_hi - b.psi_lo));
}

Roadmap build_roadmap(const Robot& r, const Task& task, const Analysis& an, const RoadmapOptions& opt,
                      const Progress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  Roadmap rm;
  // --- Sweep: slice pairs, bisected until every non-trivial one is isolated. The
  // uniform slices, and then the bisection of each consecutive pair, are computed
  // in parallel: they are independent but for the manifold numbers, which a slice
  // takes provisionally (in whatever order the threads register them) and which
  // are given afterwards in the order a sequential sweep meets them (slice 0, then
  // slice k and the slices bisecting pair (k-1, k) as they were made, k = 1, 2, ..),
  // so the roadmap does not depend on thread timing. A refinement compares
  // numbers only for equality, which the provisional ones answer alike.
  std::mutex reg_mu;
  ManifoldRegistry provisional;
  auto slice_at = [&](double t) {
    ManifoldRegistry local;
    Slice s = make_slice(r, task, local, t, opt.link_samples);
    std::lock_guard<std::mutex> lk(reg_mu);
    auto global = [&](int id) {
      const auto [e, lo, hi] = local.key(id);
      return provisional.id(e, lo, hi);
    };
    for (auto& arc : s.arcs) arc.id = global(arc.id);
    for (auto& path : s.paths) path.manifold = global(path.manifold);
    return s;
  };
  std::vector<Slice> uniform(opt.slices + 1);
  parallel_for(uniform.size(), 0, [&](size_t k) { uniform[k] = slice_at(static_cast<double>(k) / opt.slices); });
  // Per pair (k-1, k): its pairs in sweep order, and the slices its bisection made.
  std::vector<std::vector<Pair>> pairs_of(opt.slices + 1);
  std::vector<std::vector<const Slice*>> made(opt.slices + 1);
  std::vector<std::vector<std::unique_ptr<Slice>>> owned(opt.slices + 1);
  std::function<void(const Slice&, const Slice&, int, int)> refine = [&](const Slice& a, const Slice& b, int depth,
                                                                          int k) {
    Links L = link(r, task, a, b);
    // A path may change manifold only at a coregular instant, through its
    // compliance-only line: such an instant is always bisected down to min_gap, so
    // that samples on the line are moved across it in a step short enough to be exact.
    double tc = -1;  // the coregular instant inside nearest the middle, if any
    for (const auto& cv : an.coregular)
      if (cv.line_feasible && cv.t > a.t && cv.t < b.t &&
          (tc < 0 || std::abs(cv.t - 0.5 * (a.t + b.t)) < std::abs(tc - 0.5 * (a.t + b.t))))
        tc = cv.t;
    double forced = -1;  // an instant the sweep must also slice at, inside the pair
    for (double f : opt.also_at)
      if (f > a.t + opt.min_gap && f < b.t - opt.min_gap) forced = f;
    if ((trivial(a, b, L) && tc < 0 && forced < 0) || b.t - a.t <= opt.min_gap || depth > 60) {
      pairs_of[k].push_back({a, b, std::move(L)});
      return;
    }
    auto make = [&](double t) -> const Slice& {
      owned[k].push_back(std::make_unique<Slice>(slice_at(t)));
      made[k].push_back(owned[k].back().get());
      return *owned[k].back();
    };
    if (tc < 0 && forced >= 0) {
      const Slice& m = make(forced);
      refine(a, m, depth + 1, k);
      refine(m, b, depth + 1, k);
      return;
    }
    if (tc >= 0) {
      // Keep the coregular instant in the middle of a pair as it shrinks: a slice
      // at t* itself would see the compliance-only part of a path as a single psi.
      const double h = 0.5 * std::min(tc - a.t, b.t - tc);
      const Slice& m1 = make(tc - h);
      const Slice& m2 = make(tc + h);
      refine(a, m1, depth + 1, k);
      refine(m1, m2, depth + 1, k);
      refine(m2, b, depth + 1, k);
      return;
    }
    const Slice& m = make(0.5 * (a.t + b.t));
    refine(a, m, depth + 1, k);
    refine(m, b, depth + 1, k);
  };
  std::atomic<int> swept{0};
  std::mutex progress_mu;
  parallel_for(opt.slices, 0, [&](size_t i) {
    const int k = static_cast<int>(i) + 1;
    refine(uniform[k - 1], uniform[k], 0, k);
    const int n = ++swept;
    if (progress && n % 50 == 0) {
      std::lock_guard<std::mutex> lk(progress_mu);
      progress("roadmap sweep " + std::to_string(n) + "/" + std::to_string(opt.slices) + " slice pairs");
    }
  });
  // The numbers a sequential sweep gives, in the order it meets the manifolds.
  ManifoldRegistry reg = an.registry;
  std::vector<int> final_id(provisional.size(), -1);
  auto number = [&](const Slice& s) {
    for (const auto& arc : s.arcs) {
      const auto [e, lo, hi] = provisional.key(arc.id);
      final_id[arc.id] = reg.id(e, lo, hi);
    }
  };
  number(uniform[0]);
  for (int k = 1; k <= opt.slices; ++k) {
    number(uniform[k]);
    for (const Slice* s : made[k]) number(*s);
  }
  auto renumber = [&](Slice& s) {
    for (auto& arc : s.arcs) arc.id = final_id[arc.id];
    for (auto& path : s.paths) path.manifold = final_id[path.manifold];
  };
  std::vector<Pair> pairs;
  for (auto& v : pairs_of)
    for (auto& pr : v) {
      renumber(pr.a);
      renumber(pr.b);
      pairs.push_back(std::move(pr));
    }
  const Slice first = [&] {
    Slice s = uniform.front();
    renumber(s);
    return s;
  }();
  Slice prev = uniform.back();
  renumber(prev);
  rm.slices_used = static_cast<int>(pairs.size()) + 1;
  rm.also_at = opt.also_at;

  // --- Graph: each path carries its open edges (one per node it can be reached from).
  struct Open {
    int from;
    std::vector<int> manifolds;
    std::vector<double> change_t;
    std::vector<double> t;
    std::vector<Vec6> q;
  };
  int next_strip = 0, next_event = 0;
  double t_back_now = 0, t_fwd_now = 0;  // the slice pair being turned into nodes
  auto add_node = [&](double t, NodeKind kind, int elbow, int event, const FeasiblePath* back,
                      const FeasiblePath* fwd, int bs, int fs) {
    RoadmapNode n;
    n.id = static_cast<int>(rm.nodes.size());
    n.t = t;
    n.kind = kind;
    n.elbow = elbow;
    n.event = event;
    n.back_manifold = back ? back->manifold : -1;
    n.fwd_manifold = fwd ? fwd->manifold : -1;
    n.back_strip = bs;
    n.fwd_strip = fs;
    n.q_mid = fwd ? fwd->q_mid : back->q_mid;
    n.psi = psi_of(n.q_mid);
    if (back) n.back_samples = back->samples;
    if (fwd) n.fwd_samples = fwd->samples;
    n.t_back = t_back_now;
    n.t_fwd = t_fwd_now;
    rm.nodes.push_back(n);
    return n.id;
  };
  auto close = [&](const Open& o, int to, int strip) {
    RoadmapEdge e;
    e.from = o.from;
    e.to = to;
    e.strip = strip;
    e.manifolds = o.manifolds;
    e.change_t = o.change_t;
    e.t = o.t;
    e.q = o.q;
    rm.edges.push_back(std::move(e));
  };
  std::vector<std::vector<Open>> open(first.paths.size());
  std::vector<int> strip_id(first.paths.size());
  std::vector<int> start_node(first.paths.size());
  for (size_t i = 0; i < first.paths.size(); ++i) {
    strip_id[i] = next_strip++;
    start_node[i] = add_node(0.0, NodeKind::kStart, first.paths[i].elbow, -1, nullptr, &first.paths[i], -1, strip_id[i]);
    open[i].push_back({start_node[i], {first.paths[i].manifold}, {}, {0.0}, {first.paths[i].q_mid}});
  }
  for (const Pair& p : pairs) {
    t_back_now = p.a.t;
    t_fwd_now = p.b.t;
    const size_t na = p.a.paths.size(), nb = p.b.paths.size();
    std::vector<std::vector<int>> outs(na), ins(nb);
    for (const auto& [i, j] : p.links) {
      outs[i].push_back(j);
      ins[j].push_back(i);
    }
    std::vector<std::vector<Open>> nopen(nb);
    std::vector<int> nstrip(nb, -1);
    std::vector<bool> done_a(na, false);
    // Components of the bipartite link graph between the two slices.
    for (size_t i0 = 0; i0 < na + nb; ++i0) {
      std::set<int> A, B;
      if (i0 < na) {
        if (done_a[i0]) continue;
        A.insert(static_cast<int>(i0));
      } else {
        const int j = static_cast<int>(i0 - na);
        if (!ins[j].empty() || nstrip[j] >= 0) continue;
        B.insert(j);  // a path born here
      }
      for (bool grew = true; grew;) {
        grew = false;
        for (int i : A) for (int j : outs[i]) grew |= B.insert(j).second;
        for (int j : B) for (int i : ins[j]) grew |= A.insert(i).second;
      }
      for (int i : A) done_a[i] = true;
      const double tm = 0.5 * (p.a.t + p.b.t);
      if (A.size() == 1 && B.size() == 1) {
        const int i = *A.begin(), j = *B.begin();
        nstrip[j] = strip_id[i];
        nopen[j] = std::move(open[i]);
        const int mi = p.a.paths[i].manifold, mj = p.b.paths[j].manifold;
        for (auto& o : nopen[j]) {
          if (mi != mj) {
            o.manifolds.push_back(mj);
            o.change_t.push_back(tm);
          }
          o.t.push_back(p.b.t);
          o.q.push_back(p.b.paths[j].q_mid);
        }
        if (mi != mj) {
          IdChange c;
          c.t = tm;
          c.elbow = p.a.paths[i].elbow;
          c.from = mi;
          c.to = mj;
          for (const auto& cv : an.coregular)
            c.at_coregular |= cv.elbow == c.elbow && cv.line_feasible && cv.t >= p.a.t - 1e-12 &&
                              cv.t <= p.b.t + 1e-12;
          rm.id_changes.push_back(c);
        }
        continue;
      }
      const int ev = next_event++;
      const int elbow = A.empty() ? p.b.paths[*B.begin()].elbow : p.a.paths[*A.begin()].elbow;
      NodeKind kind = NodeKind::kComplex;
      bool at_sing = false;
      for (const auto& cv : an.coregular)
        at_sing |= cv.elbow == elbow && cv.singularity_feasible && cv.t >= p.a.t - 1e-12 && cv.t <= p.b.t + 1e-12;
      if (A.size() + B.size() == 1) kind = NodeKind::kPremature;
      else if ((A.size() == 1 && B.size() == 2) || (A.size() == 2 && B.size() == 1)) kind = NodeKind::kJointLimit;
      else if (A.size() == 2 && B.size() == 2 && at_sing) kind = NodeKind::kSingularity;
      for (int j : B) nstrip[j] = next_strip++;
      if (B.empty()) {
        const int i = *A.begin();
        const int n = add_node(tm, kind, elbow, ev, &p.a.paths[i], nullptr, strip_id[i], -1);
        for (const auto& o : open[i]) close(o, n, strip_id[i]);
      } else if (A.empty()) {
        const int j = *B.begin();
        const int n = add_node(tm, kind, elbow, ev, nullptr, &p.b.paths[j], -1, nstrip[j]);
        nopen[j].push_back({n, {p.b.paths[j].manifold}, {}, {p.b.t}, {p.b.paths[j].q_mid}});
      } else {
        for (int i : A)
          for (int j : outs[i]) {
            const int n = add_node(tm, kind, elbow, ev, &p.a.paths[i], &p.b.paths[j], strip_id[i], nstrip[j]);
            for (const auto& o : open[i]) close(o, n, strip_id[i]);
            nopen[j].push_back({n, {p.b.paths[j].manifold}, {}, {p.b.t}, {p.b.paths[j].q_mid}});
          }
      }
    }
    open = std::move(nopen);
    strip_id = std::move(nstrip);
  }
  // Terminal nodes at t=1.
  t_back_now = t_fwd_now = 1.0;
  std::vector<int> terminal_node(open.size());
  for (size_t j = 0; j < open.size(); ++j) {
    terminal_node[j] = add_node(1.0, NodeKind::kTerminal, prev.paths[j].elbow, -1, &prev.paths[j], nullptr, strip_id[j], -1);
    for (const auto& o : open[j]) close(o, terminal_node[j], strip_id[j]);
  }
  // Routes: depth-first over the DAG from every start node.
  std::vector<std::vector<int>> out_edges(rm.nodes.size());
  for (size_t e = 0; e < rm.edges.size(); ++e) out_edges[rm.edges[e].from].push_back(static_cast<int>(e));
  std::map<int, int> terminal_path;  // node -> index into prev.paths
  for (size_t j = 0; j < terminal_node.size(); ++j) terminal_path[terminal_node[j]] = static_cast<int>(j);
  for (size_t s = 0; s < start_node.size(); ++s) {
    Route cur;
    cur.elbow = first.paths[s].elbow;
    cur.nodes.push_back(start_node[s]);
    std::function<void(int)> dfs = [&](int n) {
      if (rm.truncated) return;
      auto it = terminal_path.find(n);
      if (it != terminal_path.end()) {
        Route done = cur;
        done.cyclic = same_self_motion_path(first.paths[s], prev.paths[it->second]);
        rm.route_count[done.elbow]++;
        if (done.cyclic) rm.cyclic_count[done.elbow]++;
        if (static_cast<long>(rm.routes.size()) < opt.max_routes) rm.routes.push_back(std::move(done));
        else rm.truncated = true;
        return;
      }
      for (int e : out_edges[n]) {
        cur.edges.push_back(e);
        cur.nodes.push_back(rm.edges[e].to);
        dfs(rm.edges[e].to);
        cur.edges.pop_back();
        cur.nodes.pop_back();
      }
    };
    dfs(start_node[s]);
  }
  rm.time_s = seconds_since(t0);
  return rm;
}

}  // namespace vsaplan
