// test_tasks.hpp -- the tasks the planner's unit tests share.
#pragma once

#include "vsaplan/task.hpp"

namespace vsaplan::test {

/// The reference crank (PLANNER.md section 3) at compliance ratio gamma and radius.
inline Task crank(double gamma, double radius = 0.2) {
  CrankTask c;
  c.gamma = gamma;
  c.radius = radius;
  return Task::crank(c);
}

}  // namespace vsaplan::test
