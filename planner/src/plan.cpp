// Implements plan.hpp.
#include "vsaplan/plan.hpp"

#include "vsaplan/elapsed.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <future>
#include <sstream>
#include <tuple>
#include <utility>

#include "table_writer.h"
#include "vsaplan/report.hpp"
#include "vsaplan/self_motion.hpp"

namespace vsaplan {

using nlohmann::json;

namespace {
std::string route_name(const Roadmap& rm, const ClassResult& c) {
  std::string s;
  for (size_t k = 0; k < c.nodes.size(); ++k) {
    const auto& n = rm.nodes[c.nodes[k]];
    if (k) s += " > ";
    if (n.kind == NodeKind::kStart || n.kind == NodeKind::kTerminal)
      s += "M" + std::to_string(n.kind == NodeKind::kStart ? n.fwd_manifold : n.back_manifold);
    else s += std::string(n.kind == NodeKind::kSingularity ? "S" : n.kind == NodeKind::kJointLimit ? "JL" : "PT") + "@" +
              std::to_string(n.t).substr(0, 5);
  }
  return s;
}

// Why no configuration is feasible at t = 0, for the user: out of reach on every
// self-motion (outside the workspace), or which limits exclude every configuration:
// a dense scan of psi on both elbows, repeated with one group of limits lifted at a
// time (qp_j's pair, or all of qc: a task compliance the qc limits cannot realise).
std::string explain_t0(const Robot& r, const Task& task) {
  const Vec5 x = task.x(0.0);
  const int n = 3600;
  auto scan = [&](const Robot& rr, int* reached) {
    int feasible = 0;
    if (reached) *reached = 0;
    for (int elbow = 0; elbow < 2; ++elbow)
      for (int k = 0; k < n; ++k) {
        const auto q = self_motion_config(rr, x, -M_PI + 2 * M_PI * (k + 0.5) / n, elbow);
        if (!q) continue;
        if (reached) ++*reached;
        feasible += limit_margin(rr, *q) > 0;
      }
    return feasible;
  };
  int reached = 0;
  scan(r, &reached);
  std::ostringstream o;
  o.precision(4);
  if (reached == 0) {
    o << "task: the hand position at t=0, (" << x[0] << ", " << x[1] << "), is outside the workspace: no arm "
      << "configuration reaches it (distance " << x.head<2>().norm() << " from the base, links "
      << r.l[0] << " + " << r.l[1] << " + " << r.l[2] << ")";
    return o.str();
  }
  o << "task: no feasible configuration at t=0: every self-motion violates a joint limit";
  std::vector<std::string> alone;
  for (int g = 0; g < 4; ++g) {
    Robot rr = r;
    if (g < 3) {
      rr.q_lo[g] = -Robot::kInf;
      rr.q_hi[g] = Robot::kInf;
    } else {
      for (int i = 3; i < 6; ++i) {
        rr.q_lo[i] = 1e-300;
        rr.q_hi[i] = 1e300;
      }
    }
    const int f = scan(rr, nullptr);
    if (f > 0)
      alone.push_back((g < 3 ? "robot.qp_limits[" + std::to_string(g) + "]" : std::string("robot.qc_limits")) +
                      " (without it " + std::to_string(f) + " of " + std::to_string(reached) +
                      " reachable samples of psi would be feasible)");
  }
  if (alone.empty()) {
    o << "; no single one is to blame (lifting any one group alone leaves none feasible)";
  } else {
    o << "; excluded by ";
    for (size_t i = 0; i < alone.size(); ++i) o << (i ? ", or by " : "") << alone[i];
    if (alone.size() == 1 && alone[0].rfind("robot.qc_limits", 0) == 0)
      o << ": the task compliance cannot be realised within the qc limits";
  }
  return o.str();
}
}  // namespace

Plan run_plan(const TaskFile& tf, const PlanOptions& opt, const Progress& progress) {
  const auto t_all = std::chrono::steady_clock::now();
  const Robot& r = tf.robot;
  const Task& task = tf.task;
  Plan p;
  auto phase = [&](const std::string& name, auto&& fn) {
    if (progress) progress(name);
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    p.timings[name] = seconds_since(t0);
  };
  OptimizerOptions oo = opt.optimizer;
  oo.boundary = tf.planner.boundary;
  // The certificate knows nothing of the analysis, the roadmap or the optimiser: for
  // periodic and free ends it starts at once and runs beside everything else (fixed
  // ends need the optimum's start first). A plan that stops early (bad input) stops it.
  std::atomic<bool> stop_certificate{false};
  auto certify_now = [&](CertificateOptions base) {
    const auto t0 = std::chrono::steady_clock::now();
    base.stop = &stop_certificate;
    p.certificate = certify_resolutions(r, task, certificate_resolutions(base, opt.certificate_base_nt), progress);
    return seconds_since(t0);
  };
  std::future<double> cert;
  struct StopOnExit {
    std::atomic<bool>* stop;
    ~StopOnExit() { stop->store(true); }
  };
  // Declared after `cert`, so it runs first: an exception stops the certificate
  // before the future waits for it.
  StopOnExit stop_on_exit{&stop_certificate};
  if (opt.certificate && oo.boundary != Boundary::kFixed) {
    CertificateOptions base;
    base.boundary = oo.boundary;
    cert = std::async(std::launch::async, certify_now, base);
  }
  // The surface grid is for the pictures only: it is sampled beside the roadmap
  // (below), off the path the search waits on.
  AnalysisOptions ao;
  const int grid_t = ao.grid_t, grid_psi = ao.grid_psi;
  ao.grid_t = 0;
  phase("analysis", [&] { p.analysis = analyze(r, task, ao); });
  if (p.analysis.feasible_t0.empty()) throw InputError(explain_t0(r, task));
  // The tracker (a check of the roadmap, reported), the baseline and the roadmap need
  // only the analysis: the tracker, the baseline and the surface grid run beside the
  // sweep (the tracker is the shorter of the two, so the others fill the core it frees).
  SurfaceGrid surface;
  auto beside = std::async(std::launch::async, [&] {
    auto t0 = std::chrono::steady_clock::now();
    p.tracks = track_all_boundaries(r, task, p.analysis);
    p.terminations = merge_terminations(r, p.tracks);
    const double tracker_s = seconds_since(t0);
    if (progress) progress("baseline");
    t0 = std::chrono::steady_clock::now();
    p.baseline = baseline(r, task, p.analysis);
    const double baseline_s = seconds_since(t0);
    surface = sample_surface(r, task, grid_t, grid_psi);
    return std::make_pair(tracker_s, baseline_s);
  });
  phase("roadmap", [&] { p.roadmap = build_roadmap(r, task, p.analysis, {}, progress); });
  std::tie(p.timings["tracker"], p.timings["baseline"]) = beside.get();
  // A tracker termination no event explains is an event the uniform slices
  // stepped over: the sweep runs again with slices at it (roadmap.hpp).
  const auto t_resweep = std::chrono::steady_clock::now();
  p.roadmap = resweep_at_terminations(r, task, p.analysis, p.roadmap, p.terminations, {}, progress);
  if (!p.roadmap.also_at.empty()) p.timings["roadmap_resweep"] = seconds_since(t_resweep);
  p.analysis.surface = std::move(surface);
  if (oo.boundary == Boundary::kPeriodic && p.roadmap.cyclic_count[0] + p.roadmap.cyclic_count[1] == 0) {
    std::ostringstream why;
    const int routes = p.roadmap.route_count[0] + p.roadmap.route_count[1];
    why << "task: no feasible cyclic path: ";
    if (routes) why << routes << " routes from t=0 to t=1 but none returns to its start path";
    else why << "no route from t=0 reaches t=1, every feasible self-motion path ends early";
    int pre = 0;
    for (const auto& n : p.roadmap.nodes)
      if (n.kind == NodeKind::kPremature) {
        if (pre++ < 8) why << (pre == 1 ? "; premature terminations at" : ",") << " t=" << n.t << " (" << elbow_name(n.elbow) << ")";
      }
    throw InputError(why.str());
  }
  phase("optimisation", [&] { p.classes = optimize_classes(r, task, p.analysis, p.roadmap, oo, progress, &p.search); });
  p.timings["bounds_cpu"] = p.search.bound_s;
  p.timings["local_optimisation_cpu"] = p.search.optimise_s;
  if (cert.valid()) p.timings["certificate"] = cert.get();
  p.best = optimum_of(p.classes);
  if (p.best < 0) throw InputError("task: no class could be optimised (see the roadmap)");
  p.dense = resample(r, task, p.classes[p.best].path, opt.path_rows);
  if (opt.certificate && oo.boundary == Boundary::kFixed) {
    // Fixed ends are the optimum class's own start configuration (TASK_FORMAT.md):
    // the DP is run between the same two configurations.
    CertificateOptions base;
    base.boundary = oo.boundary;
    base.q_start = p.classes[p.best].path.q.front();
    base.q_end = base.q_start;
    for (int j = 0; j < 3; ++j) base.q_end[j] += 2 * M_PI * p.classes[p.best].path.winding[j];
    p.timings["certificate"] = certify_now(base);
  }
  if (opt.certificate) {
    const double best = p.classes[p.best].cost;
    const auto& fin = p.certificate.back();
    // The DP is a search over a discretisation of the same set: it may come out a
    // little above the optimum, never clearly below it.
    const double slack = std::max(0.005 * best, p.certificate.size() > 1
                                                    ? std::abs(fin.cost - p.certificate[p.certificate.size() - 2].cost)
                                                    : 0.0);
    std::ostringstream v;
    if (!fin.found) {
      v << "certificate found no cyclic path";
    } else if (fin.cost < best - slack) {
      v << "DISAGREES: the DP found a cyclic path of cost " << fin.cost << " below the optimum " << best
        << " by more than its resolution error " << slack << " (a class was missed: a bug)";
    } else {
      p.certificate_confirms = true;
      v << "confirms: finest DP cost " << fin.cost << " vs optimum " << best << " ("
        << 100 * (fin.cost - best) / best << " %, resolution error " << slack << ")";
    }
    p.certificate_verdict = v.str();
  }
  p.timings["total"] = seconds_since(t_all);
  return p;
}

json plan_json(const TaskFile& tf, const Plan& p) {
  const Robot& r = tf.robot;
  json j;
  j["task"] = tf.planner.name;
  j["boundary"] = boundary_name(tf.planner.boundary);
  const ClassResult& b = p.classes[p.best];
  j["optimum"] = {{"cost", b.cost}, {"elbow", elbow_name(b.elbow)}, {"route", b.nodes},
                  {"route_index", b.route}, {"winding", b.path.winding}, {"nodes", b.path.t.size()}};
  for (int e = 0; e < 2; ++e) {
    double be = INFINITY;
    for (const auto& c : p.classes)
      if (c.ok && c.elbow == e) be = std::min(be, c.cost);
    j["optimum_per_elbow"][elbow_name(e)] = std::isfinite(be) ? json(be) : json(nullptr);
  }
  json cls = json::array();
  for (const auto& c : p.classes) {
    json conv = json::array();
    for (const auto& [n, g] : c.convergence) conv.push_back({{"nodes", n}, {"cost", g}});
    json optima = json::array();
    for (const auto& o : c.optima) {
      json path = json::array();
      for (size_t k = 0; k < o.q.size(); ++k) path.push_back({o.t[k], psi_of(o.q[k])});
      optima.push_back({{"cost", o.cost}, {"nodes", o.q.size()}, {"t_psi", path}});
    }
    cls.push_back({{"route", c.nodes},
                   {"route_index", c.route},
                   {"elbow", elbow_name(c.elbow)},
                   {"lower_bound", c.lower_bound},
                   {"bound_level", c.bound_level},
                   {"bounds", c.bounds},
                   {"cost", c.ok ? json(c.cost) : json(nullptr)},
                   {"true_cost", std::isfinite(c.true_cost) ? json(c.true_cost) : json(nullptr)},
                   {"culled", c.culled},
                   {"optimised", c.optimised},
                   {"local_optima", c.local_optima},
                   {"optima", optima},
                   {"time_s", c.time_s},
                   {"convergence", conv},
                   {"winding", c.path.winding},
                   {"note", c.note}});
  }
  j["classes"] = cls;
  j["search"] = {{"classes", p.classes.size()}, {"optimised", p.search.optimised}, {"culled", p.search.culled},
                 {"optimum_bound", b.lower_bound}, {"optimum_bound_level", b.bound_level}};
  json cert;
  for (const auto& c : p.certificate) {
    cert["resolutions"].push_back({{"nt", c.nt}, {"dphi", c.dphi}});
    cert["costs"].push_back(c.found ? json(c.cost) : json(nullptr));
    cert["times_s"].push_back(c.time_s);
    json pe;
    for (const auto& e : c.per_elbow) pe[elbow_name(e.elbow)] = e.found ? json(e.cost) : json(nullptr);
    cert["per_elbow"].push_back(pe);
  }
  cert["confirms"] = p.certificate_confirms;
  cert["verdict"] = p.certificate_verdict;
  j["certificate"] = cert;
  j["baseline"] = baseline_json(p.baseline);
  for (int e = 0; e < 2; ++e)
    j["roadmap"][elbow_name(e)] = {{"routes", p.roadmap.route_count[e]}, {"cyclic_routes", p.roadmap.cyclic_count[e]}};
  const TrackerAgreement ta = tracker_agreement(p.roadmap, p.terminations);
  j["roadmap"]["tracker"] = {{"terminations", ta.terminations}, {"unexplained_by_roadmap", ta.unexplained.size()},
                             {"roadmap_events", ta.events}, {"untracked_roadmap_events", ta.untracked.size()},
                             {"agrees", ta.agrees()}};
  j["timings_s"] = p.timings;
  (void)r;
  return j;
}

void write_path_csv(const Robot& r, const ClassPath& d, const std::string& path) {
  std::ostringstream o;
  o << "t,qp1,qp2,qp3,qc1,qc2,qc3,phi1,phi2,phi3,phi4,phi5,phi6\n";
  char buf[64];
  for (size_t k = 0; k < d.q.size(); ++k) {
    const Vec6 phi = actuator(r, d.q[k]);
    std::snprintf(buf, sizeof buf, "%.9f", d.t[k]);
    o << buf;
    for (int i = 0; i < 6; ++i) {
      std::snprintf(buf, sizeof buf, ",%.12g", d.q[k][i]);
      o << buf;
    }
    for (int i = 0; i < 6; ++i) {
      std::snprintf(buf, sizeof buf, ",%.12g", phi[i]);
      o << buf;
    }
    o << "\n";
  }
  write_file_atomic(path, o.str());
}

std::string write_table(const TaskFile& tf, const Plan& p, double tolerance, const std::string& path, json* rj) {
  const Robot& r = tf.robot;
  std::vector<double> u, phi;
  for (size_t k = 0; k < p.dense.q.size(); ++k) {
    u.push_back(p.dense.t[k]);
    const Vec6 ph = actuator(r, p.dense.q[k]);
    for (int i = 0; i < 6; ++i) phi.push_back(ph[i]);
  }
  vsa_writer_params wp;
  vsa_writer_params_default(&wp);
  wp.tolerance = tolerance;
  wp.cost = p.classes[p.best].cost;
  wp.task_hash = vsa_fnv1a64(tf.source.data(), tf.source.size());
  Vec6 lo, hi;
  actuator_limits(r, &lo, &hi);
  for (int i = 0; i < 6; ++i) {
    wp.pos_min[i] = lo[i];
    wp.pos_max[i] = hi[i];
  }
  vsa_writer_report rep;
  const vsa_writer_status st = vsa_table_build_file(u.data(), phi.data(), u.size(), &wp, path.c_str(), &rep);
  if (st != VSA_WRITER_OK)
    throw std::runtime_error(std::string("table writer: ") + vsa_writer_strerror(st) + ": " + rep.message);
  std::ostringstream s;
  s << "table.bin: " << rep.size_bytes << " bytes, " << rep.knot_count << " knots; max error per channel (rad):";
  for (int i = 0; i < 6; ++i) s << " " << rep.max_error[i];
  if (rj) {
    (*rj)["size_bytes"] = rep.size_bytes;
    (*rj)["knots"] = rep.knot_count;
    (*rj)["tolerance"] = tolerance;
    (*rj)["max_error"] = std::vector<double>(rep.max_error, rep.max_error + 6);
    (*rj)["max_abs_slope"] = std::vector<double>(rep.max_abs_slope, rep.max_abs_slope + 6);
    (*rj)["winding"] = std::vector<int>(rep.winding, rep.winding + 6);
    (*rj)["path_clamped_to_limits"] = p.dense.clamped;
  }
  return s.str();
}

json cycle_frames_json(const TaskFile& tf, const ClassPath& d, int frames) {
  const Robot& r = tf.robot;
  json j;
  j["task"] = tf.planner.name;
  j["cost"] = d.cost;
  Vec6 lo, hi;
  actuator_limits(r, &lo, &hi);
  json range = json::array();
  static const char* names[6] = {"qp1", "qp2", "qp3", "phi_c1", "phi_c2", "phi_c3"};
  for (int i = 0; i < 6; ++i)
    range.push_back({{"name", names[i]},
                     {"lo", std::isfinite(lo[i]) ? lo[i] : -M_PI},
                     {"hi", std::isfinite(hi[i]) ? hi[i] : M_PI},
                     {"wraps", !std::isfinite(lo[i]) && !std::isfinite(hi[i])}});
  j["actuator_range"] = range;
  json hand = json::array();
  for (int k = 0; k <= 200; ++k) {
    const Vec5 x = tf.task.x(k / 200.0);
    hand.push_back({x[0], x[1]});
  }
  j["hand_path"] = hand;
  j["reach"] = r.l.sum();
  json fr = json::array();
  const int n = static_cast<int>(d.q.size()) - 1;
  for (int f = 0; f < frames; ++f) {
    const int k = static_cast<int>(std::lround(static_cast<double>(f) * n / frames));
    const Vec6& q = d.q[k];
    const auto pts = joint_points(r, q.head<3>());
    json pj = json::array();
    for (const auto& pt : pts) pj.push_back({pt.x(), pt.y()});
    const Vec3 ch = task_compliance(twists(r, q.head<3>()), q.tail<3>());
    const Eigen::Matrix2d ct = tf.task.C(d.t[k]);
    Vec6 phi = actuator(r, q);
    for (int i = 0; i < 3; ++i)
      if (!r.has_angle_limit(i)) phi[i] = wrap_pi(phi[i]);
    json ph = json::array();
    for (int i = 0; i < 6; ++i) ph.push_back(phi[i]);
    fr.push_back({{"t", d.t[k]},
                  {"points", pj},
                  {"hand_C", {ch[0], ch[1], ch[2]}},
                  {"task_C", {ct(0, 0), ct(0, 1), ct(1, 1)}},
                  {"phi", ph}});
  }
  j["frames"] = fr;
  return j;
}

std::string plan_summary(const TaskFile& tf, const Plan& p) {
  std::ostringstream s;
  char buf[512];
  s << "task " << tf.planner.name << " (" << boundary_name(tf.planner.boundary) << "): " << p.classes.size() << " classes\n";
  std::snprintf(buf, sizeof buf, "  %-5s %-5s %-52s %10s %3s %12s %7s %8s\n", "class", "elbow", "route", "bound", "lvl",
                "cost", "optima", "time s");
  s << buf;
  for (size_t i = 0; i < p.classes.size(); ++i) {
    const auto& c = p.classes[i];
    std::string cost = c.culled ? "culled" : c.ok ? std::to_string(c.cost) : "failed";
    if (static_cast<int>(i) == p.best) cost += " *";
    std::snprintf(buf, sizeof buf, "  %-5zu %-5s %-52s %10.4f %3d %12s %7d %8.2f\n", i, elbow_name(c.elbow),
                  route_name(p.roadmap, c).substr(0, 52).c_str(), c.lower_bound, c.bound_level, cost.c_str(),
                  c.local_optima, c.time_s);
    s << buf;
  }
  const auto& b = p.classes[p.best];
  s << "search: " << p.search.optimised << " of " << p.classes.size() << " classes optimised, " << p.search.culled
    << " culled on their bounds; the optimum's bound " << b.lower_bound << " (level " << b.bound_level
    << "), its true cost " << b.true_cost << "\n";
  s << "optimum: cost " << b.cost << ", elbow " << elbow_name(b.elbow) << ", class " << p.best << ", winding ("
    << b.path.winding[0] << ", " << b.path.winding[1] << ", " << b.path.winding[2] << ")\n";
  s << tracker_agreement_line(tracker_agreement(p.roadmap, p.terminations));
  s << "convergence of the optimum:";
  for (const auto& [n, g] : b.convergence) s << " N=" << n << ": " << g;
  s << "\n";
  if (!p.certificate.empty()) {
    s << "certificate (DP):";
    for (const auto& c : p.certificate) s << " nt=" << c.nt << ": " << (c.found ? std::to_string(c.cost) : "none") << " (" << c.time_s << " s)";
    s << "\n  " << p.certificate_verdict << "\n";
  }
  double bl = INFINITY;
  int completed = 0, closed = 0;
  for (const auto& x : p.baseline) {
    completed += x.completed;
    closed += x.closed;
    if (x.completed && x.closed) bl = std::min(bl, x.cost);
  }
  s << "baseline (instantaneous): " << completed << "/" << p.baseline.size() << " runs complete the cycle, " << closed
    << " close; " << (std::isfinite(bl) ? "best closed cost " + std::to_string(bl) : std::string("no closed cyclic path")) << "\n";
  s << "timings (s):";
  for (const auto& [k, v] : p.timings) s << " " << k << " " << v;
  s << "\n";
  return s.str();
}

}  // namespace vsaplan
