// Solution-space analysis (PLANNER.md section 4, items 1-4) of one task: alignment
// curves, open manifolds with stable ids, coregular values with their
// compliance-only lines and singularities, feasible self-motion paths at the
// repeating instant, and a sampled surface over (t, psi) for the picture.
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "vsaplan/coregular.hpp"
#include "vsaplan/feasibility.hpp"

namespace vsaplan {

/// The sampled solution surface: per elbow, nt x npsi cells over t in [0,1],
/// psi in [-pi, pi), each (feasible, phi_c1/max, phi_c2/max, phi_c3/max).
struct SurfaceGrid {
  int nt = 0, npsi = 0;
  std::vector<float> cells;  ///< [elbow][it][ip][4]
};

struct AnalysisOptions {
  int curve_steps = 1000;  ///< time steps when following alignment curves
  int grid_t = 300, grid_psi = 600;
};

struct Analysis {
  ManifoldRegistry registry;
  std::vector<AlignmentCurve> curves;
  std::vector<CoregularValue> coregular;
  std::vector<FeasiblePath> feasible_t0, feasible_t1;
  SurfaceGrid surface;
  double time_s = 0;
};

using Progress = std::function<void(const std::string&)>;

/// Runs the whole analysis of a task.
Analysis analyze(const Robot& r, const Task& task, const AnalysisOptions& opt = {},
                 const Progress& progress = {});

/// Samples the surface grid (used by analyze()).
SurfaceGrid sample_surface(const Robot& r, const Task& task, int nt, int npsi);

}  // namespace vsaplan
