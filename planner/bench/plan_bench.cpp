// make bench (planner): per task, what the class search did (classes optimised and
// culled, the optimum class's bound against its cost), the time split of
// `vsaplan plan` (analysis, tracker, roadmap, bounds, local optimisation,
// certificate), and the competing approach run side by side in this process: the
// plain dense DP (the certificate alone) at increasing resolution, in two columns:
//  - until its cost is within 0.1 % of the optimum (ratio = plan without its
//    certificate, wall / the DP's wall time to that accuracy);
//  - at the plan's own accuracy: the plan reports the discretised optimum `cost`
//    (N nodes) and writes a path whose cost on a fine grid is `true_cost` (an upper
//    bound of the class optimum); their distance eps = |true_cost - cost| / true_cost
//    is how well the plan knows the optimum's value. The DP reaches that accuracy at
//    the first nt from which its cost stays within eps of true_cost at every finer nt
//    measured (nt doubled up to --dp-max-nt, default 1600, while the sweep's DP time
//    stays under --dp-cap-s, default 150 s); the DP's error changes sign as nt grows
//    (sampling in phi raises its cost, the time grid lowers it), so one nt inside the
//    band proves nothing and "stays" is the criterion. Not reached: "-" and the last nt.
// Each figure of the plan and of the 0.1 % column is the median of `repeat` runs
// (default 3; the machine is shared, so medians, and the two side by side); the
// accuracy sweep (seconds to a minute per DP at nt = 1600) runs once per task and its
// time is that single run's at the nt reached.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "vsaplan/class_bound.hpp"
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
  int repeat = 3, dp_max_nt = 1600;
  double dp_cap_s = 150;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--repeat" && i + 1 < argc) repeat = std::max(1, std::atoi(argv[++i]));
    else if (a == "--dp-max-nt" && i + 1 < argc) dp_max_nt = std::max(25, std::atoi(argv[++i]));
    else if (a == "--dp-cap-s" && i + 1 < argc) dp_cap_s = std::atof(argv[++i]);
    else if (a == "-h" || a == "--help") {
      std::printf("usage: plan_bench [--repeat N] [--dp-max-nt NT] [--dp-cap-s S] [TASK.json ...]\n");
      return 0;
    } else tasks.push_back(a);
  }
  if (tasks.empty()) tasks = {"planner/tasks/crank_gamma2.json", "planner/tasks/crank_gamma10.json"};
  std::printf("%-14s %7s %7s %9s %9s | %6s %6s %6s %6s %6s %6s %7s %7s | %5s %10s %7s %7s | %8s %5s %7s %7s\n",
              "task", "classes", "optimsd", "optimum", "its bound", "anal", "track", "roadmp", "bounds", "locopt",
              "search", "plan", "+cert", "DP nt", "DP cost", "DP s", "ratio", "eps %", "DP nt", "DP s", "ratio");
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
    // The plain DP at the plan's own accuracy (see the head of this file): one sweep.
    const double eps = std::abs(b.true_cost - b.cost) / b.true_cost;
    struct Step {
      int nt;
      bool found;
      double cost, s;
    };
    std::vector<Step> sweep;
    double swept_s = 0;
    for (int nt = 25; nt <= dp_max_nt && swept_s < dp_cap_s; nt *= 2) {
      CertificateOptions o;
      o.nt = nt;
      o.dphi = 2.0 / nt;
      const auto t0 = std::chrono::steady_clock::now();
      const CertificateResult c = certify(tf.robot, tf.task, o);
      sweep.push_back({nt, c.found, c.cost, vsaplan::seconds_since(t0)});
      swept_s += sweep.back().s;
    }
    int reached = -1;  // index of the first step from which every step is within eps
    for (int k = static_cast<int>(sweep.size()) - 1; k >= 0; --k) {
      if (!(sweep[k].found && std::abs(sweep[k].cost - b.true_cost) <= eps * b.true_cost)) break;
      reached = k;
    }
    char acc[64];
    if (reached >= 0)
      std::snprintf(acc, sizeof acc, "%5d %7.2f %7.2f", sweep[reached].nt, sweep[reached].s,
                    median(wall_plan) / sweep[reached].s);
    else
      std::snprintf(acc, sizeof acc, "%5s %7s %7s", "-", "-", "-");
    std::printf("%-14s %7zu %7d %9.5f %9.4f | %6.2f %6.2f %6.2f %6.2f %6.2f %6.2f %7.2f %7.2f | %5d %10.5f %7.2f %7.2f | %8.4f %s\n",
                tf.planner.name.c_str(), p.classes.size(), p.search.optimised, b.cost, b.lower_bound, median(an),
                median(tr), median(rmp), median(bd), median(lo), median(se), median(wall_plan),
                median(wall_plan) + median(wall_cert), nt_used, dp_cost, median(wall_dp),
                median(wall_plan) / median(wall_dp), 100 * eps, acc);
    std::printf("%-14s plan: cost %.7f (N = %zu nodes), true cost %.7f, eps %.4f %%; DP (cost, %% from true cost, s):",
                "", b.cost, b.path.t.size(), b.true_cost, 100 * eps);
    for (const auto& st : sweep)
      if (st.found) std::printf(" %d: %.7f (%+.4f, %.2f)", st.nt, st.cost, 100 * (st.cost - b.true_cost) / b.true_cost, st.s);
      else std::printf(" %d: none (%.2f)", st.nt, st.s);
    if (reached < 0) std::printf("; not reached by nt=%d", sweep.empty() ? 0 : sweep.back().nt);
    std::printf("\n");
    {
      // The optimum class's bound at every level, computed apart (the search stops
      // refining a class it optimises at once): how far each level is from the cost.
      const RouteGeometry geo(tf.robot, tf.task, p.analysis, p.roadmap);
      const ClassBounds cb(geo);
      std::printf("%-14s the optimum class's bound by level:", "");
      for (int level = 0; level < static_cast<int>(bound_levels().size()); ++level) {
        const double v = cb.bound(p.roadmap.routes[b.route], tf.planner.boundary, level).value;
        std::printf(" %d: %.4f (%.0f %%)", level, v, 100 * v / b.cost);
      }
      std::printf("\n");
    }
    std::printf("%-14s certificate CPU (both branches, three resolutions): slices %.2f, connections and windows %.2f, DP %.2f\n",
                "", median(c_sl), median(c_pa), median(c_dp));
  }
  std::printf(
      "classes: cyclic classes; optimsd: taken to local optimisation (the rest culled on their proven bounds);\n"
      "its bound: the optimum class's bound as the search left it (its line below: at every level).\n"
      "Seconds (medians of %d runs, wall): anal(ysis), "
      "track(er, beside the roadmap), roadmap, bounds and locopt (CPU summed over the search's workers), search\n"
      "(wall), plan (vsaplan plan without its certificate), +cert (plus the certificate's three resolutions run\n"
      "alone). DP: the plain dense DP alone at the first nt (dphi = 2 / nt) within 0.1 %% of the optimum.\n"
      "ratio = plan / DP s, both measured side by side in this one process. Last four columns, the same accuracy:\n"
      "eps = |true cost - cost| / true cost of the optimum (how well the plan knows the optimum's value: it reports\n"
      "cost, on N nodes, and writes a path of cost true cost); DP nt, DP s: the first nt from which the DP's cost\n"
      "stays within eps of the true cost at every finer nt measured (up to nt = %d or %.0f s of DP, one sweep),\n"
      "and that one DP run's wall time; ratio = plan / that; \"-\": not reached (see the sweep line).\n",
      repeat, dp_max_nt, dp_cap_s);
  return 0;
}
