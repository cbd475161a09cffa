// glibc malloc settings for this process, applied when lib3dghcore.so loads.
//
// By default glibc serves large blocks with mmap and hands freed memory back to the kernel, so
// every training step or fitting iteration that allocates its image-sized buffers again pays a
// page fault per 4 KiB page (measured: 87k faults/s, 43% system time in fit-hair; a 20-iteration
// fit took 13.1 s of CPU with the defaults and 6.2 s with these settings). Keeping freed memory in
// the heap lets the next iteration reuse it. The cost is that the process keeps its peak heap.
// Set GH_MALLOC_TUNING=0, or any of glibc's own MALLOC_MMAP_MAX_ / MALLOC_TRIM_THRESHOLD_ /
// MALLOC_MMAP_THRESHOLD_ variables, to keep the defaults or choose other values.
#include "base/allocator.h"

#include <malloc.h>

#include <cstdlib>
#include <cstring>
#include <initializer_list>

namespace gh {
namespace {

bool g_tuned = false;

bool UserChoseMallocSettings() {
  const char* opt_out = std::getenv("GH_MALLOC_TUNING");
  if (opt_out != nullptr && std::strcmp(opt_out, "0") == 0) return true;
  for (const char* name : {"MALLOC_MMAP_MAX_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_",
                           "MALLOC_TOP_PAD_", "GLIBC_TUNABLES"}) {
    if (std::getenv(name) != nullptr) return true;
  }
  return false;
}

__attribute__((constructor)) void TuneAllocatorAtLoad() {
  if (UserChoseMallocSettings()) return;
  // No mmap for big blocks: they come from the heap and stay there after free.
  const bool no_mmap = mallopt(M_MMAP_MAX, 0) == 1;
  // Never give the top of the heap back (per-thread arenas follow the same threshold).
  const bool no_trim = mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1 && mallopt(M_TOP_PAD, 64 << 20) == 1;
  g_tuned = no_mmap && no_trim;
}

}  // namespace

bool AllocatorTuned() { return g_tuned; }

}  // namespace gh
