// vsaplan: the planner's command line. A thin shell over libvsaplan: it parses
// arguments, loads the task file, calls the library and writes the outputs.
// Exit status: 0 success, 2 bad input (arguments or task file), 1 internal error.
#include <sys/stat.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>

#include "vsaplan/analysis.hpp"
#include "vsaplan/plan.hpp"
#include "vsaplan/boundary_tracker.hpp"
#include "vsaplan/roadmap.hpp"
#include "vsaplan/report.hpp"
#include "vsaplan/task_file.hpp"

using namespace vsaplan;
namespace fs = std::filesystem;

namespace {

const char* kUsage =
    "usage: vsaplan COMMAND --task FILE [--out DIR] [options]\n"
    "\n"
    "Plans globally optimal cyclic joint paths (angles and compliances) for a\n"
    "redundant planar 3R arm with variable stiffness actuators (PLANNER.md).\n"
    "\n"
    "commands:\n"
    "  analyze   solution-space analysis: alignments, manifolds, coregular values,\n"
    "            feasible self-motion paths; writes DIR/analysis.json, DIR/surface.png\n"
    "  roadmap   analyze, then track the boundary edges and build the bifurcation-branch\n"
    "            roadmap with every route; adds it to DIR/analysis.json and draws\n"
    "            DIR/roadmap.dot, DIR/roadmap.svg and the events on DIR/surface.png\n"
    "  plan      everything: analysis, roadmap, optimisation of every homotopy class,\n"
    "            the dynamic-programming certificate and the baseline; writes\n"
    "            DIR/report.json, DIR/path.csv, DIR/table.bin and the pictures\n"
    "            (surface.png, roadmap.svg, cycle.gif: the arm over one cycle)\n"
    "  baseline  the classic instantaneous planner (min actuator-velocity norm, SNS for\n"
    "            limits) from the best start of each feasible self-motion path at t=0\n"
    "\n"
    "options:\n"
    "  --task FILE   robot/task file (JSON, planner/TASK_FORMAT.md)\n"
    "  --out DIR     output directory (created; default: out)\n"
    "  --quiet       no progress lines on stderr\n"
    "  --no-plot     do not draw pictures\n"
    "  --boundary B  periodic (default, or the task file's), free or fixed\n"
    "  --tolerance T table error tolerance in rad (default 1e-4)\n"
    "  --no-certificate  skip the DP certificate (plan)\n"
    "  --all-classes     optimise every class, culling none (plan; to study local optima)\n"
    "  --search-threads N  threads of the class search (plan; default 0: one per core);\n"
    "                    the search's decisions and results do not depend on it\n"
    "  -h, --help    this text\n"
    "\n"
    "examples:\n"
    "  vsaplan analyze --task planner/tasks/crank_gamma2.json --out out/g2\n"
    "  vsaplan roadmap --task planner/tasks/crank_gamma10.json --out out/g10\n"
    "  vsaplan baseline --task planner/tasks/crank_gamma2.json\n"
    "  vsaplan plan --task planner/tasks/crank_gamma2.json --out out/g2\n"
    "\n"
    "exit status: 0 success, 2 bad input (arguments, task file, or a task with no\n"
    "feasible cyclic path: the message says what stops it), 1 internal error\n";

struct Args {
  std::string command, task, out = "out";
  bool quiet = false, plot = true, out_given = false, certificate = true, all_classes = false;
  bool boundary_given = false;
  Boundary boundary = Boundary::kPeriodic;
  double tolerance = 1e-4;
  int search_threads = 0;
};

[[noreturn]] void usage_error(const std::string& msg) {
  std::fprintf(stderr, "vsaplan: %s\n(see vsaplan --help)\n", msg.c_str());
  std::exit(2);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) usage_error(s + " needs a value");
      return argv[++i];
    };
    if (s == "-h" || s == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (s == "--task") a.task = value();
    else if (s == "--out") {
      a.out = value();
      a.out_given = true;
    }
    else if (s == "--quiet") a.quiet = true;
    else if (s == "--boundary") {
      if (!parse_boundary(value(), &a.boundary)) usage_error("--boundary must be periodic, free or fixed");
      a.boundary_given = true;
    } else if (s == "--tolerance") {
      const std::string v = value();
      char* end = nullptr;
      a.tolerance = std::strtod(v.c_str(), &end);
      if (!end || *end || !(a.tolerance > 0) || !(a.tolerance < 1)) usage_error("--tolerance must be a number in (0, 1) rad");
    } else if (s == "--no-certificate") a.certificate = false;
    else if (s == "--all-classes") a.all_classes = true;
    else if (s == "--search-threads") {
      const std::string v = value();
      char* end = nullptr;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (!end || *end || v.empty() || n < 0 || n > 1024) usage_error("--search-threads must be an integer in [0, 1024]");
      a.search_threads = static_cast<int>(n);
    }
    else if (s == "--no-plot") a.plot = false;
    else if (!s.empty() && s[0] == '-') usage_error("unknown option " + s);
    else if (a.command.empty()) a.command = s;
    else usage_error("unexpected argument " + s);
  }
  if (a.command.empty()) usage_error("no command given");
  if (a.task.empty()) usage_error("--task FILE is required");
  return a;
}

Progress progress_of(const Args& args) {
  if (args.quiet) return {};
  return [](const std::string& s) { std::fprintf(stderr, "vsaplan: %s...\n", s.c_str()); };
}

void draw_surface(const Args& args) {
  if (!args.plot) return;
  const std::string err = run_plot("plot_surface.py", args.out);
  if (err.empty()) std::cout << "wrote " << args.out << "/surface.png\n";
  else std::fprintf(stderr, "vsaplan: warning: surface.png not written: %s\n", err.c_str());
}

int cmd_analyze(const Args& args, const TaskFile& tf) {
  const Analysis a = analyze(tf.robot, tf.task, {}, progress_of(args));
  fs::create_directories(args.out);
  nlohmann::json j;
  j["task"] = tf.planner.name;
  j["analysis"] = analysis_json(tf.robot, a);
  write_file_atomic(args.out + "/analysis.json", j.dump(1));
  write_surface_npy(args.out + "/surface_grid.npy", a.surface);
  std::cout << "task " << tf.planner.name << ": analysis in " << a.time_s << " s\n" << analysis_summary(a);
  std::cout << "wrote " << args.out << "/analysis.json\n";
  draw_surface(args);
  return 0;
}

int cmd_roadmap(const Args& args, const TaskFile& tf) {
  const Progress progress = progress_of(args);
  const Analysis a = analyze(tf.robot, tf.task, {}, progress);
  if (progress) progress("boundary-edge tracker");
  const auto tracks = track_all_boundaries(tf.robot, tf.task, a);
  const auto terms = merge_terminations(tf.robot, tracks);
  const Roadmap rm =
      resweep_at_terminations(tf.robot, tf.task, a, build_roadmap(tf.robot, tf.task, a, {}, progress), terms, {}, progress);
  fs::create_directories(args.out);
  nlohmann::json j;
  j["task"] = tf.planner.name;
  j["analysis"] = analysis_json(tf.robot, a);
  j["roadmap"] = roadmap_json(tf.robot, rm, terms, tracks);
  write_file_atomic(args.out + "/analysis.json", j.dump(1));
  write_surface_npy(args.out + "/surface_grid.npy", a.surface);
  write_file_atomic(args.out + "/roadmap.dot", roadmap_dot(rm, a.registry, tf.planner.name));
  std::cout << "task " << tf.planner.name << ": analysis " << a.time_s << " s, roadmap " << rm.time_s << " s\n"
            << analysis_summary(a) << roadmap_summary(rm, terms);
  std::cout << "wrote " << args.out << "/analysis.json, " << args.out << "/roadmap.dot\n";
  if (args.plot) {
    const std::string err =
        run_program({"dot", "-Kneato", "-n2", "-Tsvg", args.out + "/roadmap.dot", "-o", args.out + "/roadmap.svg"});
    if (err.empty()) std::cout << "wrote " << args.out << "/roadmap.svg\n";
    else std::fprintf(stderr, "vsaplan: warning: roadmap.svg not written: %s\n", err.c_str());
  }
  draw_surface(args);
  return 0;
}

int cmd_plan(const Args& args, const TaskFile& tf) {
  PlanOptions po;
  po.certificate = args.certificate;
  po.optimizer.cull = !args.all_classes;
  po.optimizer.threads = args.search_threads;
  po.table_tolerance = args.tolerance;
  const Plan p = run_plan(tf, po, progress_of(args));
  // Outputs go to a fresh temporary directory renamed into place at the end, so a
  // failed run never leaves files that look like a valid plan.
  const std::string tmp = args.out + ".partial";
  fs::remove_all(tmp);
  fs::create_directories(tmp);
  nlohmann::json rep = plan_json(tf, p);
  nlohmann::json an;
  an["task"] = tf.planner.name;
  an["analysis"] = analysis_json(tf.robot, p.analysis);
  an["roadmap"] = roadmap_json(tf.robot, p.roadmap, p.terminations, p.tracks);
  write_file_atomic(tmp + "/analysis.json", an.dump(1));
  write_surface_npy(tmp + "/surface_grid.npy", p.analysis.surface);
  write_file_atomic(tmp + "/roadmap.dot", roadmap_dot(p.roadmap, p.analysis.registry, tf.planner.name));
  write_path_csv(tf.robot, p.dense, tmp + "/path.csv");
  write_file_atomic(tmp + "/cycle_frames.json", cycle_frames_json(tf, p.dense, 48).dump());
  nlohmann::json tj;
  const std::string table_line = write_table(tf, p, args.tolerance, tmp + "/table.bin", &tj);
  rep["table"] = tj;
  write_file_atomic(tmp + "/report.json", rep.dump(1));
  if (args.plot) {
    std::string err = run_program({"dot", "-Kneato", "-n2", "-Tsvg", tmp + "/roadmap.dot", "-o", tmp + "/roadmap.svg"});
    if (!err.empty()) std::fprintf(stderr, "vsaplan: warning: roadmap.svg not written: %s\n", err.c_str());
    err = run_plot("plot_surface.py", tmp);
    if (!err.empty()) std::fprintf(stderr, "vsaplan: warning: surface.png not written: %s\n", err.c_str());
    err = run_plot("plot_cycle.py", tmp);
    if (!err.empty()) std::fprintf(stderr, "vsaplan: warning: cycle.gif not written: %s\n", err.c_str());
  }
  fs::remove_all(args.out);
  fs::rename(tmp, args.out);
  std::cout << plan_summary(tf, p) << table_line << "\n";
  std::cout << "wrote " << args.out << "/{report.json, path.csv, table.bin, analysis.json, roadmap.svg, surface.png, cycle.gif}\n";
  if (!p.certificate.empty() && !p.certificate_confirms) {
    std::fprintf(stderr, "vsaplan: the certificate does not confirm the optimum: %s\n", p.certificate_verdict.c_str());
    return 1;
  }
  return 0;
}

int cmd_baseline(const Args& args, const TaskFile& tf) {
  const Analysis a = analyze(tf.robot, tf.task, {}, progress_of(args));
  const auto runs = baseline(tf.robot, tf.task, a);
  std::printf("instantaneous baseline (min actuator-velocity norm, SNS), task %s:\n", tf.planner.name.c_str());
  std::printf("  %-5s %-40s %-9s %-6s %10s  %s\n", "elbow", "start manifold", "completed", "closed", "cost", "note");
  for (const auto& b : runs)
    std::printf("  %-5s %-40s %-9s %-6s %10.4f  %s\n", elbow_name(b.elbow), a.registry.name(b.manifold).c_str(),
                b.completed ? "yes" : "no", b.closed ? "yes" : "no", b.cost, b.stopped_because.c_str());
  if (!args.out_given) return 0;
  fs::create_directories(args.out);
  nlohmann::json j;
  j["task"] = tf.planner.name;
  j["baseline"] = baseline_json(runs);
  write_file_atomic(args.out + "/baseline.json", j.dump(1));
  std::cout << "wrote " << args.out << "/baseline.json\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  try {
    TaskFile tf = load_task_file(args.task);
    if (args.boundary_given) tf.planner.boundary = args.boundary;
    if (args.command == "analyze") return cmd_analyze(args, tf);
    if (args.command == "roadmap") return cmd_roadmap(args, tf);
    if (args.command == "baseline") return cmd_baseline(args, tf);
    if (args.command == "plan") return cmd_plan(args, tf);
    usage_error("unknown command " + args.command);
  } catch (const InputError& e) {
    std::fprintf(stderr, "vsaplan: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vsaplan: internal error: %s\n", e.what());
    return 1;
  }
}
