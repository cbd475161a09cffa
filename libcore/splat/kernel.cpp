// Splatting kernels: depth sort, tile binning, front-to-back compositing and its hand-written
// backward pass (the EWA projection and its backward are in projection.cpp). Layout and thresholds
// follow gsplat (../shared/notes/splatting.md). The pixel loops work on GCC vector types, one tile
// row (8 floats: one AVX register) at a time, over only the rows of a tile that a Gaussian's
// ellipse reaches. The file is compiled assuming finite math (no traps, NaNs or signed zeros),
// which lets GCC keep the scalar parts branch-free; projection.cpp (IEEE semantics) culls every
// Gaussian with a non-finite parameter, so only finite values reach this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math", "no-signed-zeros", "finite-math-only")
// The double vectors (64 bytes) are passed between inline helpers of this file only, never across
// an ABI boundary.
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
#include "splat/kernel.h"

#include <immintrin.h>
#include <omp.h>
#include <sys/resource.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>
#include <string>
#include <type_traits>
#include <vector>

#include "base/error.h"
#include "splat/fast_exp.h"
#include "splat/projection.h"

namespace gh::splat {
namespace {

constexpr int kTile = kSplatTileSize;
constexpr int kTilePixels = kTile * kTile;
constexpr int kGradParams = 6;  // gradient slots per Gaussian before the features: x, y, a, b, c, o
constexpr int kParams = 6;      // compact_params columns: the same six

constexpr int kPrefetch = 16;  // Gaussians ahead in a tile list to prefetch

int NumThreads() { return std::max(1, at::get_num_threads()); }

// Wall time of each phase of a pass, printed to stderr when GH_SPLAT_PHASES is set (for profiling
// with the benchmark; off by default, one getenv per pass).
class PhaseTimer {
 public:
  explicit PhaseTimer(const char* pass) : on_(std::getenv("GH_SPLAT_PHASES") != nullptr) {
    if (!on_) return;
    line_ = pass;
    rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    faults_ = usage.ru_minflt;
  }
  void Mark(const char* phase) {
    if (!on_) return;
    const auto now = std::chrono::steady_clock::now();
    rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    char text[96];
    std::snprintf(text, sizeof(text), " %s=%.3f pf_%s=%ld", phase,
                  1e3 * std::chrono::duration<double>(now - last_).count(), phase,
                  usage.ru_minflt - faults_);
    line_ += text;
    last_ = now;
    faults_ = usage.ru_minflt;
  }
  ~PhaseTimer() {
    if (on_) std::fprintf(stderr, "%s\n", line_.c_str());
  }

 private:
  bool on_;
  std::string line_;
  long faults_ = 0;
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

// std::min / std::max come from headers compiled before the optimize pragma above, and GCC does not
// inline across differing options: local versions keep the pixel loops call-free (and vectorised).
template <typename T>
inline T Min(T a, T b) {
  return b < a ? b : a;
}
template <typename T>
inline T Max(T a, T b) {
  return a < b ? b : a;
}

// <cmath>'s wrappers are compiled before the pragma and so not inlined here either: the builtins.
inline float Sqrt(float x) { return __builtin_sqrtf(x); }
inline double Sqrt(double x) { return __builtin_sqrt(x); }
inline float Floor(float x) { return __builtin_floorf(x); }
inline double Floor(double x) { return __builtin_floor(x); }
inline float Ceil(float x) { return __builtin_ceilf(x); }
inline double Ceil(double x) { return __builtin_ceil(x); }

// Calls visit(tile, rows) for every tile whose pixel centres the splat's extent ellipse
// d^T C d <= extent^2 (C the conic) reaches, with rows = r0 | r1 << 3 the first and last tile row
// that it reaches there. Per row of tiles, the ellipse cut to the row's band of pixel centres is
// convex, so its columns form one interval: the band's x-range, found at the clamped heights of the
// ellipse's leftmost and rightmost points; the same per column of tiles gives the rows. Slack as
// for the pixel rectangle (0.01 px, and 0.1% on the level), so no pixel with alpha >= 1/255 is
// missed.
template <typename T, typename Visit>
void ForEachTouchedTile(const Splat<T>& s, int tiles_x, Visit visit) {
  const T slack = T(0.01);
  const T a = s.conic_a, b = s.conic_b, c = s.conic_c;
  const T level = s.extent_sq * T(1.001);
  const T det = a * c - b * b;
  const T radius_x = Sqrt(level * c / det), radius_y = Sqrt(level * a / det);
  const int tx0 = s.col0 / kTile, tx1 = s.col1 / kTile, ty0 = s.row0 / kTile, ty1 = s.row1 / kTile;
  // Pixel rows reached within each column of tiles (the lowest and highest points of the ellipse
  // are at dx = -+b radius_y / a); the pixel rectangle's rows for very wide splats.
  constexpr int kMaxColumns = 32;
  int column_row0[kMaxColumns], column_row1[kMaxColumns];
  const bool tight_rows = tx1 - tx0 < kMaxColumns;
  if (tight_rows) {
    const T dx_bottom = -b * radius_y / a;
    for (int tx = tx0; tx <= tx1; ++tx) {
      const T lo = Max(T(tx * kTile) + T(0.5) - slack - s.mean_x, -radius_x);
      const T hi = Min(T(tx * kTile + kTile) - T(0.5) + slack - s.mean_x, radius_x);
      const T d_max = Min(hi, Max(lo, dx_bottom)), d_min = Min(hi, Max(lo, -dx_bottom));
      const T h_max = Sqrt(Max(T(0), c * level - det * d_max * d_max));
      const T h_min = Sqrt(Max(T(0), c * level - det * d_min * d_min));
      const T y_max = s.mean_y + (-b * d_max + h_max) / c + slack;
      const T y_min = s.mean_y + (-b * d_min - h_min) / c - slack;
      column_row0[tx - tx0] = Max(s.row0, static_cast<int>(Ceil(y_min - T(0.5))));
      column_row1[tx - tx0] = lo > hi ? -1 : Min(s.row1, static_cast<int>(Floor(y_max - T(0.5))));
    }
  }
  const T dy_right = -b * radius_x / c;  // height of the rightmost point; the leftmost is at -dy
  const bool tight_columns = ty1 > ty0 && tx1 > tx0;
  for (int ty = ty0; ty <= ty1; ++ty) {
    int col0 = s.col0, col1 = s.col1;
    if (tight_columns) {
      const T lo = Max(T(ty * kTile) + T(0.5) - slack - s.mean_y, -radius_y);
      const T hi = Min(T(ty * kTile + kTile) - T(0.5) + slack - s.mean_y, radius_y);
      if (lo > hi) continue;
      const T d_right = Min(hi, Max(lo, dy_right)), d_left = Min(hi, Max(lo, -dy_right));
      const T w_right = Sqrt(Max(T(0), a * level - det * d_right * d_right));
      const T w_left = Sqrt(Max(T(0), a * level - det * d_left * d_left));
      const T x_max = s.mean_x + (-b * d_right + w_right) / a + slack;
      const T x_min = s.mean_x + (-b * d_left - w_left) / a - slack;
      col0 = Max(col0, static_cast<int>(Ceil(x_min - T(0.5))));
      col1 = Min(col1, static_cast<int>(Floor(x_max - T(0.5))));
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

// One tile row of pixels as a GCC vector (8 floats: one AVX register), so the pixel loops are
// vectorised by construction rather than left to the auto-vectoriser. I is the matching lane mask
// and index type. Float uses the branch-free polynomial exp; double (for the gradient checks) the
// exact std::exp per lane.
static_assert(kTile == 8, "the pixel loops hold one tile row per vector");
template <typename T>
struct Simd;
template <>
struct Simd<float> {
  typedef float V __attribute__((vector_size(32)));
  typedef int32_t I __attribute__((vector_size(32)));
  using Int = int32_t;
  // In place (a 64-byte vector return would change the ABI without AVX-512: -Wpsabi).
  static void Exp(V& x) {  // ExpNonPositive (fast_exp.h) lane by lane, same operations
    const V lo = V{} - 30.0f, zero = V{};
    x = x < lo ? lo : x;
    x = x > zero ? zero : x;
    const V t = x * 1.44269504088896341f - 0.5f;
    const I n = __builtin_convertvector(t, I);
    const V fn = __builtin_convertvector(n, V);
    V r = x - fn * 0.693359375f;
    r = r - fn * -2.12194440e-4f;
    V p = V{} + 1.9875691500e-4f;
    p = p * r + 1.3981999507e-3f;
    p = p * r + 8.3334519073e-3f;
    p = p * r + 4.1665795894e-2f;
    p = p * r + 1.6666665459e-1f;
    p = p * r + 5.0000001201e-1f;
    const V e = p * r * r + r + 1.0f;
    const I bits = (n + 127) << 23;
    V scale;
    std::memcpy(&scale, &bits, sizeof(scale));
    x = e * scale;
  }
};
template <>
struct Simd<double> {
  typedef double V __attribute__((vector_size(64)));
  typedef int64_t I __attribute__((vector_size(64)));
  using Int = int64_t;
  static void Exp(V& x) {
    for (int i = 0; i < kTile; ++i) x[i] = ExpNonPositive(x[i]);
  }
};
template <typename V, typename S>
inline V Load(const S* p) {
  V v;
  std::memcpy(&v, p, sizeof(V));
  return v;
}
template <typename V, typename S>
inline void Store(S* p, const V& v) {
  std::memcpy(p, &v, sizeof(V));
}
template <typename I>
inline bool AnyLane(const I& m) {
#if defined(__AVX__)
  if constexpr (sizeof(I) == 32) {
    return _mm256_movemask_ps(reinterpret_cast<__m256>(m)) != 0;
  }
#endif
  bool any = false;
  for (int i = 0; i < kTile; ++i) any |= m[i] != 0;
  return any;
}
template <typename V>
inline auto SumLanes(const V& v) {
  auto sum = v[0];
  for (int i = 1; i < kTile; ++i) sum += v[i];
  return sum;
}

// Adds the lane sums of the 8 vectors v[0..7] to out[0..7]: for float a transposing tree of
// shuffles (21 vector operations instead of 8 horizontal sums).
template <typename T, typename V>
inline void AddLaneSums(const V* v, T* out) {
  if constexpr (std::is_same_v<T, float>) {
    using I = typename Simd<T>::I;
    auto pair = [](const V& a, const V& b, I lo, I hi) {
      return __builtin_shuffle(a, b, lo) + __builtin_shuffle(a, b, hi);
    };
    const I lo1 = {0, 8, 2, 10, 4, 12, 6, 14}, hi1 = {1, 9, 3, 11, 5, 13, 7, 15};
    const I lo2 = {0, 1, 8, 9, 4, 5, 12, 13}, hi2 = {2, 3, 10, 11, 6, 7, 14, 15};
    const I lo3 = {0, 1, 2, 3, 8, 9, 10, 11}, hi3 = {4, 5, 6, 7, 12, 13, 14, 15};
    const V ab = pair(v[0], v[1], lo1, hi1), cd = pair(v[2], v[3], lo1, hi1);
    const V ef = pair(v[4], v[5], lo1, hi1), gh = pair(v[6], v[7], lo1, hi1);
    const V abcd = pair(ab, cd, lo2, hi2), efgh = pair(ef, gh, lo2, hi2);
    Store(out, Load<V>(out) + pair(abcd, efgh, lo3, hi3));
  } else {
    for (int j = 0; j < kTile; ++j) out[j] += SumLanes(v[j]);
  }
}

// sigma of one Gaussian over one tile row, the same expression forward and backward (so both
// passes agree on every threshold). dx = mean x - pixel x for the row's 8 pixels.
template <typename T, typename V = typename Simd<T>::V>
inline void RowSigma(const V& dx, const V& sigma_x, T dy, T cb, T cc, V* sigma) {
  *sigma = sigma_x + (T(0.5) * cc * dy * dy + cb * dy * dx);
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

// The tasks of the pixel loops: one row of tiles of one image each (b * tiles_y + tile row), so
// that threads write disjoint stretches of the outputs (a tile row of 8 pixels is only part of a
// cache line) and share fewer Gaussians. Those with the most pairs first, so that the forward's
// dynamic schedule and the backward's round robin balance the threads.
std::vector<int64_t> RowJobsByWork(const int64_t* tile_offsets, int64_t batch, int tiles_x,
                                   int tiles_y) {
  const int64_t count = batch * tiles_y;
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

template <typename T>
ForwardResult ForwardImpl(const Inputs& in, const RasterSettings& settings) {
  PhaseTimer timer("fwd");
  const int64_t batch = in.means.size(0), count = in.means.size(1);
  const int channels = static_cast<int>(in.features.size(2));
  const int channels_ext = channels + 1;  // the features, then the camera depth
  const int width = settings.width, height = settings.height;
  const int tiles_x = (width + kTile - 1) / kTile, tiles_y = (height + kTile - 1) / kTile;
  const int64_t num_tiles = int64_t(tiles_x) * tiles_y;
  const int threads = NumThreads();
  const T* means = in.means.data_ptr<T>();
  const T* quats = in.quats.data_ptr<T>();
  const T* scales = in.scales.data_ptr<T>();
  const T* opacities = in.opacities.data_ptr<T>();
  const T* features = in.features.data_ptr<T>();
  const T* background = in.background.data_ptr<T>();

  std::vector<PixelCamera<T>> cameras(batch);
  for (int64_t b = 0; b < batch; ++b) {
    cameras[b] = MakePixelCamera(in.world_from_cam.data_ptr<T>() + 16 * b,
                                 in.k_norm.data_ptr<T>() + 9 * b, width, height);
  }

  timer.Mark("cameras");
  // 1. Project every Gaussian.
  const int64_t total = batch * count;
  // Left uninitialised (new[] of trivial types): zeroing them on this thread would be serial and
  // would leave every cache line in this core, for the other threads to fetch before writing.
  const std::unique_ptr<Splat<T>[]> splats(new Splat<T>[total]);
  const std::unique_ptr<uint8_t[]> visible(new uint8_t[total]);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int64_t i = 0; i < total; ++i) {
    const int64_t b = i / count;
    visible[i] = ProjectGaussian(cameras[b], means + 3 * i, quats + 4 * i, scales + 3 * i,
                                 opacities[i], settings, &splats[i]);
  }

  timer.Mark("project");
  // 2. Depth-sort the visible Gaussians of each image.
  std::vector<std::vector<int32_t>> order(batch);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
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
  timer.Mark("sort");
  ForwardState state;
  state.image_offsets = torch::zeros({batch + 1}, torch::kInt64);
  int64_t* image_offsets = state.image_offsets.data_ptr<int64_t>();
  for (int64_t b = 0; b < batch; ++b) image_offsets[b + 1] = image_offsets[b] + order[b].size();
  const int64_t num_visible = image_offsets[batch];
  const auto scalar_options = in.means.options();
  state.compact_ids = torch::empty({num_visible}, torch::kInt32);
  state.compact_params = torch::empty({num_visible, kParams}, scalar_options);
  state.compact_features = torch::empty({num_visible, channels_ext}, scalar_options);
  int32_t* compact_ids = state.compact_ids.data_ptr<int32_t>();
  T* params = state.compact_params.data_ptr<T>();
  T* feats = state.compact_features.data_ptr<T>();

  timer.Mark("offsets_alloc");
  // 3. Gather the visible ones in depth order and find their tiles, each thread for one contiguous
  // range of compact slots (all images at once, so one large image is binned in parallel too).
  // 4. Fill the tile lists: within a tile, thread t's slots follow those of threads < t, so every
  // list comes out in depth order. Threads never write into the same lists: each first sorts its
  // pairs by tile into its own arrays, then copies whole segments for one contiguous range of
  // tiles (scattering straight into the shared lists made the threads fight over cache lines, as
  // two threads' segments of a tile share lines).
  const int64_t total_tiles = batch * num_tiles;
  state.tile_offsets = torch::empty({total_tiles + 1}, torch::kInt64);
  int64_t* tile_offsets = state.tile_offsets.data_ptr<int64_t>();
  // Per thread, filled from the thread's local vectors once they are complete (the vector headers
  // of neighbouring threads share a cache line: growing them in place, push_back by push_back,
  // had the threads fight over it).
  std::vector<std::vector<int64_t>> thread_cursor(threads);  // per tile: count, or own offset
  std::vector<std::vector<int32_t>> thread_lists(threads);   // the thread's pairs by tile
  std::vector<std::vector<uint8_t>> thread_list_rows(threads);
  const std::unique_ptr<int32_t[]> slot_tile_count(new int32_t[num_visible]);
  int32_t* tile_lists = nullptr;
  uint8_t* tile_rows = nullptr;
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num(), nt = omp_get_num_threads();
    const int64_t slot_begin = num_visible * t / nt, slot_end = num_visible * (t + 1) / nt;
    std::vector<int32_t> tiles;                           // b * num_tiles + tile, in slot order
    std::vector<uint8_t> tile_rows_of_thread;             // the rows reached there
    std::vector<int64_t> cursor(size_t(total_tiles), 0);  // per tile: count, then cursor
    int64_t b =
        std::upper_bound(image_offsets, image_offsets + batch + 1, slot_begin) - image_offsets - 1;
    for (int64_t slot = slot_begin; slot < slot_end; ++slot) {
      while (slot >= image_offsets[b + 1]) ++b;
      // Depth order reads the projected Gaussians at random: fetch ahead (known addresses).
      constexpr int64_t kAhead = 16;
      if (slot + kAhead < image_offsets[b + 1]) {
        const int64_t ahead = b * count + order[b][slot + kAhead - image_offsets[b]];
        __builtin_prefetch(&splats[ahead]);
        __builtin_prefetch(reinterpret_cast<const char*>(&splats[ahead]) + sizeof(Splat<T>) - 1);
        __builtin_prefetch(features + ahead * channels);
      }
      const int64_t src = b * count + order[b][slot - image_offsets[b]];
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
      ForEachTouchedTile(s, tiles_x, [&](int64_t tile, uint8_t rows) {
        tiles.push_back(static_cast<int32_t>(b * num_tiles + tile));
        tile_rows_of_thread.push_back(rows);
        ++cursor[b * num_tiles + tile];
      });
      slot_tile_count[slot] = static_cast<int32_t>(tiles.size() - before);
    }
    // With several threads: the thread's own pairs sorted by tile (counting sort into private
    // arrays); cursor becomes the own offsets, one entry longer (the thread's pair count).
    auto scatter = [&](int32_t* lists, uint8_t* list_rows) {
      size_t next = 0;
      for (int64_t slot = slot_begin; slot < slot_end; ++slot) {
        for (int32_t j = 0; j < slot_tile_count[slot]; ++j) {
          const int64_t pos = cursor[tiles[next]]++;
          lists[pos] = static_cast<int32_t>(slot);
          list_rows[pos] = tile_rows_of_thread[next++];
        }
      }
    };
    if (nt > 1) {
      int64_t offset = 0;
      cursor.push_back(0);
      for (int64_t g = 0; g <= total_tiles; ++g) {
        const int64_t here = cursor[g];
        cursor[g] = offset;
        offset += here;
      }
      std::vector<int64_t> own(cursor);
      std::vector<int32_t> lists(tiles.size());
      std::vector<uint8_t> list_rows(tiles.size());
      scatter(lists.data(), list_rows.data());
      thread_cursor[t] = std::move(own);
      thread_lists[t] = std::move(lists);
      thread_list_rows[t] = std::move(list_rows);
    } else {
      thread_cursor[t] = std::move(cursor);
    }
#pragma omp barrier
#pragma omp single
    {
      timer.Mark("bin");
      int64_t offset = 0;
      for (int64_t g = 0; g < total_tiles; ++g) {
        tile_offsets[g] = offset;
        if (nt == 1) {
          const int64_t here = thread_cursor[0][g];
          thread_cursor[0][g] = offset;
          offset += here;
        } else {
          for (int u = 0; u < nt; ++u) offset += thread_cursor[u][g + 1] - thread_cursor[u][g];
        }
      }
      tile_offsets[total_tiles] = offset;
      state.tile_lists = torch::empty({offset}, torch::kInt32);
      tile_lists = state.tile_lists.data_ptr<int32_t>();
      state.tile_rows = torch::empty({offset}, torch::kUInt8);
      tile_rows = state.tile_rows.data_ptr<uint8_t>();
      timer.Mark("prefix");
    }
    if (nt == 1) {
      cursor = std::move(thread_cursor[0]);  // now the tiles' offsets
      scatter(tile_lists, tile_rows);
    } else {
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
          const int64_t from = thread_cursor[u][g], n = thread_cursor[u][g + 1] - from;
          if (n == 0) continue;
          std::memcpy(tile_lists + pos, thread_lists[u].data() + from, n * sizeof(int32_t));
          std::memcpy(tile_rows + pos, thread_list_rows[u].data() + from, n);
          pos += n;
        }
      }
    }
  }

  timer.Mark("fill");
  // 5. Composite front to back, one row of tiles of one image per task (RowJobsByWork).
  ForwardResult result;
  result.features = torch::empty({batch, height, width, channels}, scalar_options);
  result.alpha = torch::empty({batch, height, width}, scalar_options);
  result.depth_sum = torch::empty({batch, height, width}, scalar_options);
  state.final_transmittance = torch::empty({batch, height, width}, scalar_options);
  state.last_contributor = torch::empty({batch, height, width}, torch::kInt32);
  T* out_features = result.features.data_ptr<T>();
  T* out_alpha = result.alpha.data_ptr<T>();
  T* out_depth = result.depth_sum.data_ptr<T>();
  T* out_transmittance = state.final_transmittance.data_ptr<T>();
  int32_t* out_last = state.last_contributor.data_ptr<int32_t>();

  const std::vector<int64_t> row_jobs = RowJobsByWork(tile_offsets, batch, tiles_x, tiles_y);
  const int64_t num_row_jobs = static_cast<int64_t>(row_jobs.size());

  timer.Mark("out_alloc");
  using V = typename Simd<T>::V;
  using I = typename Simd<T>::I;
  using Int = typename Simd<T>::Int;
#pragma omp parallel num_threads(threads)
  {
    // Per-pixel state of one tile, row-major, one vector per tile row; only the rows that a
    // Gaussian's extent reaches are visited.
    std::vector<T> acc_buffer(size_t(channels_ext) * kTilePixels);
    T* acc = acc_buffer.data();  // [channels_ext][64] accumulated weight * feature
    alignas(64) T trans[kTilePixels], active[kTilePixels], weight[kTilePixels];
    alignas(64) Int last[kTilePixels];
    V px;
    for (int i = 0; i < kTile; ++i) px[i] = T(i) + T(0.5);
    const V zero = V{}, one = zero + T(1), max_alpha = zero + T(kSplatMaxAlpha);
    const V min_alpha = zero + T(kSplatMinAlpha), min_trans = zero + T(kSplatMinTransmittance);

#pragma omp for schedule(dynamic)
    for (int64_t rank = 0; rank < num_row_jobs; ++rank) {
      const int64_t b = row_jobs[rank] / tiles_y;
      for (int tile = static_cast<int>(row_jobs[rank] % tiles_y) * tiles_x,
               tile_end = tile + tiles_x;
           tile < tile_end; ++tile) {
        const int64_t job = b * num_tiles + tile;
        const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
        for (int p = 0; p < kTilePixels; ++p) {
          const int x = x0 + p % kTile, y = y0 + p / kTile;
          trans[p] = 1;
          active[p] = (x < width && y < height) ? T(1) : T(0);
          last[p] = -1;
        }
        std::fill(acc, acc + size_t(channels_ext) * kTilePixels, T(0));
        const int64_t begin = tile_offsets[job], end = tile_offsets[job + 1];
        const int32_t* list = tile_lists + begin;
        const uint8_t* rows = tile_rows + begin;
        const int32_t length = static_cast<int32_t>(end - begin);
        for (int32_t k = 0; k < length; ++k) {
          // The lists skip through the depth-sorted arrays: fetch a few Gaussians ahead.
          if (k + kPrefetch < length) {
            __builtin_prefetch(params + kParams * int64_t(list[k + kPrefetch]));
            __builtin_prefetch(feats + channels_ext * int64_t(list[k + kPrefetch]));
          }
          const T* pr = params + kParams * int64_t(list[k]);
          const T mx = pr[0] - T(x0), my = pr[1], ca = pr[2], cb = pr[3], cc = pr[4], op = pr[5];
          const int r0 = rows[k] & 7, r1 = rows[k] >> 3;
          const I k_lanes = I{} + k;
          I any = I{};
          const V dx = mx - px;
          const V sigma_x = T(0.5) * ca * dx * dx;
          for (int r = r0; r <= r1; ++r) {
            const int o = r * kTile;
            const T dy = my - (T(y0 + r) + T(0.5));
            V sigma;
            RowSigma(dx, sigma_x, dy, cb, cc, &sigma);
            V alpha = -sigma;
            Simd<T>::Exp(alpha);
            alpha *= op;
            alpha = alpha > max_alpha ? max_alpha : alpha;
            V act = Load<V>(active + o), tr = Load<V>(trans + o);
            const I valid = (act != zero) & (sigma >= zero) & (alpha >= min_alpha);
            const V next = tr * (one - alpha);
            const I stop = valid & (next <= min_trans);
            const I contributes = valid & ~stop;
            act = stop ? zero : act;
            Store(weight + o, contributes ? alpha * tr : zero);
            Store(trans + o, contributes ? next : tr);
            Store(active + o, act);
            Store(last + o, contributes ? k_lanes : Load<I>(last + o));
            any |= contributes;
          }
          if (AnyLane(any)) {
            const T* fe = feats + channels_ext * int64_t(list[k]);
            for (int c = 0; c < channels_ext; ++c) {
              const T f = fe[c];
              T* ac = acc + size_t(c) * kTilePixels;
              for (int r = r0; r <= r1; ++r) {
                const int o = r * kTile;
                Store(ac + o, Load<V>(ac + o) + Load<V>(weight + o) * f);
              }
            }
          }
          if ((k & 15) == 15) {
            V still = zero;
            for (int o = 0; o < kTilePixels; o += kTile) still += Load<V>(active + o);
            if (SumLanes(still) == T(0)) break;
          }
        }
        const T* bg = background + b * channels;
        for (int p = 0; p < kTilePixels; ++p) {
          const int x = x0 + p % kTile, y = y0 + p / kTile;
          if (x >= width || y >= height) continue;
          const int64_t pixel = (b * height + y) * width + x;
          for (int c = 0; c < channels; ++c) {
            out_features[pixel * channels + c] =
                acc[size_t(c) * kTilePixels + p] + trans[p] * bg[c];
          }
          out_depth[pixel] = acc[size_t(channels) * kTilePixels + p];
          out_alpha[pixel] = T(1) - trans[p];
          out_transmittance[pixel] = trans[p];
          out_last[pixel] = static_cast<int32_t>(last[p]);
        }
      }
    }
  }
  timer.Mark("composite");
  result.state = std::move(state);
  return result;
}

template <typename T>
Gradients BackwardImpl(const Inputs& in, const RasterSettings& settings, const ForwardState& state,
                       const torch::Tensor& grad_features_in, const torch::Tensor& grad_alpha_in,
                       const torch::Tensor& grad_depth_in) {
  PhaseTimer timer("bwd");
  const int64_t batch = in.means.size(0), count = in.means.size(1);
  const int channels = static_cast<int>(in.features.size(2));
  const int channels_ext = channels + 1;
  const int width = settings.width, height = settings.height;
  const int tiles_x = (width + kTile - 1) / kTile, tiles_y = (height + kTile - 1) / kTile;
  const int64_t num_tiles = int64_t(tiles_x) * tiles_y;
  const int threads = NumThreads();
  const auto scalar_options = in.means.options();
  const auto pixel_shape = std::vector<int64_t>{batch, height, width};

  const torch::Tensor grad_features =
      grad_features_in.defined() ? grad_features_in.contiguous()
                                 : torch::zeros({batch, height, width, channels}, scalar_options);
  const torch::Tensor grad_alpha = grad_alpha_in.defined()
                                       ? grad_alpha_in.contiguous()
                                       : torch::zeros(pixel_shape, scalar_options);
  const torch::Tensor grad_depth = grad_depth_in.defined()
                                       ? grad_depth_in.contiguous()
                                       : torch::zeros(pixel_shape, scalar_options);
  const T* g_features = grad_features.data_ptr<T>();
  const T* g_alpha = grad_alpha.data_ptr<T>();
  const T* g_depth = grad_depth.data_ptr<T>();

  const int64_t num_visible = state.compact_ids.size(0);
  const int32_t* compact_ids = state.compact_ids.data_ptr<int32_t>();
  const T* params = state.compact_params.data_ptr<T>();
  const T* feats = state.compact_features.data_ptr<T>();
  const int64_t* tile_offsets = state.tile_offsets.data_ptr<int64_t>();
  const int32_t* tile_lists = state.tile_lists.data_ptr<int32_t>();
  const uint8_t* tile_rows = state.tile_rows.data_ptr<uint8_t>();
  const T* final_trans = state.final_transmittance.data_ptr<T>();
  const int32_t* last_contributor = state.last_contributor.data_ptr<int32_t>();
  const T* background = in.background.data_ptr<T>();

  // Per-thread gradient buffers over the compact Gaussians (no atomics), reduced afterwards; the
  // background gradient sum_pixels T_final dL/dC per thread too.
  const int64_t stride = kGradParams + channels_ext;
  std::vector<std::vector<T>> thread_grads(threads);
  std::vector<std::vector<T>> thread_bg(threads);

  const std::vector<int64_t> row_jobs = RowJobsByWork(tile_offsets, batch, tiles_x, tiles_y);
  const int64_t num_row_jobs = static_cast<int64_t>(row_jobs.size());
  using V = typename Simd<T>::V;
  using I = typename Simd<T>::I;
  using Int = typename Simd<T>::Int;
#pragma omp parallel num_threads(threads)
  {
    std::vector<T>& grads = thread_grads[omp_get_thread_num()];
    grads.assign(size_t(num_visible * stride), T(0));
    std::vector<T>& g_bg = thread_bg[omp_get_thread_num()];
    g_bg.assign(size_t(batch * channels), T(0));
    std::vector<T> g_buffer(size_t(channels_ext) * kTilePixels);
    T* g_pix = g_buffer.data();          // [channels_ext][64] dL/d(feature), the depth channel last
    alignas(64) T trans[kTilePixels];    // transmittance after the current Gaussian
    alignas(64) T final_t[kTilePixels];  // transmittance after the last one
    alignas(64) T g_a[kTilePixels];      // dL/d(alpha output)
    alignas(64) T behind[kTilePixels];   // sum_c dL/dC_c * (colour behind, background included)
    alignas(64) T weight[kTilePixels];
    alignas(64) Int last[kTilePixels];
    int32_t row_last[kTile];  // the latest last contributor of each tile row
    V px;
    for (int i = 0; i < kTile; ++i) px[i] = T(i) + T(0.5);
    const V zero = V{}, one = zero + T(1), max_alpha = zero + T(kSplatMaxAlpha);
    const V min_alpha = zero + T(kSplatMinAlpha);

    // Static round robin over the jobs (largest first): which thread adds which job's gradients
    // into its buffer no longer depends on timing, so a run on N threads is reproducible (with a
    // dynamic schedule the per-thread sums, and so the training runs, differed in the last bits).
#pragma omp for schedule(static, 1)
    for (int64_t rank = 0; rank < num_row_jobs; ++rank) {
      const int64_t b = row_jobs[rank] / tiles_y;
      for (int tile = static_cast<int>(row_jobs[rank] % tiles_y) * tiles_x,
               tile_end = tile + tiles_x;
           tile < tile_end; ++tile) {
        const int64_t job = b * num_tiles + tile;
        const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
        const T* bg = background + b * channels;
        T* g_bg_image = g_bg.data() + b * channels;
        int32_t max_last = -1;
        for (int r = 0; r < kTile; ++r) row_last[r] = -1;
        for (int p = 0; p < kTilePixels; ++p) {
          const int x = x0 + p % kTile, y = y0 + p / kTile;
          int32_t pixel_last = -1;
          if (x < width && y < height) {
            const int64_t pixel = (b * height + y) * width + x;
            const T t_final = final_trans[pixel];
            T bg_dot = 0;
            for (int c = 0; c < channels; ++c) {
              const T g = g_features[pixel * channels + c];
              g_pix[size_t(c) * kTilePixels + p] = g;
              bg_dot += g * bg[c];
              g_bg_image[c] += t_final * g;
            }
            g_pix[size_t(channels) * kTilePixels + p] = g_depth[pixel];
            final_t[p] = trans[p] = t_final;
            g_a[p] = g_alpha[pixel];
            behind[p] = t_final * bg_dot;
            pixel_last = last_contributor[pixel];
          } else {
            for (int c = 0; c < channels_ext; ++c) g_pix[size_t(c) * kTilePixels + p] = 0;
            final_t[p] = trans[p] = 1;
            g_a[p] = behind[p] = 0;
          }
          last[p] = pixel_last;
          max_last = Max(max_last, pixel_last);
          row_last[p / kTile] = Max(row_last[p / kTile], pixel_last);
        }
        const int32_t* list = tile_lists + tile_offsets[job];
        const uint8_t* rows = tile_rows + tile_offsets[job];
        for (int32_t k = max_last; k >= 0; --k) {
          if (k >= kPrefetch) {
            __builtin_prefetch(params + kParams * int64_t(list[k - kPrefetch]));
            __builtin_prefetch(feats + channels_ext * int64_t(list[k - kPrefetch]));
            __builtin_prefetch(grads.data() + stride * int64_t(list[k - kPrefetch]), 1);
          }
          const int64_t id = list[k];
          const T* pr = params + kParams * id;
          // Rows the extent reaches, less those whose pixels all stopped before this Gaussian.
          int r0 = rows[k] & 7, r1 = rows[k] >> 3;
          while (r0 <= r1 && row_last[r0] < k) ++r0;
          while (r1 >= r0 && row_last[r1] < k) --r1;
          if (r0 > r1) continue;
          const T mx = pr[0] - T(x0), my = pr[1], ca = pr[2], cb = pr[3], cc = pr[4], op = pr[5];
          const T* fe = feats + channels_ext * id;
          const I k_lanes = I{} + k;
          const V dx = mx - px;
          const V sigma_x = T(0.5) * ca * dx * dx;
          // Lane sums of the gradients of x, y, a, b, c, opacity and of the first two feature
          // channels (there are always two: a feature and the depth), the layout of gr[0..7].
          V sums[8] = {zero, zero, zero, zero, zero, zero, zero, zero};
          I any = I{};
          for (int r = r0; r <= r1; ++r) {
            const int o = r * kTile;
            const T dy = my - (T(y0 + r) + T(0.5));
            const V g0 = Load<V>(g_pix + o), g1 = Load<V>(g_pix + kTilePixels + o);
            V f_dot_g = fe[0] * g0 + fe[1] * g1;  // sum_c feature_c * dL/dC_c
            for (int c = 2; c < channels_ext; ++c) {
              f_dot_g += fe[c] * Load<V>(g_pix + size_t(c) * kTilePixels + o);
            }
            V sigma;
            RowSigma(dx, sigma_x, dy, cb, cc, &sigma);
            V e = -sigma;
            Simd<T>::Exp(e);
            const V raw = op * e;
            const V alpha = raw > max_alpha ? max_alpha : raw;
            const I valid = (k_lanes <= Load<I>(last + o)) & (sigma >= zero) & (alpha >= min_alpha);
            const V inv = one / (one - alpha);
            const V tr = Load<V>(trans + o), bh = Load<V>(behind + o);
            const V before = tr * inv;  // transmittance in front of this Gaussian
            const V g_alpha_p =
                before * f_dot_g - bh * inv + Load<V>(g_a + o) * Load<V>(final_t + o) * inv;
            const I unclamped = valid & (raw <= max_alpha);
            const V g_sigma = unclamped ? -g_alpha_p * alpha : zero;
            sums[0] += g_sigma * (ca * dx + cb * dy);
            sums[1] += g_sigma * (cb * dx + cc * dy);
            sums[2] += T(0.5) * g_sigma * dx * dx;
            sums[3] += g_sigma * dx * dy;
            sums[4] += T(0.5) * g_sigma * dy * dy;
            sums[5] += unclamped ? g_alpha_p * e : zero;
            const V w = valid ? alpha * before : zero;
            sums[6] += w * g0;
            sums[7] += w * g1;
            Store(weight + o, w);
            Store(behind + o, bh + w * f_dot_g);
            Store(trans + o, valid ? before : tr);
            any |= valid;
          }
          if (!AnyLane(any)) continue;
          T* gr = grads.data() + stride * id;
          static_assert(kGradParams == 6, "gr[0..7]: six screen-space gradients, two channels");
          AddLaneSums(sums, gr);
          for (int c = 2; c < channels_ext; ++c) {
            const T* gc = g_pix + size_t(c) * kTilePixels;
            V sum = zero;
            for (int r = r0; r <= r1; ++r) {
              sum += Load<V>(weight + r * kTile) * Load<V>(gc + r * kTile);
            }
            gr[kGradParams + c] += SumLanes(sum);
          }
        }
      }
    }
  }

  timer.Mark("raster");
  Gradients out;
  out.means = torch::zeros_like(in.means);  // culled Gaussians get zero gradients
  out.quats = torch::zeros_like(in.quats);
  out.scales = torch::zeros_like(in.scales);
  out.opacities = torch::zeros_like(in.opacities);
  out.features = torch::zeros_like(in.features);
  out.background = torch::empty_like(in.background);
  T* g_means = out.means.data_ptr<T>();
  T* g_quats = out.quats.data_ptr<T>();
  T* g_scales = out.scales.data_ptr<T>();
  T* g_opacities = out.opacities.data_ptr<T>();
  T* g_feats = out.features.data_ptr<T>();
  T* g_background = out.background.data_ptr<T>();
  const T* means = in.means.data_ptr<T>();
  const T* quats = in.quats.data_ptr<T>();
  const T* scales = in.scales.data_ptr<T>();
  std::vector<PixelCamera<T>> cameras(batch);
  for (int64_t b = 0; b < batch; ++b) {
    cameras[b] = MakePixelCamera(in.world_from_cam.data_ptr<T>() + 16 * b,
                                 in.k_norm.data_ptr<T>() + 9 * b, width, height);
  }
  for (int64_t j = 0; j < batch * channels; ++j) {
    T sum = 0;
    for (int t = 0; t < threads; ++t) sum += thread_bg[t][j];
    g_background[j] = sum;
  }

  // Reduce the thread buffers and carry the screen-space gradients back through the projection,
  // walking the Gaussians in input order (the slots are in depth order): only the thread buffers
  // are then read out of order. Buffers of threads that did not run stay empty.
  timer.Mark("reduce_bg_alloc");
  std::vector<const T*> buffers;
  for (const std::vector<T>& g : thread_grads) {
    if (!g.empty()) buffers.push_back(g.data());
  }
  const int64_t total = batch * count;
  const int64_t* image_offsets = state.image_offsets.data_ptr<int64_t>();
  // Compact slot of each Gaussian, -1: culled. Each thread fills the part for its own range of
  // Gaussians, scanning the slots of the images there (scattering all slots from all threads
  // made them write into the same cache lines).
  const std::unique_ptr<int32_t[]> slot_of(new int32_t[total]);
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num(), nt = omp_get_num_threads();
    const int64_t src_begin = total * t / nt, src_end = total * (t + 1) / nt;
    std::fill(slot_of.get() + src_begin, slot_of.get() + src_end, -1);
    if (src_begin < src_end) {
      const int64_t slot_end = image_offsets[(src_end - 1) / count + 1];
      for (int64_t slot = image_offsets[src_begin / count]; slot < slot_end; ++slot) {
        const int64_t src = compact_ids[slot];
        if (src >= src_begin && src < src_end) slot_of[src] = static_cast<int32_t>(slot);
      }
    }
    std::vector<T> gs(stride);
    for (int64_t src = src_begin; src < src_end; ++src) {
      // The slots are in depth order, so the buffers are read at random (and half of each was
      // written on another core): fetch ahead.
      constexpr int64_t kAhead = 8;
      if (src + kAhead < src_end && slot_of[src + kAhead] >= 0) {
        for (const T* g : buffers) {
          const T* row = g + slot_of[src + kAhead] * stride;
          __builtin_prefetch(row);
          __builtin_prefetch(row + stride - 1);
        }
      }
      const int64_t slot = slot_of[src];
      if (slot < 0) continue;
      for (int64_t j = 0; j < stride; ++j) {
        T sum = 0;
        for (const T* g : buffers) sum += g[slot * stride + j];
        gs[j] = sum;
      }
      const int64_t b = src / count;
      g_opacities[src] = gs[5];
      for (int c = 0; c < channels; ++c) g_feats[src * channels + c] = gs[kGradParams + c];
      ProjectGaussianBackward(cameras[b], means + 3 * src, quats + 4 * src, scales + 3 * src,
                              settings, gs[0], gs[1], gs[2], gs[3], gs[4],
                              gs[kGradParams + channels], g_means + 3 * src, g_quats + 4 * src,
                              g_scales + 3 * src);
    }
  }
  timer.Mark("reduce_project");
  return out;
}

}  // namespace

ForwardResult Forward(const Inputs& in, const RasterSettings& settings) {
  if (in.means.scalar_type() == torch::kFloat32) return ForwardImpl<float>(in, settings);
  if (in.means.scalar_type() == torch::kFloat64) return ForwardImpl<double>(in, settings);
  throw Error("splat::Forward: tensors must be float32 or float64");
}

Gradients Backward(const Inputs& in, const RasterSettings& settings, const ForwardState& state,
                   const torch::Tensor& grad_features, const torch::Tensor& grad_alpha,
                   const torch::Tensor& grad_depth_sum) {
  if (in.means.scalar_type() == torch::kFloat32) {
    return BackwardImpl<float>(in, settings, state, grad_features, grad_alpha, grad_depth_sum);
  }
  if (in.means.scalar_type() == torch::kFloat64) {
    return BackwardImpl<double>(in, settings, state, grad_features, grad_alpha, grad_depth_sum);
  }
  throw Error("splat::Backward: tensors must be float32 or float64");
}

}  // namespace gh::splat
