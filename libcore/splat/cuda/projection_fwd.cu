// EWA projection of every Gaussian to a screen-space splat (ProjectGaussian in
// splat/projection.cpp, one thread per Gaussian).
#include "splat/cuda/common.cuh"

namespace gh::splat::cuda {
namespace {

template <typename T>
__device__ bool AllFinite(const T* v, int n) {
  bool ok = true;
  for (int i = 0; i < n; ++i) ok = ok && isfinite(v[i]);
  return ok;
}

template <typename T>
__global__ void ProjectForwardKernel(SplatShape shape, const T* __restrict__ means,
                                     const T* __restrict__ quats, const T* __restrict__ scales,
                                     const T* __restrict__ opacities,
                                     const T* __restrict__ world_from_cam,
                                     const T* __restrict__ k_norm, ScreenSplat<T>* splats) {
  const int64_t g = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (g >= shape.batch * shape.count) return;
  ScreenSplat<T> out;
  out.visible = 0;
  const T* mean = means + 3 * g;
  const T* quat = quats + 4 * g;
  const T* scale = scales + 3 * g;
  const T opacity = opacities[g];
  const int64_t b = g / shape.count;
  const int width = shape.width, height = shape.height;
  DevProjection<T> p;
  const bool finite =
      AllFinite(mean, 3) && AllFinite(quat, 4) && AllFinite(scale, 3) && isfinite(opacity);
  if (finite && opacity >= T(kSplatMinAlpha)) {
    const DevCamera<T> cam = LoadCamera(world_from_cam + 16 * b, k_norm + 9 * b, width, height);
    if (ProjectCore(cam, mean, quat, scale, T(shape.near_plane), T(shape.far_plane), T(shape.eps2d),
                    &p) &&
        p.det > T(0)) {
      const T z = p.mean_cam[2];
      out.mean_x = cam.fx * p.mean_cam[0] / z + cam.cx;
      out.mean_y = cam.fy * p.mean_cam[1] / z + cam.cy;
      out.conic_a = p.cov_c / p.det;
      out.conic_b = -p.cov_b / p.det;
      out.conic_c = p.cov_a / p.det;
      out.opacity = opacity;
      out.depth = z;
      const T extent = DevMin(T(kSplatMaxSigmas), sqrt(T(2) * log(opacity / T(kSplatMinAlpha))));
      out.extent_sq = extent * extent;
      const T radius_x = extent * sqrt(p.cov_a), radius_y = extent * sqrt(p.cov_c);
      const T slack = T(0.01);
      const T col0 = ceil(out.mean_x - radius_x - T(0.5) - slack);
      const T col1 = floor(out.mean_x + radius_x - T(0.5) + slack);
      const T row0 = ceil(out.mean_y - radius_y - T(0.5) - slack);
      const T row1 = floor(out.mean_y + radius_y - T(0.5) + slack);
      if (col1 >= 0 && row1 >= 0 && col0 <= width - 1 && row0 <= height - 1) {
        out.col0 = static_cast<int32_t>(DevMax(T(0), col0));
        out.row0 = static_cast<int32_t>(DevMax(T(0), row0));
        out.col1 = static_cast<int32_t>(DevMin(T(width - 1), col1));
        out.row1 = static_cast<int32_t>(DevMin(T(height - 1), row1));
        out.visible = 1;
      }
    }
  }
  splats[g] = out;
}

}  // namespace

template <typename T>
void ProjectForward(const SplatShape& shape, const T* means, const T* quats, const T* scales,
                    const T* opacities, const T* world_from_cam, const T* k_norm,
                    ScreenSplat<T>* splats, void* stream) {
  const int64_t total = shape.batch * shape.count;
  if (total == 0) return;
  constexpr int kThreads = 256;
  ProjectForwardKernel<T><<<BlocksFor(total, kThreads), kThreads, 0, AsStream(stream)>>>(
      shape, means, quats, scales, opacities, world_from_cam, k_norm, splats);
  GH_CUDA_CHECK_LAUNCH("ProjectForwardKernel");
}

#define GH_INSTANTIATE(T)                                                                    \
  template void ProjectForward<T>(const SplatShape&, const T*, const T*, const T*, const T*, \
                                  const T*, const T*, ScreenSplat<T>*, void*);
GH_INSTANTIATE(float)
GH_INSTANTIATE(double)
#undef GH_INSTANTIATE

}  // namespace gh::splat::cuda
