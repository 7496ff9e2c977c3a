// Implements demand.hpp.
#include "vsaplan/demand.hpp"

namespace vsaplan {

void demand_failed(const char* cond, const std::string& what, const char* file, int line) {
  throw InvariantError(std::string(file) + ":" + std::to_string(line) + ": invariant `" + cond + "` violated: " + what);
}

}  // namespace vsaplan
