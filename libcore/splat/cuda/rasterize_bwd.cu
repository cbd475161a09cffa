// Backward of the compositing: each pixel walks its tile's Gaussians back to front from its last
// contributor, recovering the transmittance in front of each one (T / (1 - alpha)) and the colour
// behind it (gsplat's accumulated buffer recurrence), with the CPU kernel's formulas and clamps
// (kernel.cpp, BackwardImpl). A Gaussian's gradients are summed over the warp's pixels with
// shuffles, then added atomically.
#include "splat/cuda/raster_common.cuh"

namespace gh::splat::cuda {
namespace {

constexpr unsigned kFullMask = 0xffffffffu;

template <typename T>
__device__ inline T WarpSum(T v) {
#pragma unroll
  for (int offset = 16; offset > 0; offset /= 2) v += __shfl_down_sync(kFullMask, v, offset);
  return v;
}

// Sums one Gaussian's gradients over the warp's pixels and adds them (lane 0) to its slots:
// g_screen = d(mean x, mean y, conic a, b, c, opacity), g_depth, g_f = d(features).
template <typename T, int MAXC>
__device__ inline void AddWarpSums(bool lane0, int32_t g, int C, T (&g_screen)[6], T g_depth,
                                   T (&g_f)[MAXC], T* grad_screen, T* grad_depth_g,
                                   T* grad_features_g) {
#pragma unroll
  for (int i = 0; i < 6; ++i) g_screen[i] = WarpSum(g_screen[i]);
  g_depth = WarpSum(g_depth);
#pragma unroll
  for (int c = 0; c < MAXC; ++c) {
    if (c < C) g_f[c] = WarpSum(g_f[c]);
  }
  if (!lane0) return;
  T* gs = grad_screen + 6 * int64_t(g);
#pragma unroll
  for (int i = 0; i < 6; ++i) atomicAdd(gs + i, g_screen[i]);
  atomicAdd(grad_depth_g + g, g_depth);
  T* gf = grad_features_g + int64_t(g) * C;
#pragma unroll
  for (int c = 0; c < MAXC; ++c) {
    if (c < C) atomicAdd(gf + c, g_f[c]);
  }
}

template <typename T, int MAXC>
__global__ void __launch_bounds__(kBlockPixels)
    RasterizeBackwardKernel(SplatShape shape, const ScreenSplat<T>* __restrict__ splats,
                            const T* __restrict__ features, const T* __restrict__ background,
                            const int32_t* __restrict__ tile_ranges,
                            const int32_t* __restrict__ tile_gaussians,
                            const T* __restrict__ final_transmittance,
                            const int32_t* __restrict__ last_contributor,
                            const T* __restrict__ grad_features, const T* __restrict__ grad_alpha,
                            const T* __restrict__ grad_depth_sum, T* grad_screen,
                            T* grad_features_g, T* grad_depth_g, T* grad_background) {
  __shared__ StagedSplat<T> staged[kBlockPixels];
  __shared__ int32_t block_last;
  const int b = blockIdx.z;
  const int64_t tile = (int64_t(b) * shape.TilesY() + blockIdx.y) * shape.TilesX() + blockIdx.x;
  const int x = blockIdx.x * kTileSize + threadIdx.x, y = blockIdx.y * kTileSize + threadIdx.y;
  const int rank = threadIdx.y * kTileSize + threadIdx.x;
  const bool inside = x < shape.width && y < shape.height;
  const int C = shape.channels;
  const T px = T(x) + T(0.5), py = T(y) + T(0.5);
  const int32_t begin = tile_ranges[2 * tile];
  const int64_t pixel = (int64_t(b) * shape.height + y) * shape.width + x;
  const T* bg = background + int64_t(b) * C;

  // Per-pixel state; pixels outside the image take part in the warp sums with zeros.
  T g_pix[MAXC];
  T t_final = 1, g_a = 0, g_d = 0, bg_dot = 0;
  int32_t last = -1;
  if (inside) {
    t_final = final_transmittance[pixel];
    g_a = grad_alpha[pixel];
    g_d = grad_depth_sum[pixel];
    last = last_contributor[pixel];
  }
#pragma unroll
  for (int c = 0; c < MAXC; ++c) {
    g_pix[c] = inside && c < C ? grad_features[pixel * C + c] : T(0);
    if (c < C) bg_dot += g_pix[c] * bg[c];
    // dL/d(background) = sum over pixels of T_final dL/dC.
    if (c < C) {
      const T g_bg = WarpSum(inside ? t_final * g_pix[c] : T(0));
      if (rank % 32 == 0 && g_bg != T(0)) {
        atomicAdd(grad_background + int64_t(b) * C + c, g_bg);
      }
    }
  }
  T trans = t_final;            // transmittance behind the current Gaussian
  T behind = t_final * bg_dot;  // sum_c dL/dC_c * (colour behind, background included)

  if (rank == 0) block_last = -1;
  __syncthreads();
  if (last >= 0) atomicMax(&block_last, last);
  __syncthreads();
  const int32_t stop = begin + block_last + 1;  // one past the block's last contributor
  for (int32_t batch_end = stop; batch_end > begin; batch_end -= kBlockPixels) {
    const int32_t batch_begin = max(begin, batch_end - kBlockPixels);
    __syncthreads();                            // the previous batch is no longer read
    const int32_t slot = batch_end - 1 - rank;  // back to front
    if (slot >= batch_begin) Stage(splats, tile_gaussians[slot], &staged[rank]);
    __syncthreads();
    const int n = batch_end - batch_begin;
    for (int j = 0; j < n; ++j) {
      const StagedSplat<T>& s = staged[j];
      const int32_t k = batch_end - 1 - j - begin;  // position in the tile's list
      const T dx = s.mean_x - px, dy = s.mean_y - py;
      const T sigma = Sigma(s, dx, dy);
      const T e = ExpNeg(sigma);
      const T raw = s.opacity * e;
      const T alpha = Min(T(splat::kSplatMaxAlpha), raw);
      const bool valid = k <= last && sigma >= T(0) && alpha >= T(splat::kSplatMinAlpha);
      if (!__any_sync(kFullMask, valid)) continue;
      T g_mean_x = 0, g_mean_y = 0, g_ca = 0, g_cb = 0, g_cc = 0, g_op = 0, g_depth = 0;
      T g_f[MAXC];
      const T* f = features + int64_t(s.g) * C;
      if (valid) {
        T f_dot_g = s.depth * g_d;
#pragma unroll
        for (int c = 0; c < MAXC; ++c) {
          if (c < C) f_dot_g += f[c] * g_pix[c];
        }
        const T inv = T(1) / (T(1) - alpha);
        const T before = trans * inv;  // transmittance in front of this Gaussian
        const T g_alpha_p = before * f_dot_g - behind * inv + g_a * t_final * inv;
        if (raw <= T(splat::kSplatMaxAlpha)) {  // no gradient through the 0.99 clamp
          const T g_sigma = -g_alpha_p * alpha;
          g_mean_x = g_sigma * (s.conic_a * dx + s.conic_b * dy);
          g_mean_y = g_sigma * (s.conic_b * dx + s.conic_c * dy);
          g_ca = T(0.5) * g_sigma * dx * dx;
          g_cb = g_sigma * dx * dy;
          g_cc = T(0.5) * g_sigma * dy * dy;
          g_op = g_alpha_p * e;
        }
        const T w = alpha * before;
#pragma unroll
        for (int c = 0; c < MAXC; ++c) g_f[c] = c < C ? w * g_pix[c] : T(0);
        g_depth = w * g_d;
        behind += w * f_dot_g;
        trans = before;
      } else {
#pragma unroll
        for (int c = 0; c < MAXC; ++c) g_f[c] = 0;
      }
      T g_screen[6] = {g_mean_x, g_mean_y, g_ca, g_cb, g_cc, g_op};
      AddWarpSums<T, MAXC>(rank % 32 == 0, s.g, C, g_screen, g_depth, g_f, grad_screen,
                           grad_depth_g, grad_features_g);
    }
  }
}

}  // namespace

template <typename T>
void RasterizeBackward(const SplatShape& shape, const RasterInputs<T>& in,
                       const T* final_transmittance, const int32_t* last_contributor,
                       const T* grad_features, const T* grad_alpha, const T* grad_depth_sum,
                       T* grad_screen, T* grad_features_g, T* grad_depth_g, T* grad_background,
                       void* stream) {
  LaunchPerTile(shape, [&](auto max_channels, dim3 grid, dim3 block) {
    RasterizeBackwardKernel<T, decltype(max_channels)::value><<<grid, block, 0, AsStream(stream)>>>(
        shape, in.splats, in.features, in.background, in.tile_ranges, in.tile_gaussians,
        final_transmittance, last_contributor, grad_features, grad_alpha, grad_depth_sum,
        grad_screen, grad_features_g, grad_depth_g, grad_background);
    GH_CUDA_CHECK_LAUNCH("RasterizeBackwardKernel");
  });
}

#define GH_INSTANTIATE(T)                                                                          \
  template void RasterizeBackward<T>(const SplatShape&, const RasterInputs<T>&, const T*,          \
                                     const int32_t*, const T*, const T*, const T*, T*, T*, T*, T*, \
                                     void*);
GH_INSTANTIATE(float)
GH_INSTANTIATE(double)
#undef GH_INSTANTIATE

}  // namespace gh::splat::cuda
