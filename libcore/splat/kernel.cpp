// Splatting kernels: EWA projection, depth sort, tile binning, front-to-back compositing and their
// hand-written backward passes. Layout and thresholds follow gsplat (../shared/notes/splatting.md).
// GCC if-converts the float selects of the pixel loops (and so vectorises them) only when it may
// assume no traps, no NaNs and no signed zeros; otherwise the scalar fallback runs, ~10x slower.
// The projection (projection.cpp, IEEE semantics) culls every Gaussian with a non-finite parameter,
// so only finite values reach this file.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math", "no-signed-zeros", "finite-math-only")
#endif
#include "splat/kernel.h"

#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstring>
#include <limits>
#include <numeric>
#include <vector>

#include "base/error.h"
#include "splat/fast_exp.h"
#include "splat/projection.h"

namespace gh::splat {
namespace {

constexpr int kTile = kSplatTileSize;
constexpr int kTilePixels = kTile * kTile;
constexpr int kGradParams = 6;  // gradient slots per Gaussian before the features: x, y, a, b, c, o
constexpr int kParams = 8;      // compact_params columns: those six, then the first and last row

int NumThreads() { return std::max(1, at::get_num_threads()); }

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

// Whether the splat's extent ellipse d^T C d <= extent^2 (C the conic) reaches the rectangle of the
// tile's pixel centres. The quadratic is convex: its minimum over the rectangle is at the mean when
// the mean is inside, else on one of the four edges, where it is a 1D quadratic. Slack as for the
// pixel rectangle (0.01 px, and 0.1% on the level), so no pixel with alpha >= 1/255 is missed.
template <typename T>
bool TileTouched(const Splat<T>& s, int tile_x, int tile_y) {
  const T slack = T(0.01);
  const T x_lo = T(tile_x * kTile) + T(0.5) - slack - s.mean_x;
  const T x_hi = T(tile_x * kTile + kTile) - T(0.5) + slack - s.mean_x;
  const T y_lo = T(tile_y * kTile) + T(0.5) - slack - s.mean_y;
  const T y_hi = T(tile_y * kTile + kTile) - T(0.5) + slack - s.mean_y;
  if (x_lo <= 0 && x_hi >= 0 && y_lo <= 0 && y_hi >= 0) return true;
  const T a = s.conic_a, b = s.conic_b, c = s.conic_c;
  const T level = s.extent_sq * T(1.001);
  auto q = [&](T dx, T dy) { return a * dx * dx + T(2) * b * dx * dy + c * dy * dy; };
  for (const T dx : {x_lo, x_hi}) {
    if (q(dx, Min(y_hi, Max(y_lo, -b * dx / c))) <= level) return true;
  }
  for (const T dy : {y_lo, y_hi}) {
    if (q(Min(x_hi, Max(x_lo, -b * dy / a)), dy) <= level) return true;
  }
  return false;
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

template <typename T>
ForwardResult ForwardImpl(const Inputs& in, const RasterSettings& settings) {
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

  // 1. Project every Gaussian.
  const int64_t total = batch * count;
  std::vector<Splat<T>> splats(total);
  std::vector<uint8_t> visible(total);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int64_t i = 0; i < total; ++i) {
    const int64_t b = i / count;
    visible[i] = ProjectGaussian(cameras[b], means + 3 * i, quats + 4 * i, scales + 3 * i,
                                 opacities[i], settings, &splats[i]);
  }

  // 2. Depth-sort the visible Gaussians of each image.
  std::vector<std::vector<int32_t>> order(batch);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int64_t b = 0; b < batch; ++b) {
    std::vector<int32_t>& ids = order[b];
    std::vector<T> keys;
    for (int64_t n = 0; n < count; ++n) {
      if (!visible[b * count + n]) continue;
      ids.push_back(static_cast<int32_t>(n));
      keys.push_back(splats[b * count + n].depth);
    }
    SortByDepth(keys, ids);
  }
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

  // 3. Gather the visible ones in depth order, and count their tiles.
  state.tile_offsets = torch::zeros({batch * num_tiles + 1}, torch::kInt64);
  int64_t* tile_offsets = state.tile_offsets.data_ptr<int64_t>();
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int64_t b = 0; b < batch; ++b) {
    int64_t* counts = tile_offsets + 1 + b * num_tiles;
    for (size_t k = 0; k < order[b].size(); ++k) {
      const int64_t slot = image_offsets[b] + k;
      const int64_t src = b * count + order[b][k];
      const Splat<T>& s = splats[src];
      compact_ids[slot] = static_cast<int32_t>(src);
      T* pr = params + kParams * slot;
      pr[0] = s.mean_x;
      pr[1] = s.mean_y;
      pr[2] = s.conic_a;
      pr[3] = s.conic_b;
      pr[4] = s.conic_c;
      pr[5] = s.opacity;
      pr[6] = T(s.row0);
      pr[7] = T(s.row1);
      T* fe = feats + channels_ext * slot;
      for (int c = 0; c < channels; ++c) fe[c] = features[src * channels + c];
      fe[channels] = s.depth;
      for (int ty = s.row0 / kTile; ty <= s.row1 / kTile; ++ty) {
        for (int tx = s.col0 / kTile; tx <= s.col1 / kTile; ++tx) {
          if (TileTouched(s, tx, ty)) ++counts[int64_t(ty) * tiles_x + tx];
        }
      }
    }
  }
  for (int64_t t = 0; t < batch * num_tiles; ++t) tile_offsets[t + 1] += tile_offsets[t];
  const int64_t num_pairs = tile_offsets[batch * num_tiles];
  state.tile_lists = torch::empty({num_pairs}, torch::kInt32);
  int32_t* tile_lists = state.tile_lists.data_ptr<int32_t>();

  // 4. Fill the tile lists in depth order, so every list comes out sorted.
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int64_t b = 0; b < batch; ++b) {
    std::vector<int64_t> cursor(tile_offsets + b * num_tiles, tile_offsets + (b + 1) * num_tiles);
    for (size_t k = 0; k < order[b].size(); ++k) {
      const int64_t slot = image_offsets[b] + k;
      const Splat<T>& s = splats[b * count + order[b][k]];
      for (int ty = s.row0 / kTile; ty <= s.row1 / kTile; ++ty) {
        for (int tx = s.col0 / kTile; tx <= s.col1 / kTile; ++tx) {
          if (TileTouched(s, tx, ty)) {
            tile_lists[cursor[int64_t(ty) * tiles_x + tx]++] = static_cast<int32_t>(slot);
          }
        }
      }
    }
  }

  // 5. Composite front to back, one (image, tile) per task.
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

#pragma omp parallel num_threads(threads)
  {
    // Per-pixel state in fixed-size local arrays: the compiler then knows they do not alias and
    // runs the vectorised loops (with pointers into one buffer it took the scalar fallback). The
    // pixel loops go one tile row at a time (8 floats, one AVX register) over the rows that the
    // Gaussian's extent reaches.
    std::vector<T> acc_buffer(size_t(channels_ext) * kTilePixels);
    T* acc = acc_buffer.data();
    alignas(64) T trans[kTilePixels], active[kTilePixels], weight[kTilePixels];
    alignas(64) T px[kTile];
    alignas(64) int32_t last[kTilePixels];

#pragma omp for schedule(dynamic)
    for (int64_t job = 0; job < batch * num_tiles; ++job) {
      const int64_t b = job / num_tiles;
      const int tile = static_cast<int>(job % num_tiles);
      const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
      for (int i = 0; i < kTile; ++i) px[i] = T(x0 + i) + T(0.5);
      for (int p = 0; p < kTilePixels; ++p) {
        const int x = x0 + p % kTile, y = y0 + p / kTile;
        trans[p] = 1;
        active[p] = (x < width && y < height) ? T(1) : T(0);
        last[p] = -1;
      }
      std::fill(acc, acc + size_t(channels_ext) * kTilePixels, T(0));
      const int64_t begin = tile_offsets[job], end = tile_offsets[job + 1];
      const int32_t* list = tile_lists + begin;
      const int32_t length = static_cast<int32_t>(end - begin);
      for (int32_t k = 0; k < length; ++k) {
        const T* pr = params + kParams * int64_t(list[k]);
        const T mx = pr[0], my = pr[1], ca = pr[2], cb = pr[3], cc = pr[4], op = pr[5];
        const int r0 = Max(static_cast<int>(pr[6]) - y0, 0);
        const int r1 = Min(static_cast<int>(pr[7]) - y0, kTile - 1);
        int any = 0;
        for (int r = r0; r <= r1; ++r) {
          const T dy = my - (T(y0 + r) + T(0.5));
          T* __restrict tr = trans + r * kTile;
          T* __restrict ac = active + r * kTile;
          T* __restrict we = weight + r * kTile;
          int32_t* __restrict la = last + r * kTile;
#pragma omp simd reduction(| : any)
          for (int i = 0; i < kTile; ++i) {
            const T dx = mx - px[i];
            const T sigma = T(0.5) * (ca * dx * dx + cc * dy * dy) + cb * dx * dy;
            const T alpha = Min(T(kSplatMaxAlpha), op * ExpNonPositive(-sigma));
            const bool valid = (ac[i] != T(0)) & (sigma >= T(0)) & (alpha >= T(kSplatMinAlpha));
            const T next = tr[i] * (T(1) - alpha);
            const bool stop = valid & (next <= T(kSplatMinTransmittance));
            const bool contributes = valid & !stop;
            ac[i] = stop ? T(0) : ac[i];
            we[i] = contributes ? alpha * tr[i] : T(0);
            tr[i] = contributes ? next : tr[i];
            la[i] = contributes ? k : la[i];
            any |= static_cast<int>(contributes);
          }
        }
        if (any) {
          const T* fe = feats + channels_ext * int64_t(list[k]);
          const int p0 = r0 * kTile, p1 = (r1 + 1) * kTile;
          for (int c = 0; c < channels_ext; ++c) {
            const T f = fe[c];
            T* __restrict ac = acc + size_t(c) * kTilePixels;
#pragma omp simd
            for (int p = p0; p < p1; ++p) ac[p] += weight[p] * f;
          }
        }
        if ((k & 15) == 15) {
          T still = 0;
#pragma omp simd reduction(+ : still)
          for (int p = 0; p < kTilePixels; ++p) still += active[p];
          if (still == T(0)) break;
        }
      }
      const T* bg = background + b * channels;
      for (int p = 0; p < kTilePixels; ++p) {
        const int x = x0 + p % kTile, y = y0 + p / kTile;
        if (x >= width || y >= height) continue;
        const int64_t pixel = (b * height + y) * width + x;
        for (int c = 0; c < channels; ++c) {
          out_features[pixel * channels + c] = acc[size_t(c) * kTilePixels + p] + trans[p] * bg[c];
        }
        out_depth[pixel] = acc[size_t(channels) * kTilePixels + p];
        out_alpha[pixel] = T(1) - trans[p];
        out_transmittance[pixel] = trans[p];
        out_last[pixel] = last[p];
      }
    }
  }
  result.state = std::move(state);
  return result;
}

template <typename T>
Gradients BackwardImpl(const Inputs& in, const RasterSettings& settings, const ForwardState& state,
                       const torch::Tensor& grad_features_in, const torch::Tensor& grad_alpha_in,
                       const torch::Tensor& grad_depth_in) {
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
  const int64_t* image_offsets = state.image_offsets.data_ptr<int64_t>();
  const T* params = state.compact_params.data_ptr<T>();
  const T* feats = state.compact_features.data_ptr<T>();
  const int64_t* tile_offsets = state.tile_offsets.data_ptr<int64_t>();
  const int32_t* tile_lists = state.tile_lists.data_ptr<int32_t>();
  const T* final_trans = state.final_transmittance.data_ptr<T>();
  const int32_t* last_contributor = state.last_contributor.data_ptr<int32_t>();
  const T* background = in.background.data_ptr<T>();

  // Per-thread gradient buffers over the compact Gaussians (no atomics), reduced afterwards; the
  // background gradient sum_pixels T_final dL/dC per thread too.
  const int64_t stride = kGradParams + channels_ext;
  std::vector<std::vector<T>> thread_grads(threads);
  std::vector<std::vector<T>> thread_bg(threads);

#pragma omp parallel num_threads(threads)
  {
    std::vector<T>& grads = thread_grads[omp_get_thread_num()];
    grads.assign(size_t(num_visible * stride), T(0));
    std::vector<T>& g_bg = thread_bg[omp_get_thread_num()];
    g_bg.assign(size_t(batch * channels), T(0));
    std::vector<T> g_buffer(size_t(channels_ext) * kTilePixels);
    T* g_pix = g_buffer.data();  // [channels_ext][64] dL/d(feature), the depth channel last
    alignas(64) T px[kTile];
    alignas(64) T trans[kTilePixels];    // transmittance after the current Gaussian
    alignas(64) T final_t[kTilePixels];  // transmittance after the last one
    alignas(64) T g_a[kTilePixels];      // dL/d(alpha output)
    alignas(64) T behind[kTilePixels];   // sum_c dL/dC_c * (colour behind, background included)
    alignas(64) T weight[kTilePixels], f_dot_g[kTilePixels];
    alignas(64) int32_t last[kTilePixels];
    int32_t row_last[kTile];  // the latest last contributor of each tile row

#pragma omp for schedule(dynamic)
    for (int64_t job = 0; job < batch * num_tiles; ++job) {
      const int64_t b = job / num_tiles;
      const int tile = static_cast<int>(job % num_tiles);
      const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
      const T* bg = background + b * channels;
      T* g_bg_image = g_bg.data() + b * channels;
      for (int i = 0; i < kTile; ++i) px[i] = T(x0 + i) + T(0.5);
      int32_t max_last = -1;
      for (int r = 0; r < kTile; ++r) row_last[r] = -1;
      for (int p = 0; p < kTilePixels; ++p) {
        const int x = x0 + p % kTile, y = y0 + p / kTile;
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
          last[p] = last_contributor[pixel];
        } else {
          for (int c = 0; c < channels_ext; ++c) g_pix[size_t(c) * kTilePixels + p] = 0;
          final_t[p] = trans[p] = 1;
          g_a[p] = behind[p] = 0;
          last[p] = -1;
        }
        max_last = Max(max_last, last[p]);
        row_last[p / kTile] = Max(row_last[p / kTile], last[p]);
      }
      const int32_t* list = tile_lists + tile_offsets[job];
      for (int32_t k = max_last; k >= 0; --k) {
        const int64_t id = list[k];
        const T* pr = params + kParams * id;
        // Rows the extent reaches, less those whose pixels all stopped before this Gaussian.
        int r0 = Max(static_cast<int>(pr[6]) - y0, 0);
        int r1 = Min(static_cast<int>(pr[7]) - y0, kTile - 1);
        while (r0 <= r1 && row_last[r0] < k) ++r0;
        while (r1 >= r0 && row_last[r1] < k) --r1;
        if (r0 > r1) continue;
        const int p0 = r0 * kTile, p1 = (r1 + 1) * kTile;
        const T mx = pr[0], my = pr[1], ca = pr[2], cb = pr[3], cc = pr[4], op = pr[5];
        const T* fe = feats + channels_ext * id;
#pragma omp simd
        for (int p = p0; p < p1; ++p) f_dot_g[p] = 0;
        for (int c = 0; c < channels_ext; ++c) {
          const T f = fe[c];
          const T* __restrict gc = g_pix + size_t(c) * kTilePixels;
#pragma omp simd
          for (int p = p0; p < p1; ++p) f_dot_g[p] += f * gc[p];
        }
        T s_mx = 0, s_my = 0, s_a = 0, s_b = 0, s_c = 0, s_o = 0;
        int any = 0;
        for (int r = r0; r <= r1; ++r) {
          const T dy = my - (T(y0 + r) + T(0.5));
          const int o = r * kTile;
#pragma omp simd reduction(+ : s_mx, s_my, s_a, s_b, s_c, s_o) reduction(| : any)
          for (int i = 0; i < kTile; ++i) {
            const int p = o + i;
            const T dx = mx - px[i];
            const T sigma = T(0.5) * (ca * dx * dx + cc * dy * dy) + cb * dx * dy;
            const T e = ExpNonPositive(-sigma);
            const T raw = op * e;
            const T alpha = Min(T(kSplatMaxAlpha), raw);
            const bool valid = (k <= last[p]) & (sigma >= T(0)) & (alpha >= T(kSplatMinAlpha));
            const T inv = T(1) / (T(1) - alpha);
            const T before = trans[p] * inv;  // transmittance in front of this Gaussian
            const T g_alpha_p = before * f_dot_g[p] - behind[p] * inv + g_a[p] * final_t[p] * inv;
            const bool unclamped = valid & (raw <= T(kSplatMaxAlpha));
            const T g_sigma = unclamped ? -g_alpha_p * alpha : T(0);
            s_o += unclamped ? g_alpha_p * e : T(0);
            s_a += T(0.5) * g_sigma * dx * dx;
            s_b += g_sigma * dx * dy;
            s_c += T(0.5) * g_sigma * dy * dy;
            s_mx += g_sigma * (ca * dx + cb * dy);
            s_my += g_sigma * (cb * dx + cc * dy);
            const T w = valid ? alpha * before : T(0);
            weight[p] = w;
            behind[p] += w * f_dot_g[p];
            trans[p] = valid ? before : trans[p];
            any |= static_cast<int>(valid);
          }
        }
        if (!any) continue;
        T* gr = grads.data() + stride * id;
        gr[0] += s_mx;
        gr[1] += s_my;
        gr[2] += s_a;
        gr[3] += s_b;
        gr[4] += s_c;
        gr[5] += s_o;
        for (int c = 0; c < channels_ext; ++c) {
          const T* __restrict gc = g_pix + size_t(c) * kTilePixels;
          T s = 0;
#pragma omp simd reduction(+ : s)
          for (int p = p0; p < p1; ++p) s += weight[p] * gc[p];
          gr[kGradParams + c] += s;
        }
      }
    }
  }

  Gradients out;
  out.means = torch::empty_like(in.means);
  out.quats = torch::empty_like(in.quats);
  out.scales = torch::empty_like(in.scales);
  out.opacities = torch::empty_like(in.opacities);
  out.features = torch::empty_like(in.features);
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

  // Reduce the thread buffers and carry the screen-space gradients back through the projection;
  // Gaussians that were culled get zero gradients.
#pragma omp parallel num_threads(threads)
  {
    std::vector<T> gs(stride);
#pragma omp for schedule(static)
    for (int64_t i = 0; i < batch * count; ++i) {
      std::fill(g_means + 3 * i, g_means + 3 * i + 3, T(0));
      std::fill(g_quats + 4 * i, g_quats + 4 * i + 4, T(0));
      std::fill(g_scales + 3 * i, g_scales + 3 * i + 3, T(0));
      std::fill(g_feats + channels * i, g_feats + channels * (i + 1), T(0));
      g_opacities[i] = 0;
    }
#pragma omp for schedule(static)
    for (int64_t slot = 0; slot < num_visible; ++slot) {
      for (int64_t j = 0; j < stride; ++j) {
        T sum = 0;
        for (int t = 0; t < threads; ++t) sum += thread_grads[t][slot * stride + j];
        gs[j] = sum;
      }
      const int64_t src = compact_ids[slot];
      const int64_t b =
          std::upper_bound(image_offsets, image_offsets + batch + 1, slot) - image_offsets - 1;
      g_opacities[src] = gs[5];
      for (int c = 0; c < channels; ++c) g_feats[src * channels + c] = gs[kGradParams + c];
      ProjectGaussianBackward(cameras[b], means + 3 * src, quats + 4 * src, scales + 3 * src,
                              settings, gs[0], gs[1], gs[2], gs[3], gs[4],
                              gs[kGradParams + channels], g_means + 3 * src, g_quats + 4 * src,
                              g_scales + 3 * src);
    }
  }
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
