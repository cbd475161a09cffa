// Front-to-back compositing, one 16 x 16 block per tile and one thread per pixel; the tile's
// Gaussians are staged in shared memory a block's worth at a time (as gsplat does). Thresholds
// are the CPU kernel's: skip sigma < 0 and alpha < 1/255, alpha clamped to 0.99, stop before a
// Gaussian that would bring the transmittance to 1e-4 or below.
#include "splat/cuda/raster_common.cuh"

namespace gh::splat::cuda {
namespace {

template <typename T, int MAXC>
__global__ void __launch_bounds__(kBlockPixels)
    RasterizeForwardKernel(SplatShape shape, const ScreenSplat<T>* __restrict__ splats,
                           const T* __restrict__ features, const T* __restrict__ background,
                           const int32_t* __restrict__ tile_ranges,
                           const int32_t* __restrict__ tile_gaussians, T* out_features,
                           T* out_alpha, T* out_depth_sum, T* final_transmittance,
                           int32_t* last_contributor) {
  __shared__ StagedSplat<T> staged[kBlockPixels];
  const int b = blockIdx.z;
  const int tiles_x = shape.TilesX();
  const int64_t tile = (int64_t(b) * shape.TilesY() + blockIdx.y) * tiles_x + blockIdx.x;
  const int x = blockIdx.x * kTileSize + threadIdx.x, y = blockIdx.y * kTileSize + threadIdx.y;
  const int rank = threadIdx.y * kTileSize + threadIdx.x;
  const bool inside = x < shape.width && y < shape.height;
  const int C = shape.channels;
  const T px = T(x) + T(0.5), py = T(y) + T(0.5);
  const int32_t begin = tile_ranges[2 * tile], end = tile_ranges[2 * tile + 1];

  T acc[MAXC];
#pragma unroll
  for (int c = 0; c < MAXC; ++c) acc[c] = 0;
  T acc_depth = 0, trans = 1;
  int32_t last = -1;
  bool done = !inside;
  for (int32_t batch = begin; batch < end; batch += kBlockPixels) {
    // Every thread reaches this barrier (no early return), so the count is the block's.
    if (__syncthreads_count(done) == kBlockPixels) break;
    if (batch + rank < end) Stage(splats, tile_gaussians[batch + rank], &staged[rank]);
    __syncthreads();
    const int n = min(kBlockPixels, end - batch);
    for (int j = 0; j < n && !done; ++j) {
      const StagedSplat<T>& s = staged[j];
      const T dx = s.mean_x - px, dy = s.mean_y - py;
      const T sigma = Sigma(s, dx, dy);
      if (sigma < T(0)) continue;
      const T alpha = Min(T(splat::kSplatMaxAlpha), s.opacity * ExpNeg(sigma));
      if (alpha < T(splat::kSplatMinAlpha)) continue;
      const T next = trans * (T(1) - alpha);
      if (next <= T(splat::kSplatMinTransmittance)) {
        done = true;
        break;
      }
      const T w = alpha * trans;
      const T* f = features + int64_t(s.g) * C;
#pragma unroll
      for (int c = 0; c < MAXC; ++c) {
        if (c < C) acc[c] += w * f[c];
      }
      acc_depth += w * s.depth;
      trans = next;
      last = batch + j - begin;
    }
  }
  if (!inside) return;
  const int64_t pixel = (int64_t(b) * shape.height + y) * shape.width + x;
  const T* bg = background + int64_t(b) * C;
#pragma unroll
  for (int c = 0; c < MAXC; ++c) {
    if (c < C) out_features[pixel * C + c] = acc[c] + trans * bg[c];
  }
  out_alpha[pixel] = T(1) - trans;
  out_depth_sum[pixel] = acc_depth;
  final_transmittance[pixel] = trans;
  last_contributor[pixel] = last;
}

}  // namespace

template <typename T>
void RasterizeForward(const SplatShape& shape, const RasterInputs<T>& in, T* out_features,
                      T* out_alpha, T* out_depth_sum, T* final_transmittance,
                      int32_t* last_contributor, void* stream) {
  LaunchPerTile(shape, [&](auto max_channels, dim3 grid, dim3 block) {
    RasterizeForwardKernel<T, decltype(max_channels)::value><<<grid, block, 0, AsStream(stream)>>>(
        shape, in.splats, in.features, in.background, in.tile_ranges, in.tile_gaussians,
        out_features, out_alpha, out_depth_sum, final_transmittance, last_contributor);
    GH_CUDA_CHECK_LAUNCH("RasterizeForwardKernel");
  });
}

#define GH_INSTANTIATE(T)                                                                      \
  template void RasterizeForward<T>(const SplatShape&, const RasterInputs<T>&, T*, T*, T*, T*, \
                                    int32_t*, void*);
GH_INSTANTIATE(float)
GH_INSTANTIATE(double)
#undef GH_INSTANTIATE

}  // namespace gh::splat::cuda
