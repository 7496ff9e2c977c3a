// Tests of the task file parser and the sampled task's periodic spline.
#include <gtest/gtest.h>

#include "vsaplan/task_file.hpp"

using namespace vsaplan;

namespace {
std::string error_of(const std::string& text) {
  try {
    parse_task_file(text);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(TaskFile, EmptyObjectGivesTheSpecDefaults) {
  const TaskFile tf = parse_task_file("{}");
  EXPECT_DOUBLE_EQ(tf.robot.l[0], 0.46);
  EXPECT_DOUBLE_EQ(tf.robot.l[2], 0.11);
  EXPECT_DOUBLE_EQ(tf.robot.q_lo[3], 0.001);
  EXPECT_DOUBLE_EQ(tf.robot.q_hi[5], 10.0);
  EXPECT_DOUBLE_EQ(tf.robot.vsa.xi, 5.86);
  EXPECT_FALSE(tf.robot.has_angle_limit(0));
  const Vec5 x = tf.task.x(0);
  EXPECT_NEAR(x[0], 0.7, 1e-15);
  // gamma = 2: radial (x at t=0) compliance 0.1, tangential 0.05.
  EXPECT_NEAR(x[2], 0.1, 1e-15);
  EXPECT_NEAR(x[4], 0.05, 1e-15);
  EXPECT_EQ(tf.planner.boundary, Boundary::kPeriodic);
}

TEST(TaskFile, ErrorsNameTheField) {
  EXPECT_NE(error_of("{\"robot\": {\"links\": [0.4, -1, 0.1]}}").find("robot.links[1]"), std::string::npos);
  EXPECT_NE(error_of("{\"robot\": {\"links\": [0.4, 0.1]}}").find("robot.links"), std::string::npos);
  EXPECT_NE(error_of("{\"task\": {\"gamma\": \"two\"}}").find("task.gamma"), std::string::npos);
  EXPECT_NE(error_of("{\"task\": {\"gamma\": 0}}").find("task.gamma"), std::string::npos);
  EXPECT_NE(error_of("{\"robot\": {\"qc_limits\": [5, 1]}}").find("robot.qc_limits"), std::string::npos);
  EXPECT_NE(error_of("{\"robot\": {\"qp_limits\": [[1, 0], null, null]}}").find("robot.qp_limits[0]"), std::string::npos);
  EXPECT_NE(error_of("{\"task\": {\"radus\": 0.2}}").find("task.radus: unknown"), std::string::npos);
  EXPECT_NE(error_of("{\"task\": {\"kind\": \"samples\", \"t\": [0, 0.5]}}").find("task.xp"), std::string::npos);
  EXPECT_NE(error_of("{\"planner\": {\"boundary\": \"loop\"}}").find("planner.boundary"), std::string::npos);
  EXPECT_NE(error_of("{\"task\": [1,").find("not valid JSON"), std::string::npos);
  EXPECT_NE(error_of("{\"robot\": {\"links\": [1e999, 1, 1]}}").find("1e999"), std::string::npos);
}

TEST(TaskFile, SampledTaskReproducesTheCrankSmoothly) {
  // 64 samples of the crank; the periodic spline must match the analytic task
  // between samples and be continuous with its derivative across the wrap.
  CrankTask c;
  const Task exact = Task::crank(c);
  std::string ts, xs, cs;
  const int n = 64;
  for (int k = 0; k < n; ++k) {
    const Vec5 x = exact.x(static_cast<double>(k) / n);
    ts += (k ? "," : "") + std::to_string(static_cast<double>(k) / n);
    char buf[200];
    std::snprintf(buf, sizeof buf, "%s[%.17g,%.17g]", k ? "," : "", x[0], x[1]);
    xs += buf;
    std::snprintf(buf, sizeof buf, "%s[%.17g,%.17g,%.17g]", k ? "," : "", x[2], x[3], x[4]);
    cs += buf;
  }
  const TaskFile tf = parse_task_file("{\"task\": {\"kind\": \"samples\", \"t\": [" + ts + "], \"xp\": [" + xs +
                                      "], \"C\": [" + cs + "]}}");
  for (int k = 0; k < 1000; ++k) {
    const double t = (k + 0.37) / 1000.0;
    EXPECT_LT((tf.task.x(t) - exact.x(t)).cwiseAbs().maxCoeff(), 2e-5) << t;
    EXPECT_LT((tf.task.xdot(t) - exact.xdot(t)).cwiseAbs().maxCoeff(), 2e-3) << t;
  }
  EXPECT_LT((tf.task.x(1 - 1e-12) - tf.task.x(0)).norm(), 1e-9);
  EXPECT_LT((tf.task.xdot(1 - 1e-12) - tf.task.xdot(0)).norm(), 1e-7);
}

TEST(Task, CrankDerivativeMatchesDifferences) {
  CrankTask c;
  c.gamma = 10;
  const Task task = Task::crank(c);
  for (double t : {0.0, 0.1, 0.45, 0.99}) {
    const double h = 1e-6;
    EXPECT_LT((task.xdot(t) - (task.x(t + h) - task.x(t - h)) / (2 * h)).norm(), 1e-7);
  }
}

TEST(TaskFile, ReferenceFilesLoad) {
  for (const char* f : {"planner/tasks/crank_gamma2.json", "planner/tasks/crank_gamma10.json"}) {
    const TaskFile tf = load_task_file(f);
    EXPECT_TRUE(tf.task.is_crank());
  }
  EXPECT_DOUBLE_EQ(load_task_file("planner/tasks/crank_gamma10.json").task.crank_params().gamma, 10.0);
  EXPECT_THROW(load_task_file("no/such/file.json"), InputError);
}
