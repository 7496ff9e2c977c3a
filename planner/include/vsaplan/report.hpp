// Machine-readable outputs: JSON documents (schemas in planner/REPORT_FORMAT.md),
// the surface grid as a .npy array, and the pictures drawn by planner/plot/.
// Files are written through the executor's atomic writer (file_util.h), so a
// reader never sees a half-written file.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vsaplan/analysis.hpp"
#include "vsaplan/boundary_tracker.hpp"
#include "vsaplan/roadmap.hpp"

namespace vsaplan {

/// JSON of a configuration q (qp, qc, phi).
nlohmann::json config_json(const Robot& r, const Vec6& q);

/// The analysis part of analysis.json (schema: REPORT_FORMAT.md, "analysis").
nlohmann::json analysis_json(const Robot& r, const Analysis& a);

/// The roadmap section of analysis.json: per elbow ("up", "down") nodes, edges,
/// routes and counts, plus the identification-number changes and the tracker's
/// terminations (schema: REPORT_FORMAT.md, "roadmap").
nlohmann::json roadmap_json(const Robot& r, const Roadmap& rm, const std::vector<Termination>& terms,
                            const std::vector<Track>& tracks);

/// The baseline results as JSON (one entry per start path, plus the summary).
nlohmann::json baseline_json(const std::vector<BaselineResult>& b);

/// Graphviz source of the roadmap: time left to right, psi bottom to top; start and
/// terminal nodes white, singularity branches black, joint-limit branches grey,
/// premature terminations crossed.
std::string roadmap_dot(const Roadmap& rm, const ManifoldRegistry& reg, const std::string& title);

/// Runs a program (argv[0] looked up in PATH) without a shell; returns "" when it
/// exits 0, else its output (stdout and stderr) or why it could not start.
std::string run_program(const std::vector<std::string>& argv);

/// Short human summary of a roadmap (counts per elbow, events by kind).
/// One line: whether the tracker and the roadmap agree, or a WARNING saying how not.
std::string tracker_agreement_line(const TrackerAgreement& a);
std::string roadmap_summary(const Roadmap& rm, const std::vector<Termination>& terms);

/// Writes text to path atomically with the executor's writer (file_util.h:
/// fsync'd temporary, rename, directory fsync); throws on failure.
void write_file_atomic(const std::string& path, const std::string& text);

/// Writes the surface grid as a float32 .npy array of shape (2, nt, npsi, 4).
void write_surface_npy(const std::string& path, const SurfaceGrid& g);

/// Runs planner/plot/<script> on DIR with the project's Python; returns "" on
/// success or the reason it failed (the caller reports it).
std::string run_plot(const std::string& script, const std::string& dir);

/// One-paragraph human summary of an analysis.
std::string analysis_summary(const Analysis& a);

}  // namespace vsaplan
