#pragma once
// Fault injection for tests only (issue 22): some failures cannot be caused from the outside in a
// short run (options are range-checked, so no valid setting makes a tiny training diverge), so a
// test asks for one by an environment variable that is read at the one place the fault happens.
// Unset, as in every normal run, it changes nothing.
//   GH_TEST_FAULT_NAN_LOSS_AT_STEP=N   train: the G loss of step N (0-based) is NaN.
#include <cstdlib>

namespace gh {

constexpr const char* kTestFaultNanLossAtStep = "GH_TEST_FAULT_NAN_LOSS_AT_STEP";

// True when the environment variable `name` holds the number `at`.
inline bool TestFaultAt(const char* name, long at) {
  const char* value = std::getenv(name);
  if (value == nullptr || *value == '\0') return false;
  char* end = nullptr;
  const long wanted = std::strtol(value, &end, 10);
  return *end == '\0' && wanted == at;
}

}  // namespace gh
