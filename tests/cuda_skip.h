#pragma once
// Skipping of the CUDA tests where they cannot run: a build without the CUDA kernels
// (GH_WITH_CUDA undefined), or no CUDA device visible. The reason is printed with the skip, so a
// CPU-only CI run shows these tests as skipped, never as passed.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <string>

namespace gh::test {

// Empty when the CUDA tests can run here, else why not.
inline std::string CudaSkipReason() {
#if !defined(GH_WITH_CUDA)
  return "built without the CUDA kernels (GH_CUDA=OFF: configure with nvcc and a CUDA-enabled "
         "LibTorch, e.g. scripts/gpu-check.sh)";
#else
  if (!torch::cuda::is_available()) return "built with CUDA, but no CUDA device is visible";
  return "";
#endif
}

}  // namespace gh::test

// First statement of a CUDA test.
#define GH_REQUIRE_CUDA()                                                  \
  do {                                                                     \
    const std::string gh_cuda_skip_reason = ::gh::test::CudaSkipReason();  \
    if (!gh_cuda_skip_reason.empty()) GTEST_SKIP() << gh_cuda_skip_reason; \
  } while (0)
