#pragma once
// Error checks and launch sizes shared by the CUDA kernels of every module (.cu files only).
#include <cuda_runtime.h>

#include <cstdint>
#include <stdexcept>
#include <string>

namespace gh::cuda {

inline void Check(cudaError_t status, const char* what, const char* file, int line) {
  if (status != cudaSuccess) {
    throw std::runtime_error(std::string(what) + " failed at " + file + ":" + std::to_string(line) +
                             ": " + cudaGetErrorString(status));
  }
}
#define GH_CUDA_CHECK(expr) ::gh::cuda::Check((expr), #expr, __FILE__, __LINE__)
#define GH_CUDA_CHECK_LAUNCH(name) \
  ::gh::cuda::Check(cudaGetLastError(), "launch of " name, __FILE__, __LINE__)

// The stream a host wrapper was given (void* keeps cuda_runtime.h out of its header).
inline cudaStream_t AsStream(void* stream) { return static_cast<cudaStream_t>(stream); }
// Blocks of `threads` that cover n items.
inline unsigned BlocksFor(int64_t n, int threads) {
  return static_cast<unsigned>((n + threads - 1) / threads);
}

}  // namespace gh::cuda
