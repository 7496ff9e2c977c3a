// Implements analysis.hpp.
#include "vsaplan/analysis.hpp"

#include <chrono>
#include <cmath>

#include "vsaplan/elapsed.hpp"

namespace vsaplan {

SurfaceGrid sample_surface(const Robot& r, const Task& task, int nt, int npsi) {
  SurfaceGrid g;
  g.nt = nt;
  g.npsi = npsi;
  g.cells.assign(static_cast<size_t>(2) * nt * npsi * 4, 0.0f);
  Vec3 pmax;
  for (int i = 0; i < 3; ++i) pmax[i] = std::log(r.q_hi[3 + i] / r.vsa.c0) / r.vsa.xi;
  for (int e = 0; e < 2; ++e)
    for (int it = 0; it < nt; ++it) {
      const double t = (it + 0.5) / nt;
      const Vec5 x = task.x(t);
      for (int ip = 0; ip < npsi; ++ip) {
        const double psi = -M_PI + 2 * M_PI * (ip + 0.5) / npsi;
        float* c = &g.cells[((static_cast<size_t>(e) * nt + it) * npsi + ip) * 4];
        const auto q = self_motion_config(r, x, psi, e);
        if (!q || !(limit_margin(r, *q) > 0)) continue;
        const Vec6 phi = actuator(r, *q);
        c[0] = 1.0f;
        for (int i = 0; i < 3; ++i) c[1 + i] = static_cast<float>(phi[3 + i] / pmax[i]);
      }
    }
  return g;
}

Analysis analyze(const Robot& r, const Task& task, const AnalysisOptions& opt, const Progress& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  auto say = [&](const std::string& s) {
    if (progress) progress(s);
  };
  Analysis a;
  // Register t=0 manifolds first, in psi order, so their numbers read naturally.
  say("feasible self-motion paths at t=0 and t=1");
  a.feasible_t0 = feasible_paths(r, task.x(0.0), a.registry);
  a.feasible_t1 = feasible_paths(r, task.x(1.0), a.registry);
  say("alignment curves");
  a.curves = alignment_curves(r, task, opt.curve_steps);
  say("coregular values");
  a.coregular = coregular_values(r, task, a.curves, a.registry);
  say("surface grid");
  a.surface = sample_surface(r, task, opt.grid_t, opt.grid_psi);
  a.time_s = seconds_since(t0);
  return a;
}

}  // namespace vsaplan
