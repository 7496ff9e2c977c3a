// Tests of the optimum's choice among the optimised classes (class_optimizer.hpp,
// REPORT_FORMAT.md "optimum"): the cheapest, with costs that differ only by
// rounding counted as equal and the first in report order named.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "vsaplan/class_optimizer.hpp"

using namespace vsaplan;

namespace {

std::vector<ClassResult> classes_of(const std::vector<std::pair<bool, double>>& ok_cost) {
  std::vector<ClassResult> v(ok_cost.size());
  for (size_t i = 0; i < v.size(); ++i) {
    v[i].ok = ok_cost[i].first;
    v[i].cost = ok_cost[i].second;
  }
  return v;
}

TEST(Optimum, CheapestOptimisedClass) {
  EXPECT_EQ(optimum_of(classes_of({{true, 9.0}, {true, 7.5}, {false, 1.0}, {true, 8.0}})), 1);
}

TEST(Optimum, NoneWhenNoClassWasOptimised) {
  EXPECT_EQ(optimum_of({}), -1);
  EXPECT_EQ(optimum_of(classes_of({{false, 1.0}, {false, INFINITY}})), -1);
}

TEST(Optimum, MirrorClassesTiedByRoundingNameTheFirst) {
  // gamma = 2's two optima, elbow up first: the later one is 3.5e-15 cheaper.
  const double up = 7.90714172307878, down = 7.90714172307529;
  ASSERT_LT(down, up);
  EXPECT_EQ(optimum_of(classes_of({{false, 1.0}, {true, up}, {true, 9.1}, {true, down}})), 1);
  // A real difference, far above rounding, is not a tie.
  EXPECT_EQ(optimum_of(classes_of({{true, 7.9072}, {true, 7.9071}})), 1);
  EXPECT_EQ(optimum_of(classes_of({{true, 7.9071 * (1 + 2e-8)}, {true, 7.9071}})), 1);
  EXPECT_EQ(optimum_of(classes_of({{true, 7.9071 * (1 + 5e-9)}, {true, 7.9071}})), 0);
}

}  // namespace
