// Backward pass of the mesh label rasterizer: DRTK's edge-gradient estimator over every pair of
// neighbouring pixels (one thread per pair), then the chain through the perspective projection
// (one thread per vertex); the formulas of RenderLabelsFunction::backward in geom/mesh_raster.cpp.
#include <cmath>

#include "geom/cuda/mesh_common.cuh"

namespace gh::geom::cuda {
namespace {

constexpr int kThreads = 256;

// Pairs of one view: first the W-1 horizontal pairs of every row, then the W vertical pairs of
// every row but the last.
__global__ void EdgeGradientsKernel(MeshShape shape, const double* __restrict__ screen_all,
                                    const int64_t* __restrict__ faces,
                                    const int32_t* __restrict__ face_ids_all,
                                    const float* __restrict__ image_all,
                                    const double* __restrict__ grad_all, double* grad_screen_all) {
  const int64_t width = shape.width, height = shape.height;
  const int64_t horizontal = height * (width - 1), vertical = (height - 1) * width;
  const int64_t per_view = horizontal + vertical;
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= shape.batch * per_view) return;
  const int64_t b = i / per_view, j = i % per_view;
  int64_t row_a, col_a, row_b, col_b;
  int axis;
  if (j < horizontal) {
    row_a = row_b = j / (width - 1);
    col_a = j % (width - 1);
    col_b = col_a + 1;
    axis = 0;
  } else {
    row_a = (j - horizontal) / width;
    col_a = col_b = (j - horizontal) % width;
    row_b = row_a + 1;
    axis = 1;
  }
  const int64_t pixels = width * height;
  const int32_t* ids = face_ids_all + b * pixels;
  const float* img = image_all + b * pixels;
  const double* grad = grad_all + b * pixels;
  const double* screen = screen_all + 3 * b * shape.num_vertices;
  int32_t owner;
  double s, l[3];
  if (!PairEdgeGradient(screen, faces, ids, img, grad, width, row_a, col_a, row_b, col_b, &owner,
                        &s, l)) {
    return;
  }
  double* grad_screen = grad_screen_all + 2 * b * shape.num_vertices;
  for (int k = 0; k < 3; ++k) atomicAdd(grad_screen + 2 * faces[3 * owner + k] + axis, -s * l[k]);
}

__global__ void ChainToWorldKernel(MeshShape shape, const double* __restrict__ vertices,
                                   const double* __restrict__ cam_from_world,
                                   const double* __restrict__ k_pixels,
                                   const double* __restrict__ grad_screen, double* grad_vertices) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= shape.batch * shape.num_vertices) return;
  double* gv = grad_vertices + 3 * i;
  const double gx = grad_screen[2 * i], gy = grad_screen[2 * i + 1];
  if (gx == 0.0 && gy == 0.0) {
    gv[0] = gv[1] = gv[2] = 0.0;
    return;
  }
  const CamVertex v = VertexInCamera(shape, vertices, cam_from_world, k_pixels, i);
  const double *m = v.m, *k = v.k, *p = v.cam;
  const double z = p[2];
  const double u = k[0] * p[0] + k[1] * p[1];
  const double w = k[3] * p[0] + k[4] * p[1];
  const double grad_cam[3] = {(gx * k[0] + gy * k[3]) / z, (gx * k[1] + gy * k[4]) / z,
                              -(gx * u + gy * w) / (z * z)};
  for (int c = 0; c < 3; ++c) {  // rotation^T grad_cam
    gv[c] = m[c] * grad_cam[0] + m[4 + c] * grad_cam[1] + m[8 + c] * grad_cam[2];
  }
}

}  // namespace

void EdgeGradients(const MeshShape& shape, const double* screen, const int64_t* faces,
                   const int32_t* face_ids, const float* image, const double* grad_image,
                   double* grad_screen, void* stream) {
  const int64_t w = shape.width, h = shape.height;
  const int64_t pairs = shape.batch * (h * (w - 1) + (h - 1) * w);
  if (pairs <= 0) return;
  EdgeGradientsKernel<<<BlocksFor(pairs, kThreads), kThreads, 0, AsStream(stream)>>>(
      shape, screen, faces, face_ids, image, grad_image, grad_screen);
  GH_CUDA_CHECK_LAUNCH("EdgeGradientsKernel");
}

void ChainToWorld(const MeshShape& shape, const double* vertices, const double* cam_from_world,
                  const double* k_pixels, const double* grad_screen, double* grad_vertices,
                  void* stream) {
  const int64_t n = shape.batch * shape.num_vertices;
  if (n == 0) return;
  ChainToWorldKernel<<<BlocksFor(n, kThreads), kThreads, 0, AsStream(stream)>>>(
      shape, vertices, cam_from_world, k_pixels, grad_screen, grad_vertices);
  GH_CUDA_CHECK_LAUNCH("ChainToWorldKernel");
}

}  // namespace gh::geom::cuda
