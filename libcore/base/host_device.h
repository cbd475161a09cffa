#pragma once
// Scalar helpers for formulas written once for the CPU and for CUDA kernels: GH_HD marks a function
// __host__ __device__ under nvcc and is empty otherwise, so a header of GH_HD inline functions is
// included by both the .cpp and the .cu files and the two compute the same operations in the same
// order. Torch-free and Eigen-free.
#include <cstdint>

#if defined(__CUDACC__)
#define GH_HD __host__ __device__
#else
#define GH_HD
#endif

namespace gh {

template <typename T>
GH_HD inline T Min(T a, T b) {
  return b < a ? b : a;
}
template <typename T>
GH_HD inline T Max(T a, T b) {
  return a < b ? b : a;
}

// sqrt, floor, ceil and log of float or double. On the host the compiler's builtins: <cmath>'s
// wrappers come from the precompiled header, compiled before the finite-math pragma of the
// splatting kernels, and GCC does not inline across differing options; the builtins keep the pixel
// and binning loops call-free. In device code CUDA's overloads (sqrtf for a float, and so on).
#if defined(__CUDA_ARCH__)
#define GH_HD_MATH(Name, name)    \
  template <typename T>           \
  __device__ inline T Name(T x) { \
    return name(x);               \
  }
#else
#define GH_HD_MATH(Name, name)                                  \
  inline float Name(float x) { return __builtin_##name##f(x); } \
  inline double Name(double x) { return __builtin_##name(x); }
#endif
GH_HD_MATH(Sqrt, sqrt)
GH_HD_MATH(Floor, floor)
GH_HD_MATH(Ceil, ceil)
GH_HD_MATH(Log, log)
#undef GH_HD_MATH

}  // namespace gh
