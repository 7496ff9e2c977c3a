// make bench (planner): per-phase and total time of `vsaplan plan` on both
// reference tasks, and the competing approach run side by side: the dense DP
// certificate alone, at increasing resolution until its cost is within 0.1 % of
// the roadmap's optimum. Reported as the ratio (roadmap + optimisation time) /
// (DP time to reach the same cost), both measured in this one process.
#include <chrono>
#include <cmath>
#include <cstdio>

#include "vsaplan/plan.hpp"

using namespace vsaplan;

int main(int argc, char** argv) {
  const char* tasks[] = {"planner/tasks/crank_gamma2.json", "planner/tasks/crank_gamma10.json"};
  std::printf("%-18s %9s %9s %9s %9s %9s %9s | %10s %12s %9s %8s\n", "task", "analysis", "tracker", "roadmap",
              "optimise", "total", "optimum", "DP nt", "DP cost", "DP s", "ratio");
  for (int k = 0; k < 2; ++k) {
    if (argc > 1 && std::string(argv[1]) != tasks[k]) continue;
    const TaskFile tf = load_task_file(tasks[k]);
    PlanOptions po;
    po.certificate = false;
    const Plan p = run_plan(tf, po);
    const double best = p.classes[p.best].cost;
    const double ours = p.timings.at("roadmap") + p.timings.at("optimisation") + p.timings.at("analysis") +
                        p.timings.at("tracker");
    // The DP alone, refined until it matches the optimum to 0.1 %.
    int nt = 50;
    double dp_cost = NAN, dp_time = 0;
    for (; nt <= 1600; nt *= 2) {
      CertificateOptions o;
      o.nt = nt;
      o.dphi = 2.0 / nt;
      const auto t0 = std::chrono::steady_clock::now();
      const CertificateResult c = certify(tf.robot, tf.task, o);
      dp_time = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      dp_cost = c.cost;
      if (c.found && std::abs(c.cost - best) <= 1e-3 * best) break;
    }
    std::printf("%-18s %9.2f %9.2f %9.2f %9.2f %9.2f %9.5f | %10d %12.5f %9.2f %8.3f\n", tf.planner.name.c_str(),
                p.timings.at("analysis"), p.timings.at("tracker"), p.timings.at("roadmap"),
                p.timings.at("optimisation"), p.timings.at("total"), best, nt, dp_cost, dp_time, ours / dp_time);
  }
  std::printf("ratio = (analysis + tracker + roadmap + optimisation) / (DP time to reach the optimum within 0.1 %%);\n"
              "seconds are wall time on this machine, measured side by side in one process.\n");
  return 0;
}
