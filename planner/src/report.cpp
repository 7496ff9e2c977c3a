// Implements report.hpp.
#include "vsaplan/report.hpp"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "file_util.h"

extern char** environ;

namespace vsaplan {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {
json vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}
json sat_json(const Saturation& s) {
  static const char* names[6] = {"qp1", "qp2", "qp3", "qc1", "qc2", "qc3"};
  if (s.var < 0) return nullptr;
  return json{{"var", names[s.var]}, {"limit", s.upper ? "max" : "min"}};
}
json feasible_json(const Robot& r, const ManifoldRegistry& reg, const FeasiblePath& p) {
  return json{{"elbow", elbow_name(p.elbow)},     {"manifold", p.manifold},
              {"manifold_name", reg.name(p.manifold)},
              {"psi", {p.psi_lo, p.psi_hi}},      {"lo", {{"q", config_json(r, p.q_lo)}, {"saturated", sat_json(p.sat_lo)}}},
              {"hi", {{"q", config_json(r, p.q_hi)}, {"saturated", sat_json(p.sat_hi)}}},
              {"mid", config_json(r, p.q_mid)}};
}
}  // namespace

json config_json(const Robot& r, const Vec6& q) {
  Vec6 phi = q;
  bool pos = q[3] > 0 && q[4] > 0 && q[5] > 0;
  if (pos) phi = actuator(r, q);
  return json{{"qp", vec(q.head<3>())}, {"qc", vec(q.tail<3>())}, {"phi", pos ? vec(phi) : json(nullptr)}};
}

json analysis_json(const Robot& r, const Analysis& a) {
  json j;
  json man = json::array();
  for (int id = 0; id < a.registry.size(); ++id) {
    const auto [e, lo, hi] = a.registry.key(id);
    man.push_back({{"id", id},
                   {"elbow", elbow_name(e)},
                   {"name", a.registry.name(id)},
                   {"lower_alignment", lo < 0 ? json(nullptr) : json(AlignmentCase::from_index(lo).name())},
                   {"upper_alignment", hi < 0 ? json(nullptr) : json(AlignmentCase::from_index(hi).name())}});
  }
  j["manifolds"] = man;
  json curves = json::array();
  for (const auto& c : a.curves) {
    // Thin the samples for the file; the picture needs shape, not every step.
    json t = json::array(), psi = json::array(), alpha = json::array();
    const size_t step = std::max<size_t>(1, c.t.size() / 200);
    for (size_t k = 0; k < c.t.size(); k += step) {
      t.push_back(c.t[k]);
      psi.push_back(c.psi[k]);
      alpha.push_back(c.alpha[k]);
    }
    if ((c.t.size() - 1) % step) {
      t.push_back(c.t.back());
      psi.push_back(c.psi.back());
      alpha.push_back(c.alpha.back());
    }
    curves.push_back({{"elbow", elbow_name(c.elbow)}, {"case", c.cas.name()}, {"t", t}, {"psi", psi}, {"alpha", alpha}});
  }
  j["alignment_curves"] = curves;
  json cvs = json::array();
  for (const auto& c : a.coregular)
    cvs.push_back({{"elbow", elbow_name(c.elbow)},
                   {"case", c.cas.name()},
                   {"t", c.t},
                   {"psi", c.psi},
                   {"alpha", c.alpha},
                   {"residual", c.residual},
                   {"line", {{"qc_c", c.qc_c}, {"qc_k", c.qc_k}, {"s_range", {c.s_lo, c.s_hi}}, {"feasible", c.line_feasible},
                             {"q_lo", c.line_feasible ? config_json(r, c.q_at(c.s_lo)) : json(nullptr)},
                             {"q_hi", c.line_feasible ? config_json(r, c.q_at(c.s_hi)) : json(nullptr)}}},
                   {"singularity", {{"s", c.s_sing}, {"q", config_json(r, c.q_sing)}, {"sigma_min", c.sigma_min},
                                    {"feasible", c.singularity_feasible}}},
                   {"manifolds", {c.manifold_lo, c.manifold_hi}}});
  j["coregular_values"] = cvs;
  json f0 = json::array(), f1 = json::array();
  for (const auto& p : a.feasible_t0) f0.push_back(feasible_json(r, a.registry, p));
  for (const auto& p : a.feasible_t1) f1.push_back(feasible_json(r, a.registry, p));
  j["feasible_t0"] = f0;
  j["feasible_t1"] = f1;
  j["time_s"] = a.time_s;
  return j;
}

void write_file_atomic(const std::string& path, const std::string& text) {
  // The executor's writer (file_util.h): a fresh hidden temporary, fsync, rename,
  // directory fsync. 1 means installed and complete but the directory fsync
  // failed (durability across power loss only): not an error for a plan output.
  if (vsa_file_write_atomic(path.c_str(), text.data(), text.size()) < 0)
    throw std::runtime_error(path + ": cannot write: " + std::strerror(errno));
}

void write_surface_npy(const std::string& path, const SurfaceGrid& g) {
  std::ostringstream hdr;
  hdr << "{'descr': '<f4', 'fortran_order': False, 'shape': (2, " << g.nt << ", " << g.npsi << ", 4), }";
  std::string h = hdr.str();
  while ((10 + h.size() + 1) % 64) h += ' ';
  h += '\n';
  std::string out("\x93NUMPY\x01\x00", 8);
  out += static_cast<char>(h.size() & 0xff);
  out += static_cast<char>(h.size() >> 8);
  out += h;
  out.append(reinterpret_cast<const char*>(g.cells.data()), g.cells.size() * sizeof(float));
  write_file_atomic(path, out);
}

namespace {
fs::path exe_dir() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::current_path() : p.parent_path();
}
}  // namespace

std::string run_plot(const std::string& script, const std::string& dir) {
  const fs::path bin = exe_dir();
  std::string py = "python3";
  if (const char* e = std::getenv("VSAPLAN_PYTHON")) py = e;
  else if (fs::exists(bin / "../venv/bin/python")) py = (bin / "../venv/bin/python").string();
  fs::path sp = bin / "../share/vsaplan" / script;
  if (!fs::exists(sp)) sp = fs::path("planner/plot") / script;
  if (!fs::exists(sp)) return "plot script " + script + " not found";
  const std::string err = run_program({py, sp.string(), dir});
  return err.empty() ? "" : "plotting failed: " + err;
}

json roadmap_json(const Robot& r, const Roadmap& rm, const std::vector<Termination>& terms,
                  const std::vector<Track>& tracks) {
  json j;
  for (int e = 0; e < 2; ++e) {
    json nodes = json::array(), edges = json::array(), routes = json::array(), cyclic = json::array();
    for (const auto& n : rm.nodes) {
      if (n.elbow != e) continue;
      nodes.push_back({{"id", n.id}, {"t", n.t}, {"kind", node_kind_name(n.kind)}, {"event", n.event},
                       {"backward", {{"manifold", n.back_manifold}, {"id_number", n.back_strip}}},
                       {"forward", {{"manifold", n.fwd_manifold}, {"id_number", n.fwd_strip}}},
                       {"psi", n.psi}, {"q_mid", config_json(r, n.q_mid)}});
    }
    for (const auto& ed : rm.edges) {
      if (rm.nodes[ed.from].elbow != e) continue;
      edges.push_back({{"from", ed.from}, {"to", ed.to}, {"id_number", ed.strip}, {"manifolds", ed.manifolds}});
    }
    for (const auto& ro : rm.routes) {
      if (ro.elbow != e) continue;
      routes.push_back(ro.nodes);
      if (ro.cyclic) cyclic.push_back(ro.nodes);
    }
    j[elbow_name(e)] = {{"nodes", nodes},       {"edges", edges},
                        {"routes", routes},     {"cyclic_routes", cyclic},
                        {"route_count", rm.route_count[e]}, {"cyclic_route_count", rm.cyclic_count[e]}};
  }
  json ch = json::array();
  for (const auto& c : rm.id_changes)
    ch.push_back({{"t", c.t}, {"elbow", elbow_name(c.elbow)}, {"from", c.from}, {"to", c.to},
                  {"at_feasible_coregular_line", c.at_coregular}});
  j["id_changes"] = ch;
  json tj = json::array();
  static const char* names[6] = {"qp1", "qp2", "qp3", "qc1", "qc2", "qc3"};
  for (const auto& m : terms) {
    json sat = json::array();
    for (int v : m.saturated) sat.push_back(names[v]);
    tj.push_back({{"kind", end_kind_name(m.kind)}, {"t", m.t}, {"elbow", elbow_name(elbow_of(m.q))}, {"psi", psi_of(m.q)},
                  {"saturated", sat}, {"tracks", m.tracks}, {"q", config_json(r, m.q)}});
  }
  double worst = 0;
  for (const auto& tr : tracks) worst = std::max(worst, tr.max_residual);
  const TrackerAgreement ta = tracker_agreement(rm, terms);
  j["tracker"] = {{"tracks", tracks.size()}, {"terminations", tj}, {"max_residual", worst},
                  {"unexplained_by_roadmap", ta.unexplained}, {"untracked_roadmap_events", ta.untracked},
                  {"agrees_with_roadmap", ta.agrees()}};
  j["truncated"] = rm.truncated;
  j["slices"] = rm.slices_used;
  j["sliced_at_tracker_terminations"] = rm.also_at;
  j["time_s"] = rm.time_s;
  return j;
}

json baseline_json(const std::vector<BaselineResult>& bs) {
  json runs = json::array();
  bool any_completed = false, any_closed = false;
  double best = INFINITY;
  for (const auto& b : bs) {
    runs.push_back({{"elbow", elbow_name(b.elbow)}, {"manifold", b.manifold}, {"completed", b.completed},
                    {"closed", b.closed}, {"cost", b.cost}, {"t_end", b.t_end}, {"closure_error", b.closure_error},
                    {"stopped_because", b.stopped_because}});
    any_completed |= b.completed;
    any_closed |= b.closed;
    if (b.completed && b.closed) best = std::min(best, b.cost);
  }
  return {{"completed", any_completed}, {"closed", any_closed},
          {"cost", std::isfinite(best) ? json(best) : json(nullptr)}, {"runs", runs}};
}

std::string roadmap_dot(const Roadmap& rm, const ManifoldRegistry& reg, const std::string& title) {
  std::ostringstream d;
  // Pinned positions (neato -n2): x = t, y = psi, one band per elbow.
  const double W = 1400, H = 320;
  d << "digraph roadmap {\n  graph [label=\"" << title
    << ": bifurcation-branch roadmap (x: t from 0 to 1; y: psi; top band elbow up, bottom band elbow down)\", "
       "labelloc=t, fontsize=16, splines=false, outputorder=edgesfirst];\n"
       "  node [fontsize=8, width=0.22, height=0.22, fixedsize=true, style=filled, label=\"\"];\n"
       "  edge [arrowsize=0.5, color=\"#555555\"];\n";
  for (int e = 0; e < 2; ++e) {
    const double y0 = e == 0 ? H + 60 : 0;
    d << "  band" << e << " [shape=plaintext, style=\"\", fixedsize=false, label=\"elbow " << elbow_name(e)
      << "\", pos=\"" << -60 << "," << y0 + H / 2 << "!\"];\n";
  }
  std::map<std::pair<int, long>, int> placed;  // nodes already at a spot: spread them apart
  for (const auto& n : rm.nodes) {
    double y = (n.elbow == 0 ? H + 60 : 0) + (wrap_pi(n.psi) + M_PI) / (2 * M_PI) * H;
    const int k = placed[{n.elbow, std::lround(n.t * W / 8) * 1000 + std::lround(y / 8)}]++;
    const double x = n.t * W + 14.0 * k;
    y += 10.0 * k;
    std::string attr;
    const bool end = n.kind == NodeKind::kStart || n.kind == NodeKind::kTerminal;
    switch (n.kind) {
      case NodeKind::kStart:
      case NodeKind::kTerminal: attr = "shape=circle, fillcolor=white"; break;
      case NodeKind::kSingularity: attr = "shape=circle, fillcolor=black"; break;
      case NodeKind::kJointLimit: attr = "shape=circle, fillcolor=\"#999999\""; break;
      case NodeKind::kPremature: attr = "shape=Mcircle, fillcolor=white"; break;
      case NodeKind::kComplex: attr = "shape=diamond, fillcolor=orange"; break;
    }
    const int m = n.fwd_manifold >= 0 ? n.fwd_manifold : n.back_manifold;
    d << "  n" << n.id << " [" << attr << ", pos=\"" << x << "," << y << "!\", tooltip=\"" << node_kind_name(n.kind) << " t="
      << n.t << " " << reg.name(m) << "\", xlabel=\"" << (end ? "M" + std::to_string(m) : "")
      << "\"];\n";
  }
  for (const auto& ed : rm.edges) {
    std::string lab;
    for (size_t k = 0; k < ed.manifolds.size(); ++k) lab += (k ? "," : "") + std::string("M") + std::to_string(ed.manifolds[k]);
    d << "  n" << ed.from << " -> n" << ed.to << " [tooltip=\"" << lab << "\"];\n";
  }
  d << "}\n";
  return d.str();
}

std::string run_program(const std::vector<std::string>& argv) {
  // posix_spawnp, no shell: arguments reach the program as they are (a path with
  // quotes or spaces is just a path). Its stdout and stderr come back through a pipe.
  int fd[2];
  if (::pipe(fd) != 0) return std::string("cannot run ") + argv[0] + ": pipe: " + std::strerror(errno);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addclose(&fa, fd[0]);
  posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
  posix_spawn_file_actions_adddup2(&fa, fd[1], 2);
  posix_spawn_file_actions_addclose(&fa, fd[1]);
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, argv[0].c_str(), &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  ::close(fd[1]);
  std::string out;
  char buf[512];
  for (ssize_t n; (n = ::read(fd[0], buf, sizeof buf)) != 0;) {
    if (n < 0) {
      if (errno == EINTR) continue;
      break;
    }
    out.append(buf, static_cast<size_t>(n));
  }
  ::close(fd[0]);
  if (rc != 0) return "cannot run " + argv[0] + ": " + std::strerror(rc);
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
  return out.empty() ? argv[0] + " failed (status " + std::to_string(status) + ")" : out;
}

std::string tracker_agreement_line(const TrackerAgreement& a) {
  std::ostringstream s;
  if (a.agrees())
    s << "tracker against roadmap: all " << a.terminations << " terminations are roadmap events; ";
  else
    s << "WARNING: tracker against roadmap: " << a.unexplained.size() << " of " << a.terminations
      << " terminations are no roadmap event (an event the sweep missed: analysis.json, roadmap.tracker); ";
  s << a.untracked.size() << " of the roadmap's " << a.events
    << " joint-limit and premature nodes lie on no tracked edge (regions inside the cycle no track reaches)\n";
  return s.str();
}

std::string roadmap_summary(const Roadmap& rm, const std::vector<Termination>& terms) {
  std::ostringstream s;
  for (int e = 0; e < 2; ++e) {
    std::map<std::string, int> kinds;
    std::set<int> events;
    for (const auto& n : rm.nodes)
      if (n.elbow == e) {
        kinds[node_kind_name(n.kind)]++;
        if (n.event >= 0) events.insert(n.event);
      }
    s << "elbow " << elbow_name(e) << ": " << rm.route_count[e] << " routes, " << rm.cyclic_count[e]
      << " cyclic; nodes:";
    for (const auto& [k, c] : kinds) s << " " << k << " " << c;
    s << " (" << events.size() << " events)\n";
  }
  std::map<std::string, int> tk;
  for (const auto& t : terms) tk[end_kind_name(t.kind)]++;
  s << "boundary tracker terminations:";
  for (const auto& [k, c] : tk) s << " " << k << " " << c;
  s << "\n" << tracker_agreement_line(tracker_agreement(rm, terms));
  s << "manifold-number changes at feasible compliance-only lines: " << rm.id_changes.size() << "\n";
  if (rm.truncated) s << "WARNING: route enumeration truncated\n";
  return s.str();
}

std::string analysis_summary(const Analysis& a) {
  std::ostringstream s;
  int nman[2] = {0, 0};
  for (int id = 0; id < a.registry.size(); ++id) nman[std::get<0>(a.registry.key(id))]++;
  s << "manifolds: " << a.registry.size() << " open self-motion manifolds (up " << nman[0] << ", down " << nman[1] << ")\n";
  std::map<std::string, int> cases;
  for (const auto& c : a.curves) cases[std::string(elbow_name(c.elbow)) + " " + c.cas.name()]++;
  s << "alignment cases: " << a.curves.size() << " curves:";
  for (const auto& [k, n] : cases) s << " [" << k << (n > 1 ? " x" + std::to_string(n) : "") << "]";
  s << "\n";
  std::map<std::string, std::pair<int, int>> cv;  // case -> (count, feasible singularities)
  for (const auto& c : a.coregular) {
    auto& e = cv[std::string(elbow_name(c.elbow)) + " " + c.cas.name()];
    e.first++;
    e.second += c.singularity_feasible;
  }
  int nfs = 0;
  for (const auto& c : a.coregular) nfs += c.singularity_feasible;
  s << "coregular values: " << a.coregular.size() << " (feasible singularities " << nfs << ")\n";
  for (const auto& [k, e] : cv) s << "  " << k << ": " << e.first << " coregular, " << e.second << " feasible singularities\n";
  s << "feasible self-motion paths at t=0: " << a.feasible_t0.size() << "\n";
  for (const auto& p : a.feasible_t0)
    s << "  " << a.registry.name(p.manifold) << " psi [" << p.psi_lo << ", " << p.psi_hi << "]\n";
  return s.str();
}

}  // namespace vsaplan
