// The robot/task file (JSON), documented in planner/TASK_FORMAT.md.
//
// Every field has the spec's default (PLANNER.md sections 2-3); a file names only
// what differs. Unknown keys, wrong types, non-finite numbers and inconsistent
// values are user errors: InputError names the field ("task.gamma: must be > 0").
#pragma once
#include <stdexcept>
#include <string>

#include "vsaplan/model.hpp"
#include "vsaplan/task.hpp"

namespace vsaplan {

/// A user error in an input file; what() names the field.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Planner settings that belong to the task file.
struct PlannerSettings {
  Boundary boundary = Boundary::kPeriodic;
  std::string name = "task";
};

struct TaskFile {
  Robot robot;
  Task task;
  PlannerSettings planner;
  std::string source;  ///< the file's bytes, for hashing
};

/// Parses a task file from JSON text; throws InputError naming the field.
TaskFile parse_task_file(const std::string& json_text, const std::string& origin = "task file");

/// Reads and parses a file; throws InputError when it cannot be read or is invalid.
TaskFile load_task_file(const std::string& path);

}  // namespace vsaplan
