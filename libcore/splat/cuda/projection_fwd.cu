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
  if (finite && opacity >= T(splat::kSplatMinAlpha)) {
    const DevCamera<T> cam = LoadCamera(world_from_cam + 16 * b, k_norm + 9 * b, width, height);
    if (ProjectCore(cam, mean, quat, scale, T(shape.near_plane), T(shape.far_plane), T(shape.eps2d),
                    &p) &&
        p.det > T(0)) {
      out.visible = SplatOnScreen(cam, p.mean_cam[0], p.mean_cam[1], p.mean_cam[2], p.cov_a,
                                  p.cov_b, p.cov_c, p.det, opacity, width, height, &out);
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
