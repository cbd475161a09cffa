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
template <typename T>
__device__ inline T Sqrt(T x) {
  return sqrt(x);
}
template <typename T>
__device__ inline T Floor(T x) {
  return floor(x);
}
template <typename T>
__device__ inline T Ceil(T x) {
  return ceil(x);
}
template <typename T>
__device__ inline T Log(T x) {
  return log(x);
}
#else
inline float Sqrt(float x) { return __builtin_sqrtf(x); }
inline double Sqrt(double x) { return __builtin_sqrt(x); }
inline float Floor(float x) { return __builtin_floorf(x); }
inline double Floor(double x) { return __builtin_floor(x); }
inline float Ceil(float x) { return __builtin_ceilf(x); }
inline double Ceil(double x) { return __builtin_ceil(x); }
inline float Log(float x) { return __builtin_logf(x); }
inline double Log(double x) { return __builtin_log(x); }
#endif

}  // namespace gh
