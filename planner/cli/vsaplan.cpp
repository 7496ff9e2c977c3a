// vsaplan: the planner's command line. A thin shell over libvsaplan: it parses
// arguments, loads the task file, calls the library and writes the outputs.
// Exit status: 0 success, 2 bad input (arguments or task file), 1 internal error.
#include <sys/stat.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <map>
#include <string>

#include "vsaplan/analysis.hpp"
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
    "\n"
    "options:\n"
    "  --task FILE   robot/task file (JSON, planner/TASK_FORMAT.md)\n"
    "  --out DIR     output directory (created; default: out)\n"
    "  --quiet       no progress lines on stderr\n"
    "  --no-plot     do not draw pictures\n"
    "  -h, --help    this text\n"
    "\n"
    "examples:\n"
    "  vsaplan analyze --task planner/tasks/crank_gamma2.json --out out/g2\n";

struct Args {
  std::string command, task, out = "out";
  bool quiet = false, plot = true;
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
    else if (s == "--out") a.out = value();
    else if (s == "--quiet") a.quiet = true;
    else if (s == "--no-plot") a.plot = false;
    else if (!s.empty() && s[0] == '-') usage_error("unknown option " + s);
    else if (a.command.empty()) a.command = s;
    else usage_error("unexpected argument " + s);
  }
  if (a.command.empty()) usage_error("no command given");
  if (a.task.empty()) usage_error("--task FILE is required");
  return a;
}

int cmd_analyze(const Args& args, const TaskFile& tf) {
  Progress progress;
  if (!args.quiet) progress = [](const std::string& s) { std::fprintf(stderr, "vsaplan: %s...\n", s.c_str()); };
  const Analysis a = analyze(tf.robot, tf.task, {}, progress);
  fs::create_directories(args.out);
  nlohmann::json j;
  j["task"] = tf.planner.name;
  j["analysis"] = analysis_json(tf.robot, a);
  write_file_atomic(args.out + "/analysis.json", j.dump(1));
  write_surface_npy(args.out + "/surface_grid.npy", a.surface);
  std::cout << "task " << tf.planner.name << ": analysis in " << a.time_s << " s\n" << analysis_summary(a);
  std::cout << "wrote " << args.out << "/analysis.json\n";
  if (args.plot) {
    const std::string err = run_plot("plot_surface.py", args.out);
    if (err.empty()) std::cout << "wrote " << args.out << "/surface.png\n";
    else std::fprintf(stderr, "vsaplan: warning: surface.png not written: %s\n", err.c_str());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  try {
    const TaskFile tf = load_task_file(args.task);
    if (args.command == "analyze") return cmd_analyze(args, tf);
    usage_error("unknown command " + args.command);
  } catch (const InputError& e) {
    std::fprintf(stderr, "vsaplan: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vsaplan: internal error: %s\n", e.what());
    return 1;
  }
}
