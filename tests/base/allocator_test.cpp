#include "base/allocator.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstdlib>
#include <cstring>

namespace gh {
namespace {

long MinorFaults() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_minflt;
}

// Allocates, touches every page, frees; returns the minor page faults this took.
long FaultsOfOneBigBuffer(size_t bytes) {
  const long before = MinorFaults();
  char* volatile buffer = static_cast<char*>(std::malloc(bytes));
  if (buffer == nullptr) return -1;
  std::memset(buffer, 1, bytes);
  const char last = buffer[bytes - 1];
  std::free(buffer);
  const long faults = MinorFaults() - before;
  return last == 1 ? faults : -1;
}

TEST(Allocator, FreedBigBuffersAreReusedWithoutPageFaults) {
  if (!AllocatorTuned()) GTEST_SKIP() << "malloc tuning switched off by the environment";
  constexpr size_t kBytes = 64u << 20;  // 16384 pages: glibc's default mmaps and unmaps these
  const long first = FaultsOfOneBigBuffer(kBytes);
  ASSERT_GE(first, 0);
  // The second buffer of the same size reuses the first one's pages.
  const long second = FaultsOfOneBigBuffer(kBytes);
  ASSERT_GE(second, 0);
  EXPECT_LT(second, 200) << "first buffer took " << first << " faults";
}

}  // namespace
}  // namespace gh
