#pragma once
// What every CUDA launcher's shape starts with: a batch of B images of H x W pixels. The mesh
// rasterizer's (geom/cuda/mesh_raster_cuda.h) and the splatting passes' (splat/cuda/splat_cuda.h)
// add their own counts. Plain C++ (no CUDA headers), passed to kernels by value.
#include <cstdint>

namespace gh::cuda {

struct ImageBatchShape {
  int64_t batch = 0;  // B
  int width = 0;      // W
  int height = 0;     // H
};

}  // namespace gh::cuda
