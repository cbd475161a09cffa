#pragma once
// Shared by the compositing passes: a tile's Gaussians staged in shared memory, the per-pixel
// sigma and alpha with the CPU kernel's expression and thresholds, the channel dispatch and the
// per-tile launch.
#include <type_traits>

#include "splat/cuda/common.cuh"

namespace gh::splat::cuda {

constexpr int kBlockPixels = kTileSize * kTileSize;  // threads per block, one per pixel

template <typename T>
struct StagedSplat {
  int32_t g;  // global Gaussian index
  T mean_x, mean_y, conic_a, conic_b, conic_c, opacity, depth;
};

template <typename T>
__device__ inline void Stage(const ScreenSplat<T>* splats, int32_t g, StagedSplat<T>* out) {
  const ScreenSplat<T>& s = splats[g];
  out->g = g;
  out->mean_x = s.mean_x;
  out->mean_y = s.mean_y;
  out->conic_a = s.conic_a;
  out->conic_b = s.conic_b;
  out->conic_c = s.conic_c;
  out->opacity = s.opacity;
  out->depth = s.depth;
}

// sigma = 0.5 (a dx^2 + c dy^2) + b dx dy with dx, dy = mean - pixel centre, grouped as the CPU's
// RowSigma.
template <typename T>
__device__ inline T Sigma(const StagedSplat<T>& s, T dx, T dy) {
  return T(0.5) * s.conic_a * dx * dx + (T(0.5) * s.conic_c * dy * dy + s.conic_b * dy * dx);
}

// exp(-sigma) for sigma >= 0 with the CPU's clamp of the exponent at -30 (ExpNonPositive).
__device__ inline float ExpNeg(float sigma) { return __expf(fmaxf(-30.0f, fminf(0.0f, -sigma))); }
__device__ inline double ExpNeg(double sigma) { return exp(fmax(-30.0, fmin(0.0, -sigma))); }

// Calls f(std::integral_constant<int, MAXC>) with the smallest supported channel bound MAXC >=
// channels.
template <typename F>
void DispatchChannels(int channels, F&& f) {
  if (channels <= 4) {
    f(std::integral_constant<int, 4>());
  } else if (channels <= 8) {
    f(std::integral_constant<int, 8>());
  } else if (channels <= 16) {
    f(std::integral_constant<int, 16>());
  } else if (channels <= kMaxChannels) {
    f(std::integral_constant<int, kMaxChannels>());
  } else {
    throw std::runtime_error("splat CUDA kernels: " + std::to_string(channels) +
                             " feature channels, at most " + std::to_string(kMaxChannels));
  }
}

// Calls launch(max_channels, grid, block) (max_channels as DispatchChannels gives it) for the
// compositing passes' launch: one block per tile of every image, one thread per pixel. Nothing
// when there are no images.
template <typename F>
void LaunchPerTile(const SplatShape& shape, F&& launch) {
  if (shape.batch == 0) return;
  const dim3 grid(shape.TilesX(), shape.TilesY(), static_cast<unsigned>(shape.batch));
  const dim3 block(kTileSize, kTileSize);
  DispatchChannels(shape.channels, [&](auto max_channels) { launch(max_channels, grid, block); });
}

}  // namespace gh::splat::cuda
