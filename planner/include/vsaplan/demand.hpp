// Invariant checks, kept apart from input errors. A task the user wrote wrongly
// is an InputError (task_file.hpp; vsaplan exits 2 and names the field); a
// broken promise inside the planner is a bug: DEMAND(cond, what) throws
// InvariantError naming the condition, the reason and the place, and vsaplan
// reports it as an internal error (exit 1). Checks stay on in release builds:
// they guard results people will run on a robot.
#pragma once
#include <stdexcept>
#include <string>

namespace vsaplan {

/// A violated internal invariant (a planner bug, never bad input).
class InvariantError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

/// Throws InvariantError "file:line: invariant `cond` violated: what".
[[noreturn]] void demand_failed(const char* cond, const std::string& what, const char* file, int line);

}  // namespace vsaplan

/// Checks an invariant; throws vsaplan::InvariantError when it does not hold.
#define DEMAND(cond, what)                                                   \
  do {                                                                       \
    if (!(cond)) ::vsaplan::demand_failed(#cond, (what), __FILE__, __LINE__); \
  } while (0)
