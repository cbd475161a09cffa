// Tile intersection and depth sort: every visible splat is paired with each 16 x 16 tile that its
// extent ellipse reaches (key: tile << 32 | depth), the pairs are radix-sorted with CUB (stable, so
// equal depths keep Gaussian order as on the CPU) and each tile's range of pairs is found.
#include <cub/cub.cuh>

#include "splat/cuda/common.cuh"
#include "splat/tile_bounds.h"

namespace gh::splat::cuda {
namespace {

// Calls visit(tile_in_image) for every tile whose pixel centres the ellipse d^T C d <= extent^2
// may reach: per row of tiles, the columns of the ellipse cut to the row's band of pixel centres
// (splat/tile_bounds.h, as on the CPU). A superset of the CPU's tiles (which also cut each column
// of tiles to its rows): the extra ones hold only pixels where alpha < 1/255, which compositing
// skips.
template <typename T, typename Visit>
__device__ void ForEachTile(const ScreenSplat<T>& s, int tiles_x, Visit visit) {
  const ExtentEllipse<T> e = MakeExtentEllipse<T>(s);
  const int ty0 = s.row0 / kTileSize, ty1 = s.row1 / kTileSize;
  const T dy_right = RightmostDy(e);
  for (int ty = ty0; ty <= ty1; ++ty) {
    int col0 = s.col0, col1 = s.col1;
    if (ty1 > ty0) {
      int first, last;
      if (!ColumnsInRows(e, dy_right, ty * kTileSize, ty * kTileSize + kTileSize, &first, &last)) {
        continue;
      }
      col0 = Max(col0, first);
      col1 = Min(col1, last);
    }
    for (int tx = col0 / kTileSize; col0 <= col1 && tx <= col1 / kTileSize; ++tx) {
      visit(ty * tiles_x + tx);
    }
  }
}

template <typename T>
__global__ void CountTilesKernel(SplatShape shape, const ScreenSplat<T>* __restrict__ splats,
                                 int32_t* tile_counts) {
  const int64_t g = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (g >= shape.batch * shape.count) return;
  const ScreenSplat<T> s = splats[g];
  int32_t n = 0;
  if (s.visible) ForEachTile(s, shape.TilesX(), [&](int) { ++n; });
  tile_counts[g] = n;
}

template <typename T>
__global__ void WritePairsKernel(SplatShape shape, const ScreenSplat<T>* __restrict__ splats,
                                 const int32_t* __restrict__ pair_ends, uint64_t* keys,
                                 int32_t* gaussians) {
  const int64_t g = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (g >= shape.batch * shape.count) return;
  const ScreenSplat<T> s = splats[g];
  if (!s.visible) return;
  const int64_t b = g / shape.count;
  const uint64_t image_tiles = uint64_t(b) * shape.TilesX() * shape.TilesY();
  // Depths are positive (>= near plane), so their float bits sort like them.
  const uint32_t depth_bits = __float_as_uint(static_cast<float>(s.depth));
  int64_t pos = g == 0 ? 0 : pair_ends[g - 1];
  const int64_t end = pair_ends[g];
  // Never past the slots CountTiles gave this Gaussian (the same function, but two compiled
  // copies); slots left over would get the sentinel tile K, which sorts last and TileRanges skips.
  ForEachTile(s, shape.TilesX(), [&](int tile) {
    if (pos < end) {
      keys[pos] = (image_tiles + uint64_t(tile)) << 32 | depth_bits;
      gaussians[pos] = static_cast<int32_t>(g);
    }
    ++pos;
  });
  for (; pos < end; ++pos) {
    keys[pos] = uint64_t(shape.NumTiles()) << 32;
    gaussians[pos] = static_cast<int32_t>(g);
  }
}

__global__ void TileRangesKernel(const uint64_t* __restrict__ keys, int64_t pairs,
                                 int64_t num_tiles, int32_t* tile_ranges) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= pairs) return;
  const uint64_t tile = keys[i] >> 32;
  if (tile >= uint64_t(num_tiles)) return;  // sentinel (see WritePairsKernel)
  if (i == 0 || (keys[i - 1] >> 32) != tile) tile_ranges[2 * tile] = static_cast<int32_t>(i);
  if (i == pairs - 1 || (keys[i + 1] >> 32) != tile) {
    tile_ranges[2 * tile + 1] = static_cast<int32_t>(i + 1);
  }
}

__global__ void PairDepthKeysKernel(const ScreenSplat<double>* __restrict__ splats,
                                    const int32_t* __restrict__ gaussians, int64_t pairs,
                                    uint64_t* depth_keys) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= pairs) return;
  depth_keys[i] = static_cast<uint64_t>(__double_as_longlong(splats[gaussians[i]].depth));
}

constexpr int kThreads = 256;

}  // namespace

void PairDepthKeys(const ScreenSplat<double>* splats, const int32_t* gaussians, int64_t pairs,
                   uint64_t* depth_keys, void* stream) {
  if (pairs == 0) return;
  PairDepthKeysKernel<<<BlocksFor(pairs, kThreads), kThreads, 0, AsStream(stream)>>>(
      splats, gaussians, pairs, depth_keys);
  GH_CUDA_CHECK_LAUNCH("PairDepthKeysKernel");
}

template <typename T>
void CountTiles(const SplatShape& shape, const ScreenSplat<T>* splats, int32_t* tile_counts,
                void* stream) {
  const int64_t total = shape.batch * shape.count;
  if (total == 0) return;
  CountTilesKernel<T>
      <<<BlocksFor(total, kThreads), kThreads, 0, AsStream(stream)>>>(shape, splats, tile_counts);
  GH_CUDA_CHECK_LAUNCH("CountTilesKernel");
}

size_t ScanTempBytes(int64_t n) {
  size_t bytes = 0;
  GH_CUDA_CHECK(cub::DeviceScan::InclusiveSum(nullptr, bytes, static_cast<const int32_t*>(nullptr),
                                              static_cast<int32_t*>(nullptr), static_cast<int>(n)));
  return bytes;
}

void InclusiveScan(const int32_t* in, int32_t* out, int64_t n, void* temp, size_t temp_bytes,
                   void* stream) {
  if (n == 0) return;
  GH_CUDA_CHECK(cub::DeviceScan::InclusiveSum(temp, temp_bytes, in, out, static_cast<int>(n),
                                              AsStream(stream)));
}

template <typename T>
void WriteTilePairs(const SplatShape& shape, const ScreenSplat<T>* splats, const int32_t* pair_ends,
                    uint64_t* keys, int32_t* gaussians, void* stream) {
  const int64_t total = shape.batch * shape.count;
  if (total == 0) return;
  WritePairsKernel<T><<<BlocksFor(total, kThreads), kThreads, 0, AsStream(stream)>>>(
      shape, splats, pair_ends, keys, gaussians);
  GH_CUDA_CHECK_LAUNCH("WritePairsKernel");
}

size_t SortTempBytes(int64_t pairs, int key_bits) {
  size_t bytes = 0;
  GH_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(
      nullptr, bytes, static_cast<const uint64_t*>(nullptr), static_cast<uint64_t*>(nullptr),
      static_cast<const int32_t*>(nullptr), static_cast<int32_t*>(nullptr), static_cast<int>(pairs),
      0, key_bits));
  return bytes;
}

void SortTilePairs(const uint64_t* keys_in, uint64_t* keys_out, const int32_t* gaussians_in,
                   int32_t* gaussians_out, int64_t pairs, int key_bits, void* temp,
                   size_t temp_bytes, void* stream) {
  if (pairs == 0) return;
  GH_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp, temp_bytes, keys_in, keys_out, gaussians_in,
                                                gaussians_out, static_cast<int>(pairs), 0, key_bits,
                                                AsStream(stream)));
}

void TileRanges(const uint64_t* sorted_keys, int64_t pairs, int64_t num_tiles, int32_t* tile_ranges,
                void* stream) {
  GH_CUDA_CHECK(cudaMemsetAsync(tile_ranges, 0, sizeof(int32_t) * 2 * num_tiles, AsStream(stream)));
  if (pairs == 0) return;
  TileRangesKernel<<<BlocksFor(pairs, kThreads), kThreads, 0, AsStream(stream)>>>(
      sorted_keys, pairs, num_tiles, tile_ranges);
  GH_CUDA_CHECK_LAUNCH("TileRangesKernel");
}

#define GH_INSTANTIATE(T)                                                                   \
  template void CountTiles<T>(const SplatShape&, const ScreenSplat<T>*, int32_t*, void*);   \
  template void WriteTilePairs<T>(const SplatShape&, const ScreenSplat<T>*, const int32_t*, \
                                  uint64_t*, int32_t*, void*);
GH_INSTANTIATE(float)
GH_INSTANTIATE(double)
#undef GH_INSTANTIATE

}  // namespace gh::splat::cuda
