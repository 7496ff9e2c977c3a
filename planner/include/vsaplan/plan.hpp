// The whole planner (PLANNER.md sections 4-6) as one call: analysis, boundary
// tracking, roadmap, baseline, optimisation of every class, the independent
// dynamic-programming certificate; and the outputs of `vsaplan plan`:
// report.json (schema in planner/REPORT_FORMAT.md), path.csv (the optimum
// resampled densely) and table.bin (the executor's lookup table,
// executor/TABLE_FORMAT.md).
#pragma once
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vsaplan/boundary_tracker.hpp"
#include "vsaplan/certificate.hpp"
#include "vsaplan/class_optimizer.hpp"
#include "vsaplan/roadmap.hpp"
#include "vsaplan/task_file.hpp"

namespace vsaplan {

struct PlanOptions {
  OptimizerOptions optimizer;
  bool certificate = true;
  int certificate_base_nt = 100;  ///< resolutions base_nt * {1, 2, 4}
  double table_tolerance = 1e-4;  ///< rad, actuator space
  int path_rows = 2000;           ///< path.csv rows - 1 (t = 0 .. 1 inclusive)
};

struct Plan {
  Analysis analysis;
  std::vector<Track> tracks;
  std::vector<Termination> terminations;
  Roadmap roadmap;
  std::vector<BaselineResult> baseline;
  std::vector<ClassResult> classes;
  SearchStats search;  ///< classes optimised and culled, time in bounds and local optimisation
  int best = -1;  ///< index into classes of the optimum, -1 when none
  ClassPath dense;  ///< the optimum resampled (path_rows + 1 rows, t = 0 .. 1)
  std::vector<CertificateResult> certificate;
  bool certificate_confirms = false;
  std::string certificate_verdict;
  std::map<std::string, double> timings;  ///< seconds per phase, and "total"
};

/// Runs the planner on a task file; throws InputError when the task has no
/// feasible cyclic path (naming what stops it).
Plan run_plan(const TaskFile& tf, const PlanOptions& opt, const Progress& progress = {});

/// report.json as a document.
nlohmann::json plan_json(const TaskFile& tf, const Plan& p);

/// Writes DIR/path.csv (header t,qp1..3,qc1..3,phi1..6; rows t = 0 .. 1).
void write_path_csv(const Robot& r, const ClassPath& dense, const std::string& path);

/// Writes DIR/table.bin through the executor's table writer; returns its report
/// as text (size, knots, achieved error per channel); throws on failure.
std::string write_table(const TaskFile& tf, const Plan& p, double tolerance, const std::string& path,
                        nlohmann::json* report_json);

/// The data cycle.gif is drawn from (REPORT_FORMAT.md, "cycle_frames.json"): per
/// frame the joint points, the hand's compliance C = Jp diag(qc) Jp^T and the
/// task's C_x(t), the actuator positions; the actuator ranges and the hand path.
nlohmann::json cycle_frames_json(const TaskFile& tf, const ClassPath& dense, int frames);

/// The per-class summary table a person reads at the end.
std::string plan_summary(const TaskFile& tf, const Plan& p);

}  // namespace vsaplan
