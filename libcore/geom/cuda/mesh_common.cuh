#pragma once
// Device helpers of the mesh label rasterizer: error checks and the edge functions of
// base/raster.cpp and geom/mesh_raster.cpp, in the same operations.
#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "geom/cuda/mesh_raster_cuda.h"

namespace gh::geom::cuda {

constexpr double kMinDepth = 1e-8;  // kRasterMinDepth (base/raster.h)

inline void Check(cudaError_t status, const char* what, const char* file, int line) {
  if (status != cudaSuccess) {
    throw std::runtime_error(std::string(what) + " failed at " + file + ":" + std::to_string(line) +
                             ": " + cudaGetErrorString(status));
  }
}
#define GH_MESH_CUDA_CHECK(expr) ::gh::geom::cuda::Check((expr), #expr, __FILE__, __LINE__)
#define GH_MESH_CHECK_LAUNCH(name) \
  ::gh::geom::cuda::Check(cudaGetLastError(), "launch of " name, __FILE__, __LINE__)

inline cudaStream_t AsStream(void* stream) { return static_cast<cudaStream_t>(stream); }
inline unsigned BlocksFor(int64_t n, int threads) {
  return static_cast<unsigned>((n + threads - 1) / threads);
}

struct P2 {
  double x, y, z;
};

__device__ inline P2 LoadPoint(const double* screen, int64_t v) {
  return {screen[3 * v], screen[3 * v + 1], screen[3 * v + 2]};
}

__device__ inline double EdgeFn(const P2& a, const P2& b, double x, double y) {
  return (b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x);
}

// Screen-space (affine) barycentrics of face f at (x, y), extrapolated outside the triangle.
__device__ inline void ScreenBary(const double* screen, const int64_t* faces, int64_t f, double x,
                                  double y, double out[3]) {
  const P2 p0 = LoadPoint(screen, faces[3 * f]);
  const P2 p1 = LoadPoint(screen, faces[3 * f + 1]);
  const P2 p2 = LoadPoint(screen, faces[3 * f + 2]);
  const double area2 = EdgeFn(p0, p1, p2.x, p2.y);
  out[0] = EdgeFn(p1, p2, x, y) / area2;
  out[1] = EdgeFn(p2, p0, x, y) / area2;
  out[2] = EdgeFn(p0, p1, x, y) / area2;
}

}  // namespace gh::geom::cuda
