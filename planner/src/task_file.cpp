// Implements task_file.hpp with nlohmann/json (a well-kept, header-only parser).
#include "vsaplan/task_file.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

namespace vsaplan {

using nlohmann::json;

namespace {

[[noreturn]] void fail(const std::string& field, const std::string& why) {
  throw InputError(field + ": " + why);
}

void only_keys(const json& j, const std::string& where, const std::set<std::string>& keys) {
  if (!j.is_object()) fail(where, "must be an object");
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!keys.count(it.key())) fail(where + "." + it.key(), "unknown field");
}

double number(const json& j, const std::string& field) {
  if (!j.is_number()) fail(field, "must be a number");
  const double v = j.get<double>();
  if (!std::isfinite(v)) fail(field, "must be finite");
  return v;
}

double number_or(const json& obj, const std::string& key, const std::string& where, double dflt) {
  if (!obj.contains(key)) return dflt;
  return number(obj.at(key), where + "." + key);
}

std::vector<double> numbers(const json& j, const std::string& field, size_t n = 0) {
  if (!j.is_array()) fail(field, "must be an array of numbers");
  if (n && j.size() != n) fail(field, "must have " + std::to_string(n) + " elements");
  std::vector<double> v;
  for (size_t k = 0; k < j.size(); ++k) v.push_back(number(j[k], field + "[" + std::to_string(k) + "]"));
  return v;
}

void positive(double v, const std::string& field) {
  if (!(v > 0)) fail(field, "must be > 0");
}

Robot parse_robot(const json& j) {
  Robot r;
  if (j.is_null()) return r;
  only_keys(j, "robot", {"links", "qc_limits", "qp_limits", "vsa"});
  if (j.contains("links")) {
    const auto l = numbers(j["links"], "robot.links", 3);
    for (int i = 0; i < 3; ++i) {
      positive(l[i], "robot.links[" + std::to_string(i) + "]");
      r.l[i] = l[i];
    }
  }
  if (j.contains("qc_limits")) {
    const auto q = numbers(j["qc_limits"], "robot.qc_limits", 2);
    positive(q[0], "robot.qc_limits[0]");
    if (!(q[1] > q[0])) fail("robot.qc_limits", "min must be < max");
    for (int i = 3; i < 6; ++i) {
      r.q_lo[i] = q[0];
      r.q_hi[i] = q[1];
    }
  }
  if (j.contains("qp_limits")) {
    const auto& ql = j["qp_limits"];
    if (!ql.is_array() || ql.size() != 3) fail("robot.qp_limits", "must be an array of 3 [min, max] pairs or nulls");
    for (int i = 0; i < 3; ++i) {
      const std::string f = "robot.qp_limits[" + std::to_string(i) + "]";
      if (ql[i].is_null()) continue;
      const auto p = numbers(ql[i], f, 2);
      if (!(p[1] > p[0])) fail(f, "min must be < max");
      r.q_lo[i] = p[0];
      r.q_hi[i] = p[1];
    }
  }
  if (j.contains("vsa")) {
    only_keys(j["vsa"], "robot.vsa", {"xi", "c0"});
    r.vsa.xi = number_or(j["vsa"], "xi", "robot.vsa", r.vsa.xi);
    r.vsa.c0 = number_or(j["vsa"], "c0", "robot.vsa", r.vsa.c0);
    positive(r.vsa.xi, "robot.vsa.xi");
    positive(r.vsa.c0, "robot.vsa.c0");
  }
  return r;
}

Task parse_task(const json& j) {
  if (j.is_null()) return Task::crank(CrankTask());
  if (!j.is_object()) fail("task", "must be an object");
  std::string kind = "crank";
  if (j.contains("kind")) {
    if (!j["kind"].is_string()) fail("task.kind", "must be \"crank\" or \"samples\"");
    kind = j["kind"].get<std::string>();
  }
  if (kind == "crank") {
    only_keys(j, "task", {"kind", "center", "radius", "lambda2", "gamma"});
    CrankTask c;
    if (j.contains("center")) {
      const auto v = numbers(j["center"], "task.center", 2);
      c.center = Vec2(v[0], v[1]);
    }
    c.radius = number_or(j, "radius", "task", c.radius);
    c.lambda2 = number_or(j, "lambda2", "task", c.lambda2);
    c.gamma = number_or(j, "gamma", "task", c.gamma);
    positive(c.radius, "task.radius");
    positive(c.lambda2, "task.lambda2");
    positive(c.gamma, "task.gamma");
    return Task::crank(c);
  }
  if (kind != "samples") fail("task.kind", "must be \"crank\" or \"samples\", not \"" + kind + "\"");
  only_keys(j, "task", {"kind", "t", "xp", "C"});
  for (const char* k : {"t", "xp", "C"})
    if (!j.contains(k)) fail(std::string("task.") + k, "missing (required for kind \"samples\")");
  const auto t = numbers(j["t"], "task.t");
  const size_t n = t.size();
  if (n < 4) fail("task.t", "needs at least 4 samples");
  for (size_t k = 0; k < n; ++k) {
    if (t[k] < 0 || t[k] >= 1) fail("task.t[" + std::to_string(k) + "]", "must be in [0, 1)");
    if (k && !(t[k] > t[k - 1])) fail("task.t[" + std::to_string(k) + "]", "must be increasing");
  }
  if (!j["xp"].is_array() || j["xp"].size() != n) fail("task.xp", "must have one [x, y] per sample of task.t");
  if (!j["C"].is_array() || j["C"].size() != n) fail("task.C", "must have one [C11, C12, C22] per sample of task.t");
  std::vector<Vec2> xp;
  std::vector<Vec3> C;
  for (size_t k = 0; k < n; ++k) {
    const auto p = numbers(j["xp"][k], "task.xp[" + std::to_string(k) + "]", 2);
    const auto c = numbers(j["C"][k], "task.C[" + std::to_string(k) + "]", 3);
    if (!(c[0] > 0 && c[0] * c[2] - c[1] * c[1] > 0))
      fail("task.C[" + std::to_string(k) + "]", "must be positive definite (C11 > 0, C11 C22 - C12^2 > 0)");
    xp.emplace_back(p[0], p[1]);
    C.emplace_back(c[0], c[1], c[2]);
  }
  return Task::samples(t, xp, C);
}

}  // namespace

TaskFile parse_task_file(const std::string& text, const std::string& origin) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw InputError(origin + ": not valid JSON: " + e.what());
  }
  TaskFile tf;
  tf.source = text;
  only_keys(j, "(top level)", {"name", "robot", "task", "planner", "comment"});
  if (j.contains("name")) {
    if (!j["name"].is_string()) fail("name", "must be a string");
    tf.planner.name = j["name"].get<std::string>();
  }
  tf.robot = parse_robot(j.value("robot", json()));
  tf.task = parse_task(j.value("task", json()));
  if (j.contains("planner")) {
    only_keys(j["planner"], "planner", {"boundary"});
    if (j["planner"].contains("boundary")) {
      const auto& b = j["planner"]["boundary"];
      if (!b.is_string()) fail("planner.boundary", "must be a string");
      if (!parse_boundary(b.get<std::string>(), &tf.planner.boundary))
        fail("planner.boundary", "must be periodic, free or fixed");
    }
  }
  return tf;
}

TaskFile load_task_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open");
  std::ostringstream ss;
  ss << in.rdbuf();
  return parse_task_file(ss.str(), path);
}

}  // namespace vsaplan
