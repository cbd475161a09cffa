// Tile binning: depth sort, compact gather and the per-tile lists (binning.h). Layout follows
// gsplat (../shared/notes/splatting.md); the ellipse-band geometry is tile_bounds.h, shared with
// the CUDA binning. Compiled assuming finite math, like the pixel loops (finite_math.h).
// clang-format off
#include "splat/finite_math.h"  // first: the options of everything below
// clang-format on
#include "splat/binning.h"

#include <omp.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <numeric>

#include "splat/tile_bounds.h"

namespace gh::splat {
namespace {

// Calls visit(tile, rows) for every tile whose pixel centres the splat's extent ellipse reaches,
// with rows = r0 | r1 << 3 the first and last tile row that it reaches there: per row of tiles the
// columns of the ellipse cut to the row's band of pixel centres, per column of tiles likewise the
// rows (tile_bounds.h).
template <typename T, typename Visit>
void ForEachTouchedTile(const Splat<T>& s, int tiles_x, Visit visit) {
  const ExtentEllipse<T> e = MakeExtentEllipse<T>(s);
  const int tx0 = s.col0 / kTile, tx1 = s.col1 / kTile, ty0 = s.row0 / kTile, ty1 = s.row1 / kTile;
  // Pixel rows reached within each column of tiles; the pixel rectangle's rows for very wide
  // splats.
  constexpr int kMaxColumns = 32;
  int column_row0[kMaxColumns], column_row1[kMaxColumns];
  const bool tight_rows = tx1 - tx0 < kMaxColumns;
  if (tight_rows) {
    const T dx_bottom = LowestDx(e);
    for (int tx = tx0; tx <= tx1; ++tx) {
      int row0 = s.row0, row1 = -1;  // no rows where the column band misses the ellipse
      if (RowsInColumns(e, dx_bottom, tx * kTile, tx * kTile + kTile, &row0, &row1)) {
        row0 = Max(s.row0, row0);
        row1 = Min(s.row1, row1);
      }
      column_row0[tx - tx0] = row0;
      column_row1[tx - tx0] = row1;
    }
  }
  const T dy_right = RightmostDy(e);
  const bool tight_columns = ty1 > ty0 && tx1 > tx0;
  for (int ty = ty0; ty <= ty1; ++ty) {
    int col0 = s.col0, col1 = s.col1;
    if (tight_columns) {
      int first, last;
      if (!ColumnsInRows(e, dy_right, ty * kTile, ty * kTile + kTile, &first, &last)) continue;
      col0 = Max(col0, first);
      col1 = Min(col1, last);
    }
    const int y0 = ty * kTile;
    for (int tx = col0 / kTile; tx <= col1 / kTile; ++tx) {
      const int row0 = tight_rows ? column_row0[tx - tx0] : s.row0;
      const int row1 = tight_rows ? column_row1[tx - tx0] : s.row1;
      const int r0 = Max(row0, y0) - y0, r1 = Min(row1, y0 + kTile - 1) - y0;
      if (r0 > r1) continue;
      visit(int64_t(ty) * tiles_x + tx, static_cast<uint8_t>(r0 | r1 << 3));
    }
  }
}

// Stable order of `ids` by increasing key.
void SortByDepth(std::vector<float>& keys, std::vector<int32_t>& ids) {
  // LSD radix sort on the float bits: depths are positive, so their bit patterns sort like them.
  const size_t n = ids.size();
  std::vector<uint32_t> bits(n), bits_tmp(n);
  std::vector<int32_t> ids_tmp(n);
  std::memcpy(bits.data(), keys.data(), n * sizeof(float));
  constexpr int kRadixBits = 11;
  constexpr uint32_t kBuckets = 1u << kRadixBits;
  std::vector<uint32_t> counts(kBuckets);
  for (int shift = 0; shift < 32; shift += kRadixBits) {
    std::fill(counts.begin(), counts.end(), 0);
    for (size_t i = 0; i < n; ++i) ++counts[(bits[i] >> shift) & (kBuckets - 1)];
    uint32_t sum = 0;
    for (uint32_t& c : counts) {
      const uint32_t here = c;
      c = sum;
      sum += here;
    }
    for (size_t i = 0; i < n; ++i) {
      const uint32_t slot = counts[(bits[i] >> shift) & (kBuckets - 1)]++;
      bits_tmp[slot] = bits[i];
      ids_tmp[slot] = ids[i];
    }
    bits.swap(bits_tmp);
    ids.swap(ids_tmp);
  }
}

void SortByDepth(std::vector<double>& keys, std::vector<int32_t>& ids) {
  std::vector<size_t> order(ids.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return keys[a] < keys[b]; });
  std::vector<int32_t> sorted(ids.size());
  for (size_t i = 0; i < order.size(); ++i) sorted[i] = ids[order[i]];
  ids.swap(sorted);
}

// The visible Gaussians of each image (n of b*N+n), depth-sorted.
template <typename T>
std::vector<std::vector<int32_t>> DepthOrder(const PassShape& shape, const Splat<T>* splats,
                                             const uint8_t* visible) {
  const int64_t batch = shape.batch, count = shape.count;
  std::vector<std::vector<int32_t>> order(batch);
#pragma omp parallel for schedule(dynamic) num_threads(shape.threads)
  for (int64_t b = 0; b < batch; ++b) {
    // Local vectors, moved in at the end: the headers in `order` share cache lines between images.
    std::vector<int32_t> ids;
    std::vector<T> keys;
    for (int64_t n = 0; n < count; ++n) {
      if (!visible[b * count + n]) continue;
      ids.push_back(static_cast<int32_t>(n));
      keys.push_back(splats[b * count + n].depth);
    }
    SortByDepth(keys, ids);
    order[b] = std::move(ids);
  }
  return order;
}

// Steps 3 and 4 of the forward pass. 3: gather the visible Gaussians in depth order and find their
// tiles, each thread for one contiguous range of compact slots (all images at once, so one large
// image is binned in parallel too). 4: fill the tile lists: within a tile, thread t's slots follow
// those of threads < t, so every list comes out in depth order. Threads never write into the same
// lists: each first sorts its pairs by tile into its own arrays, then copies whole segments for
// one contiguous range of tiles (scattering straight into the shared lists made the threads fight
// over cache lines, as two threads' segments of a tile share lines).
template <typename T>
class TileBinner {
 public:
  TileBinner(const PassShape& shape, const Splat<T>* splats, const T* features,
             const std::vector<std::vector<int32_t>>& order, PhaseTimer* timer, ForwardState* state)
      : shape_(shape),
        splats_(splats),
        features_(features),
        order_(order),
        timer_(timer),
        state_(state),
        image_offsets_(state->image_offsets.data_ptr<int64_t>()),
        num_visible_(image_offsets_[shape.batch]),
        total_tiles_(shape.batch * shape.num_tiles),
        thread_cursor_(shape.threads),
        thread_lists_(shape.threads),
        thread_list_rows_(shape.threads),
        slot_tile_count_(new int32_t[num_visible_]) {
    state->tile_offsets = torch::empty({total_tiles_ + 1}, torch::kInt64);
    tile_offsets_ = state->tile_offsets.data_ptr<int64_t>();
  }

  void Run() {
#pragma omp parallel num_threads(shape_.threads)
    {
      Thread thread(*this, omp_get_thread_num(), omp_get_num_threads());
      thread.GatherAndBin();
      thread.SortOwnPairs();
#pragma omp barrier
#pragma omp single
      Prefix(thread.nt);
      thread.Fill();
    }
  }

 private:
  // One thread's range of compact slots and its (Gaussian, tile) pairs, in slot order.
  struct Thread {
    Thread(TileBinner& binner, int t, int nt)
        : self(binner),
          t(t),
          nt(nt),
          slot_begin(binner.num_visible_ * t / nt),
          slot_end(binner.num_visible_ * (t + 1) / nt),
          cursor(size_t(binner.total_tiles_), 0) {}
    TileBinner& self;
    const int t, nt;
    const int64_t slot_begin, slot_end;
    std::vector<int32_t> tiles;      // b * num_tiles + tile, in slot order
    std::vector<uint8_t> tile_rows;  // the rows reached there
    std::vector<int64_t> cursor;     // per tile: count, then cursor

    void GatherAndBin();
    // Writes the thread's pairs at cursor[tile]++ into lists and list_rows.
    void Scatter(int32_t* lists, uint8_t* list_rows) {
      size_t next = 0;
      for (int64_t slot = slot_begin; slot < slot_end; ++slot) {
        for (int32_t j = 0; j < self.slot_tile_count_[slot]; ++j) {
          const int64_t pos = cursor[tiles[next]]++;
          lists[pos] = static_cast<int32_t>(slot);
          list_rows[pos] = tile_rows[next++];
        }
      }
    }
    void SortOwnPairs();
    void Fill();
  };

  void Prefix(int nt);

  const PassShape& shape_;
  const Splat<T>* splats_;
  const T* features_;
  const std::vector<std::vector<int32_t>>& order_;
  PhaseTimer* timer_;
  ForwardState* state_;
  const int64_t* image_offsets_;
  const int64_t num_visible_;
  const int64_t total_tiles_;
  int64_t* tile_offsets_;
  // Per thread, filled from the thread's local vectors once they are complete (the vector headers
  // of neighbouring threads share a cache line: growing them in place, push_back by push_back,
  // had the threads fight over it).
  std::vector<std::vector<int64_t>> thread_cursor_;  // per tile: count, or own offset
  std::vector<std::vector<int32_t>> thread_lists_;   // the thread's pairs by tile
  std::vector<std::vector<uint8_t>> thread_list_rows_;
  const std::unique_ptr<int32_t[]> slot_tile_count_;
  int32_t* tile_lists_ = nullptr;
  uint8_t* tile_rows_ = nullptr;
};

template <typename T>
void TileBinner<T>::Thread::GatherAndBin() {
  const int64_t batch = self.shape_.batch, count = self.shape_.count;
  const int64_t num_tiles = self.shape_.num_tiles;
  const int channels = self.shape_.channels, channels_ext = self.shape_.channels_ext;
  const int64_t* image_offsets = self.image_offsets_;
  const Splat<T>* splats = self.splats_;
  const T* features = self.features_;
  T* params = self.state_->compact_params.data_ptr<T>();
  T* feats = self.state_->compact_features.data_ptr<T>();
  int32_t* compact_ids = self.state_->compact_ids.data_ptr<int32_t>();
  int64_t b =
      std::upper_bound(image_offsets, image_offsets + batch + 1, slot_begin) - image_offsets - 1;
  for (int64_t slot = slot_begin; slot < slot_end; ++slot) {
    while (slot >= image_offsets[b + 1]) ++b;
    const std::vector<int32_t>& order = self.order_[b];
    // Depth order reads the projected Gaussians at random: fetch ahead (known addresses).
    constexpr int64_t kAhead = 16;
    if (slot + kAhead < image_offsets[b + 1]) {
      const int64_t ahead = b * count + order[slot + kAhead - image_offsets[b]];
      __builtin_prefetch(&splats[ahead]);
      __builtin_prefetch(reinterpret_cast<const char*>(&splats[ahead]) + sizeof(Splat<T>) - 1);
      __builtin_prefetch(features + ahead * channels);
    }
    const int64_t src = b * count + order[slot - image_offsets[b]];
    const Splat<T>& s = splats[src];
    compact_ids[slot] = static_cast<int32_t>(src);
    T* pr = params + kParams * slot;
    pr[0] = s.mean_x;
    pr[1] = s.mean_y;
    pr[2] = s.conic_a;
    pr[3] = s.conic_b;
    pr[4] = s.conic_c;
    pr[5] = s.opacity;
    T* fe = feats + channels_ext * slot;
    for (int c = 0; c < channels; ++c) fe[c] = features[src * channels + c];
    fe[channels] = s.depth;
    const size_t before = tiles.size();
    ForEachTouchedTile(s, self.shape_.tiles_x, [&](int64_t tile, uint8_t rows) {
      tiles.push_back(static_cast<int32_t>(b * num_tiles + tile));
      tile_rows.push_back(rows);
      ++cursor[b * num_tiles + tile];
    });
    self.slot_tile_count_[slot] = static_cast<int32_t>(tiles.size() - before);
  }
}

// With several threads: the thread's own pairs sorted by tile (counting sort into private
// arrays); cursor becomes the own offsets, one entry longer (the thread's pair count).
template <typename T>
void TileBinner<T>::Thread::SortOwnPairs() {
  if (nt > 1) {
    int64_t offset = 0;
    cursor.push_back(0);
    for (int64_t g = 0; g <= self.total_tiles_; ++g) {
      const int64_t here = cursor[g];
      cursor[g] = offset;
      offset += here;
    }
    std::vector<int64_t> own(cursor);
    std::vector<int32_t> lists(tiles.size());
    std::vector<uint8_t> list_rows(tiles.size());
    Scatter(lists.data(), list_rows.data());
    self.thread_cursor_[t] = std::move(own);
    self.thread_lists_[t] = std::move(lists);
    self.thread_list_rows_[t] = std::move(list_rows);
  } else {
    self.thread_cursor_[t] = std::move(cursor);
  }
}

// One thread: the tiles' offsets over all threads' pairs, and the shared lists allocated.
template <typename T>
void TileBinner<T>::Prefix(int nt) {
  timer_->Mark("bin");
  int64_t offset = 0;
  for (int64_t g = 0; g < total_tiles_; ++g) {
    tile_offsets_[g] = offset;
    if (nt == 1) {
      const int64_t here = thread_cursor_[0][g];
      thread_cursor_[0][g] = offset;
      offset += here;
    } else {
      for (int u = 0; u < nt; ++u) offset += thread_cursor_[u][g + 1] - thread_cursor_[u][g];
    }
  }
  tile_offsets_[total_tiles_] = offset;
  state_->tile_lists = torch::empty({offset}, torch::kInt32);
  tile_lists_ = state_->tile_lists.data_ptr<int32_t>();
  state_->tile_rows = torch::empty({offset}, torch::kUInt8);
  tile_rows_ = state_->tile_rows.data_ptr<uint8_t>();
  timer_->Mark("prefix");
}

template <typename T>
void TileBinner<T>::Thread::Fill() {
  const int64_t* tile_offsets = self.tile_offsets_;
  const int64_t total_tiles = self.total_tiles_;
  if (nt == 1) {
    cursor = std::move(self.thread_cursor_[0]);  // now the tiles' offsets
    Scatter(self.tile_lists_, self.tile_rows_);
    return;
  }
  // Whole tiles, a contiguous range with about an equal share of the pairs per thread.
  const int64_t pairs = tile_offsets[total_tiles];
  const int64_t g_begin =
      std::lower_bound(tile_offsets, tile_offsets + total_tiles, pairs * t / nt) - tile_offsets;
  const int64_t g_end = t + 1 == nt ? total_tiles
                                    : std::lower_bound(tile_offsets, tile_offsets + total_tiles,
                                                       pairs * (t + 1) / nt) -
                                          tile_offsets;
  for (int64_t g = g_begin; g < g_end; ++g) {
    int64_t pos = tile_offsets[g];
    for (int u = 0; u < nt; ++u) {
      const int64_t from = self.thread_cursor_[u][g], n = self.thread_cursor_[u][g + 1] - from;
      if (n == 0) continue;
      std::memcpy(self.tile_lists_ + pos, self.thread_lists_[u].data() + from, n * sizeof(int32_t));
      std::memcpy(self.tile_rows_ + pos, self.thread_list_rows_[u].data() + from, n);
      pos += n;
    }
  }
}

}  // namespace

template <typename T>
void BinSplats(const PassShape& shape, const Splat<T>* splats, const uint8_t* visible,
               const T* features, const torch::TensorOptions& scalar_options, PhaseTimer* timer,
               ForwardState* state) {
  // 2. Depth-sort the visible Gaussians of each image.
  const std::vector<std::vector<int32_t>> order = DepthOrder(shape, splats, visible);
  timer->Mark("sort");
  const int64_t batch = shape.batch;
  state->image_offsets = torch::zeros({batch + 1}, torch::kInt64);
  int64_t* image_offsets = state->image_offsets.data_ptr<int64_t>();
  for (int64_t b = 0; b < batch; ++b) image_offsets[b + 1] = image_offsets[b] + order[b].size();
  const int64_t num_visible = image_offsets[batch];
  state->compact_ids = torch::empty({num_visible}, torch::kInt32);
  state->compact_params = torch::empty({num_visible, kParams}, scalar_options);
  state->compact_features = torch::empty({num_visible, shape.channels_ext}, scalar_options);
  timer->Mark("offsets_alloc");
  // 3. and 4.
  TileBinner<T>(shape, splats, features, order, timer, state).Run();
}

std::vector<int64_t> RowJobsByWork(const int64_t* tile_offsets, const PassShape& shape) {
  const int tiles_x = shape.tiles_x;
  const int64_t count = shape.batch * shape.tiles_y;
  std::vector<int64_t> jobs(count), work(count);
  for (int64_t j = 0; j < count; ++j) {
    const int64_t first_tile = j * tiles_x;  // an image's tiles are stored row after row
    jobs[j] = j;
    // Pairs, plus a share for the fixed cost of each tile.
    work[j] = tile_offsets[first_tile + tiles_x] - tile_offsets[first_tile] + 8 * tiles_x;
  }
  std::stable_sort(jobs.begin(), jobs.end(),
                   [&](int64_t a, int64_t b) { return work[a] > work[b]; });
  return jobs;
}

template void BinSplats(const PassShape&, const Splat<float>*, const uint8_t*, const float*,
                        const torch::TensorOptions&, PhaseTimer*, ForwardState*);
template void BinSplats(const PassShape&, const Splat<double>*, const uint8_t*, const double*,
                        const torch::TensorOptions&, PhaseTimer*, ForwardState*);

}  // namespace gh::splat
