#pragma once

namespace gh {

// True when lib3dghcore.so set glibc's malloc to keep freed memory (see allocator.cpp): no mmap
// for large blocks, no trimming of the heap. False when the user opted out (GH_MALLOC_TUNING=0 or
// glibc's MALLOC_* variables) or glibc refused.
bool AllocatorTuned();

}  // namespace gh
