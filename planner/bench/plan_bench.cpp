// make bench (planner): per task, what the class search did (classes optimised and
// culled, the optimum class's bound against its cost), the time split of
// `vsaplan plan` (analysis, tracker, roadmap, bounds, local optimisation,
// certificate), and the competing approach run side by side in this process: the
// plain dense DP (the certificate alone) at increasing resolution until its cost
// is within 0.1 % of the optimum. Ratio = (plan without its certificate, wall) /
// (the DP's wall time to that accuracy). Each figure is the median of `repeat`
// runs (default 3; the machine is shared, so medians, and the two side by side).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "vsaplan/elapsed.hpp"
#include "vsaplan/plan.hpp"

using namespace vsaplan;

namespace {

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v[v.size() / 2];
}


}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> tasks;
  int repeat = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--repeat" && i + 1 < argc) repeat = std::max(1, std::atoi(argv[++i]));
    else tasks.push_back(a);
  }
  if (tasks.empty()) tasks = {"planner/tasks/crank_gamma2.json", "planner/tasks/crank_gamma10.json"};
  std::printf("%-14s %7s %7s %9s %9s | %6s %6s %6s %6s %6s %6s %7s %7s | %5s %10s %7s %7s\n", "task", "classes",
              "optimsd", "optimum", "its bound", "anal", "track", "roadmp", "bounds", "locopt", "search", "plan",
              "+cert", "DP nt", "DP cost", "DP s", "ratio");
  for (const auto& path : tasks) {
    const TaskFile tf = load_task_file(path);
    std::vector<double> wall_plan, wall_cert, wall_dp, an, tr, rmp, bd, lo, se, c_sl, c_pa, c_dp;
    Plan p;
    int nt_used = 0;
    double dp_cost = NAN;
    for (int rep = 0; rep < repeat; ++rep) {
      PlanOptions po;
      po.certificate = false;
      auto t0 = std::chrono::steady_clock::now();
      p = run_plan(tf, po);
      wall_plan.push_back(vsaplan::seconds_since(t0));
      an.push_back(p.timings.at("analysis"));
      tr.push_back(p.timings.at("tracker"));
      rmp.push_back(p.timings.at("roadmap"));
      bd.push_back(p.timings.at("bounds_cpu"));
      lo.push_back(p.timings.at("local_optimisation_cpu"));
      se.push_back(p.timings.at("optimisation"));
      const double best = p.classes[p.best].cost;
      // The certificate as vsaplan plan runs it (three resolutions).
      t0 = std::chrono::steady_clock::now();
      const auto cert = certify_resolutions(tf.robot, tf.task, certificate_resolutions({}, 100));
      wall_cert.push_back(vsaplan::seconds_since(t0));
      double sl = 0, pa = 0, dpc = 0;
      for (const auto& c : cert)
        for (const auto& e : c.per_elbow) {
          sl += e.slices_cpu_s;
          pa += e.pairs_cpu_s;
          dpc += e.dp_cpu_s;
        }
      c_sl.push_back(sl);
      c_pa.push_back(pa);
      c_dp.push_back(dpc);
      // The plain DP alone, refined until it matches the optimum to 0.1 %.
      double dp_time = 0;
      for (int nt = 25; nt <= 1600; nt *= 2) {
        CertificateOptions o;
        o.nt = nt;
        o.dphi = 2.0 / nt;
        t0 = std::chrono::steady_clock::now();
        const CertificateResult c = certify(tf.robot, tf.task, o);
        dp_time = vsaplan::seconds_since(t0);
        nt_used = nt;
        dp_cost = c.cost;
        if (c.found && std::abs(c.cost - best) <= 1e-3 * best) break;
      }
      wall_dp.push_back(dp_time);
    }
    const ClassResult& b = p.classes[p.best];
    std::printf("%-14s %7zu %7d %9.5f %9.4f | %6.2f %6.2f %6.2f %6.2f %6.2f %6.2f %7.2f %7.2f | %5d %10.5f %7.2f %7.2f\n",
                tf.planner.name.c_str(), p.classes.size(), p.search.optimised, b.cost, b.lower_bound, median(an),
                median(tr), median(rmp), median(bd), median(lo), median(se), median(wall_plan),
                median(wall_plan) + median(wall_cert), nt_used, dp_cost, median(wall_dp),
                median(wall_plan) / median(wall_dp));
    std::printf("%-14s certificate CPU (both branches, three resolutions): slices %.2f, connections and windows %.2f, DP %.2f\n",
                "", median(c_sl), median(c_pa), median(c_dp));
  }
  std::printf(
      "classes: cyclic classes; optimsd: taken to local optimisation (the rest culled on their proven bounds);\n"
      "its bound: the optimum class's bound at its finest level. Seconds (medians of %d runs, wall): anal(ysis),\n"
      "track(er, beside the roadmap), roadmap, bounds and locopt (CPU summed over the search's workers), search\n"
      "(wall), plan (vsaplan plan without its certificate), +cert (plus the certificate's three resolutions run\n"
      "alone). DP: the plain dense DP alone at the first nt (dphi = 2 / nt) within 0.1 %% of the optimum.\n"
      "ratio = plan / DP s, both measured side by side in this one process.\n",
      repeat);
  return 0;
}
