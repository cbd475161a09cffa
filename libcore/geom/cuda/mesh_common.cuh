#pragma once
// Device helpers of the mesh label rasterizer: error checks, and the edge function of
// base/raster.cpp on points (geom/mesh_raster_math.h has the formulas shared with the CPU).
#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "base/cuda_check.cuh"
#include "geom/cuda/mesh_raster_cuda.h"
#include "geom/mesh_raster_math.h"

namespace gh::geom::cuda {

constexpr double kMinDepth = 1e-8;  // kRasterMinDepth (base/raster.h)

using gh::cuda::AsStream;
using gh::cuda::BlocksFor;

// cam [3] = the rigid cam_from_world m (row-major 4x4) applied to the world point p [3].
__device__ inline void CamFromWorld(const double* m, const double* p, double cam[3]) {
  for (int r = 0; r < 3; ++r)
    cam[r] = m[4 * r] * p[0] + m[4 * r + 1] * p[1] + m[4 * r + 2] * p[2] + m[4 * r + 3];
}

// Vertex i of a launch over the B x V vertices of every view: its view's camera (cam_from_world
// [4,4] and k_pixels [3,3]) and the vertex in that camera's frame.
struct CamVertex {
  const double* m;  // cam_from_world of the view
  const double* k;  // k_pixels of the view
  double cam[3];
};

__device__ inline CamVertex VertexInCamera(const MeshShape& shape, const double* vertices,
                                           const double* cam_from_world, const double* k_pixels,
                                           int64_t i) {
  const int64_t b = i / shape.num_vertices;
  CamVertex v;
  v.m = cam_from_world + 16 * b;
  v.k = k_pixels + 9 * b;
  CamFromWorld(v.m, vertices + 3 * i, v.cam);
  return v;
}

struct P2 {
  double x, y, z;
};

__device__ inline P2 LoadPoint(const double* screen, int64_t v) {
  return {screen[3 * v], screen[3 * v + 1], screen[3 * v + 2]};
}

__device__ inline double EdgeFn(const P2& a, const P2& b, double x, double y) {
  return geom::EdgeFn(a.x, a.y, b.x, b.y, x, y);
}

}  // namespace gh::geom::cuda
