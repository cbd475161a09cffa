#pragma once
// Tile binning of the CPU splatting kernels: the visible splats of each image in depth order,
// gathered into compact arrays, and per tile the list of those whose extent reaches it
// (binning.cpp). Also the order in which the pixel loops of both passes take the rows of tiles.
#include <cstdint>
#include <vector>

#include "splat/pass.h"

namespace gh::splat {

constexpr int kParams = 6;  // compact_params columns: pixel mean x, y; conic a, b, c; opacity

// Fills state's compact_ids, image_offsets, compact_params, compact_features, tile_offsets,
// tile_lists and tile_rows (kernel.h) from the projected splats.
// splats [B*N] and visible [B*N] (ProjectGaussian's result and return value, index b*N+n);
// features [B*N*C], the Gaussians' features. The tile lists do not depend on the thread count.
template <typename T>
void BinSplats(const PassShape& shape, const Splat<T>* splats, const uint8_t* visible,
               const T* features, const torch::TensorOptions& scalar_options, PhaseTimer* timer,
               ForwardState* state);

// The binned splats as the pixel loops of both passes read them (views of ForwardState).
template <typename T>
struct BinnedSplats {
  const T* params;         // [V,6] pixel mean x, y; conic a, b, c; opacity
  const T* feats;          // [V,C+1] the features, then the camera depth
  const int64_t* offsets;  // [B*tiles+1] each tile's range of the lists
  const int32_t* lists;    // [pairs] compact ids, front to back
  const uint8_t* rows;     // [pairs] first and last tile row reached, r0 | r1 << 3
};
template <typename T>
BinnedSplats<T> ViewBinned(const ForwardState& state) {
  return {state.compact_params.data_ptr<T>(), state.compact_features.data_ptr<T>(),
          state.tile_offsets.data_ptr<int64_t>(), state.tile_lists.data_ptr<int32_t>(),
          state.tile_rows.data_ptr<uint8_t>()};
}

// The tasks of the pixel loops: one row of tiles of one image each (b * tiles_y + tile row), so
// that threads write disjoint stretches of the outputs (a tile row of 8 pixels is only part of a
// cache line) and share fewer Gaussians. Those with the most pairs first, so that the forward's
// dynamic schedule and the backward's round robin balance the threads.
// tile_offsets [B*tiles+1] (ForwardState) -> [B*tiles_y] job ids.
std::vector<int64_t> RowJobsByWork(const int64_t* tile_offsets, const PassShape& shape);

}  // namespace gh::splat
