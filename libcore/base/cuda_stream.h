#pragma once
// The current CUDA stream of LibTorch for the current device, as void* (the type the CUDA
// launchers of splat/cuda and geom/cuda take), so that the kernels queue behind the torch ops of
// the same stream. Only for CUDA builds (GH_WITH_CUDA): c10/cuda exists only in a CUDA LibTorch.
// Header-only; include it from torch code only.
#if defined(GH_WITH_CUDA) && !defined(GH_CUDA_COMPILE_CHECK)
#include <c10/cuda/CUDAStream.h>
#endif

namespace gh {

#if defined(GH_WITH_CUDA)
inline void* CurrentCudaStream() {
#if defined(GH_CUDA_COMPILE_CHECK)
  // The compile check of the glue against a CPU LibTorch (libcore/CMakeLists.txt) is never linked.
  return nullptr;
#else
  return static_cast<void*>(c10::cuda::getCurrentCUDAStream().stream());
#endif
}
#endif

}  // namespace gh
