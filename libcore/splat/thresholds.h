#pragma once
// gsplat's compositing thresholds, shared by the CPU kernel, the CUDA kernels (splat/cuda) and
// their tests. Torch-free, so that nvcc compiles it.

namespace gh::splat {

constexpr double kSplatMinAlpha = 1.0 / 255.0;   // a Gaussian with alpha below this is skipped
constexpr double kSplatMaxAlpha = 0.99;          // alpha is clamped to this (gradient zero there)
constexpr double kSplatMinTransmittance = 1e-4;  // compositing stops before T would reach this
constexpr double kSplatFovClampFraction = 0.3;   // Jacobian clamp: field of view plus 30%
constexpr double kSplatMaxSigmas = 3.33;         // screen extent bound, in standard deviations
constexpr int kSplatTileSize = 8;                // pixels per tile side (CPU kernel)

}  // namespace gh::splat
