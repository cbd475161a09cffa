#include <gtest/gtest.h>

#include "base/allocator.h"
#include "base/log.h"

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  gh::SetQuiet(true);
  // Links the malloc settings the tools get from lib3dghcore.so into every test binary too.
  (void)gh::AllocatorTuned();
  return RUN_ALL_TESTS();
}
