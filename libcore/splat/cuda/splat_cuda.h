#pragma once
// CUDA launchers of the Gaussian splatting passes (one .cu file per pass, laid out like gsplat's
// csrc): EWA projection, tile binning with CUB's radix sort, front-to-back compositing, and their
// backward passes. The math and thresholds are the CPU renderer's (splat/projection.cpp,
// splat/kernel.cpp, ../shared/notes/splatting.md); the result does not depend on the tile size, so
// the GPU uses 16 x 16 tiles (one thread per pixel) where the CPU uses 8 x 8.
//
// Plain C++ interface (no torch, no CUDA headers): device pointers, sizes and the cudaStream_t as
// void*. T is float or double. Notation: B images, N Gaussians per image, G = B * N Gaussians in
// all (global index g = b * N + n), C feature channels, H x W pixels, K = B * tiles_y * tiles_x
// tiles in all (tile index k = b * tiles + ty * tiles_x + tx), P (Gaussian, tile) pairs.
// Launchers return after queueing their work on `stream`; errors are thrown as std::runtime_error.
#include <cstddef>
#include <cstdint>

#include "base/host_device.h"
#include "base/image_batch_shape.h"

namespace gh::splat::cuda {

constexpr int kTileSize = 16;     // pixels per tile side (one 16 x 16 thread block per tile)
constexpr int kMaxChannels = 32;  // C <= kMaxChannels (the compositing keeps C sums in registers)

// Screen-space result of projecting one Gaussian (the CPU's Splat<T>, plus the culling flag).
template <typename T>
struct ScreenSplat {
  T mean_x, mean_y;             // pixels, pixel centres at +0.5
  T conic_a, conic_b, conic_c;  // inverse of the dilated 2D covariance: [[a, b], [b, c]]
  T opacity;
  T depth;                         // camera z, world units
  T extent_sq;                     // squared Mahalanobis radius where alpha falls to 1/255
  int32_t col0, row0, col1, row1;  // inclusive pixel rectangle of the extent, clipped to the image
  int32_t visible;                 // 0: culled (then every other field is unspecified)
};

// Per-image camera and raster settings, shared by all passes.
struct SplatShape : gh::cuda::ImageBatchShape {  // B, W, H
  int64_t count = 0;                             // N
  int channels = 0;                              // C
  double near_plane = 0;                         // world units
  double far_plane = 0;                          // world units
  double eps2d = 0;                              // pixels^2, low-pass dilation
  GH_HD int TilesX() const { return (width + kTileSize - 1) / kTileSize; }
  GH_HD int TilesY() const { return (height + kTileSize - 1) / kTileSize; }
  GH_HD int64_t NumTiles() const { return batch * TilesX() * TilesY(); }  // K
};

// --- projection_fwd.cu -------------------------------------------------------------------------
// means [G,3] world; quats [G,4] w,x,y,z (normalised inside); scales [G,3] world standard
// deviations; opacities [G]; world_from_cam [B,4,4] rigid, OpenCV axes; k_norm [B,3,3] intrinsics
// normalised by the image size. -> splats [G].
template <typename T>
void ProjectForward(const SplatShape& shape, const T* means, const T* quats, const T* scales,
                    const T* opacities, const T* world_from_cam, const T* k_norm,
                    ScreenSplat<T>* splats, void* stream);

// --- projection_bwd.cu -------------------------------------------------------------------------
// Inputs as ProjectForward, with splats [G] from it; grad_screen [G,6] dL/d(mean x, mean y,
// conic a, b, c, opacity); grad_depth [G] dL/d(camera depth). -> grad_means [G,3],
// grad_quats [G,4], grad_scales [G,3], grad_opacities [G] (every entry written; 0 when culled).
template <typename T>
void ProjectBackward(const SplatShape& shape, const T* means, const T* quats, const T* scales,
                     const T* world_from_cam, const T* k_norm, const ScreenSplat<T>* splats,
                     const T* grad_screen, const T* grad_depth, T* grad_means, T* grad_quats,
                     T* grad_scales, T* grad_opacities, void* stream);

// --- tile_binning.cu ---------------------------------------------------------------------------
// Tiles reached by each splat's extent ellipse (the CPU's tight per-row test, on 16 px tiles).
// splats [G] -> tile_counts [G] int32 (0 when culled).
template <typename T>
void CountTiles(const SplatShape& shape, const ScreenSplat<T>* splats, int32_t* tile_counts,
                void* stream);
// Inclusive prefix sum of n int32 values (CUB). temp: device scratch of ScanTempBytes(n) bytes.
size_t ScanTempBytes(int64_t n);
void InclusiveScan(const int32_t* in, int32_t* out, int64_t n, void* temp, size_t temp_bytes,
                   void* stream);
// splats [G], pair_ends [G] (inclusive scan of tile_counts) -> keys [P] uint64 (tile k << 32 |
// depth bits as float32) and gaussians [P] int32 (g), grouped by Gaussian.
template <typename T>
void WriteTilePairs(const SplatShape& shape, const ScreenSplat<T>* splats, const int32_t* pair_ends,
                    uint64_t* keys, int32_t* gaussians, void* stream);
// For float64 scenes: keys [P] = the float64 bits of each pair's Gaussian depth (positive, so they
// sort like the depths), for a stable pre-sort that makes the float32 depth key of the main sort
// exact (equal float32 depths then keep their float64 order, as on the CPU).
// splats [G], gaussians [P] -> depth_keys [P].
void PairDepthKeys(const ScreenSplat<double>* splats, const int32_t* gaussians, int64_t pairs,
                   uint64_t* depth_keys, void* stream);
// Stable radix sort of P pairs by key (CUB), so each tile's pairs come out front to back, ties
// in Gaussian order as on the CPU. keys_in/gaussians_in [P] -> keys_out/gaussians_out [P].
// key_bits: bits of the key to sort (32 + the bits of K; tile K is the sentinel of unused slots).
size_t SortTempBytes(int64_t pairs, int key_bits);
void SortTilePairs(const uint64_t* keys_in, uint64_t* keys_out, const int32_t* gaussians_in,
                   int32_t* gaussians_out, int64_t pairs, int key_bits, void* temp,
                   size_t temp_bytes, void* stream);
// sorted keys [P] -> tile_ranges [K,2] int32: [begin, end) of each tile's pairs (zero-filled first
// by the launcher).
void TileRanges(const uint64_t* sorted_keys, int64_t pairs, int64_t num_tiles, int32_t* tile_ranges,
                void* stream);

// What both compositing passes read.
template <typename T>
struct RasterInputs {
  const ScreenSplat<T>* splats;   // [G]
  const T* features;              // [G,C]
  const T* background;            // [B,C]
  const int32_t* tile_ranges;     // [K,2]
  const int32_t* tile_gaussians;  // [P] (sorted gaussians)
};

// --- rasterize_fwd.cu --------------------------------------------------------------------------
// in (RasterInputs) -> out_features [B,H,W,C] (background blended in), out_alpha [B,H,W] (1 - final
// T), out_depth_sum [B,H,W] (sum of weight * depth), final_transmittance [B,H,W], last_contributor
// [B,H,W] int32 (position in the tile's range of the last Gaussian that contributed, -1 when none).
template <typename T>
void RasterizeForward(const SplatShape& shape, const RasterInputs<T>& in, T* out_features,
                      T* out_alpha, T* out_depth_sum, T* final_transmittance,
                      int32_t* last_contributor, void* stream);

// --- rasterize_bwd.cu --------------------------------------------------------------------------
// The forward's inputs plus its final_transmittance and last_contributor; grad_features
// [B,H,W,C], grad_alpha [B,H,W], grad_depth_sum [B,H,W]. Accumulates (atomically; zero them first)
// into grad_screen [G,6] (mean x, y, conic a, b, c, opacity), grad_features_g [G,C],
// grad_depth_g [G] and grad_background [B,C].
template <typename T>
void RasterizeBackward(const SplatShape& shape, const RasterInputs<T>& in,
                       const T* final_transmittance, const int32_t* last_contributor,
                       const T* grad_features, const T* grad_alpha, const T* grad_depth_sum,
                       T* grad_screen, T* grad_features_g, T* grad_depth_g, T* grad_background,
                       void* stream);

}  // namespace gh::splat::cuda
