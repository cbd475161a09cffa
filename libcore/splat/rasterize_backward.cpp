// The backward splatting pass (kernel.h): each tile's Gaussians walked back to front from the
// last contributor, with the forward pass's expressions and thresholds, into per-thread gradient
// buffers; then reduced and carried back through the projection (projection.cpp). Compiled
// assuming finite math (finite_math.h).
// clang-format off
#include "splat/finite_math.h"  // first: the options of everything below
// clang-format on
#include <omp.h>

#include <algorithm>
#include <memory>
#include <vector>

#include "base/error.h"
#include "splat/binning.h"
#include "splat/kernel.h"
#include "splat/pass.h"
#include "splat/projection.h"
#include "splat/simd.h"

namespace gh::splat {
namespace {

constexpr int kGradParams = 6;  // gradient slots per Gaussian before the features: x, y, a, b, c, o

// What the tiles' backward reads: the forward pass's state and the output gradients.
template <typename T>
struct BackwardInputs {
  BinnedSplats<T> binned;
  const T* final_trans;             // [B,H,W]
  const int32_t* last_contributor;  // [B,H,W]
  const T* background;              // [B,C]
  const T* g_features;              // [B,H,W,C] dL/d(features output)
  const T* g_alpha;                 // [B,H,W] dL/d(alpha output)
  const T* g_depth;                 // [B,H,W] dL/d(depth_sum output)
};

// The per-pixel state of one tile at the start of its backward walk, all [64] (row-major):
// g_pix [C+1][64] dL/d(feature) with the depth channel last, final_t and trans the final
// transmittance, g_a dL/d(alpha output), behind sum_c dL/dC_c * background * final
// transmittance, last the last contributor (-1 outside the image), row_last [8] the latest last
// contributor of each tile row. Adds the tile's background gradient to g_bg_image [C]. Returns the
// tile's latest last contributor.
template <typename T, typename Int>
int32_t LoadTilePixels(const PassShape& shape, const BackwardInputs<T>& in, int64_t b, int x0,
                       int y0, T* g_pix, T* final_t, T* trans, T* g_a, T* behind, Int* last,
                       int32_t* row_last, T* g_bg_image) {
  const int channels = shape.channels, width = shape.width, height = shape.height;
  const T* bg = in.background + b * channels;
  int32_t max_last = -1;
  for (int r = 0; r < kTile; ++r) row_last[r] = -1;
  for (int p = 0; p < kTilePixels; ++p) {
    const int x = x0 + p % kTile, y = y0 + p / kTile;
    int32_t pixel_last = -1;
    if (x < width && y < height) {
      const int64_t pixel = (b * height + y) * width + x;
      const T t_final = in.final_trans[pixel];
      T bg_dot = 0;
      for (int c = 0; c < channels; ++c) {
        const T g = in.g_features[pixel * channels + c];
        g_pix[size_t(c) * kTilePixels + p] = g;
        bg_dot += g * bg[c];
        g_bg_image[c] += t_final * g;
      }
      g_pix[size_t(channels) * kTilePixels + p] = in.g_depth[pixel];
      final_t[p] = trans[p] = t_final;
      g_a[p] = in.g_alpha[pixel];
      behind[p] = t_final * bg_dot;
      pixel_last = in.last_contributor[pixel];
    } else {
      for (int c = 0; c < shape.channels_ext; ++c) g_pix[size_t(c) * kTilePixels + p] = 0;
      final_t[p] = trans[p] = 1;
      g_a[p] = behind[p] = 0;
    }
    last[p] = pixel_last;
    max_last = Max(max_last, pixel_last);
    row_last[p / kTile] = Max(row_last[p / kTile], pixel_last);
  }
  return max_last;
}

// Adds the gradients of tile `tile` of image b to grads [V, 6 + C + 1] (x, y, a, b, c, opacity,
// the features, the depth) and to g_bg_image [C]. g_pix: [C+1][64] scratch.
template <typename T>
void BackwardTile(const PassShape& shape, const BackwardInputs<T>& in, int64_t b, int tile,
                  T* g_pix, T* grads, T* g_bg_image) {
  using V = typename Simd<T>::V;
  using I = typename Simd<T>::I;
  const int channels_ext = shape.channels_ext;
  const int64_t stride = kGradParams + channels_ext;
  const T* params = in.binned.params;
  const T* feats = in.binned.feats;
  alignas(64) T trans[kTilePixels];    // transmittance after the current Gaussian
  alignas(64) T final_t[kTilePixels];  // transmittance after the last one
  alignas(64) T g_a[kTilePixels];      // dL/d(alpha output)
  alignas(64) T behind[kTilePixels];   // sum_c dL/dC_c * (colour behind, background included)
  alignas(64) T weight[kTilePixels];
  alignas(64) typename Simd<T>::Int last[kTilePixels];
  int32_t row_last[kTile];  // the latest last contributor of each tile row
  V px;
  for (int i = 0; i < kTile; ++i) px[i] = T(i) + T(0.5);
  const V zero = V{}, one = zero + T(1), max_alpha = zero + T(splat::kSplatMaxAlpha);
  const V min_alpha = zero + T(splat::kSplatMinAlpha);

  const int64_t job = b * shape.num_tiles + tile;
  const int x0 = (tile % shape.tiles_x) * kTile, y0 = (tile / shape.tiles_x) * kTile;
  const int32_t max_last = LoadTilePixels(shape, in, b, x0, y0, g_pix, final_t, trans, g_a, behind,
                                          last, row_last, g_bg_image);
  const int32_t* list = in.binned.lists + in.binned.offsets[job];
  const uint8_t* rows = in.binned.rows + in.binned.offsets[job];
  for (int32_t k = max_last; k >= 0; --k) {
    if (k >= kPrefetch) {
      __builtin_prefetch(params + kParams * int64_t(list[k - kPrefetch]));
      __builtin_prefetch(feats + channels_ext * int64_t(list[k - kPrefetch]));
      __builtin_prefetch(grads + stride * int64_t(list[k - kPrefetch]), 1);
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
    T* gr = grads + stride * id;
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

// The output gradient, or zeros of `shape` where it is undefined.
torch::Tensor GradOrZeros(const torch::Tensor& grad, torch::IntArrayRef shape,
                          const torch::TensorOptions& options) {
  return grad.defined() ? grad.contiguous() : torch::zeros(shape, options);
}

// Reduces the thread buffers thread_grads [threads][V * (6 + C + 1)] and carries the screen-space
// gradients back through the projection into `out`, walking the Gaussians in input order (the
// slots are in depth order): only the thread buffers are then read out of order. Buffers of
// threads that did not run are empty.
template <typename T>
void ReduceAndProject(const Inputs& in, const splat::RasterSettings& settings,
                      const PassShape& shape, const ForwardState& state,
                      const std::vector<std::vector<T>>& thread_grads, Gradients* out) {
  const int64_t count = shape.count, channels = shape.channels;
  const int64_t stride = kGradParams + shape.channels_ext;
  T* g_means = out->means.data_ptr<T>();
  T* g_quats = out->quats.data_ptr<T>();
  T* g_scales = out->scales.data_ptr<T>();
  T* g_opacities = out->opacities.data_ptr<T>();
  T* g_feats = out->features.data_ptr<T>();
  const T* means = in.means.data_ptr<T>();
  const T* quats = in.quats.data_ptr<T>();
  const T* scales = in.scales.data_ptr<T>();
  const std::vector<PixelCamera<T>> cameras = MakeCameras<T>(in, shape);
  std::vector<const T*> buffers;
  for (const std::vector<T>& g : thread_grads) {
    if (!g.empty()) buffers.push_back(g.data());
  }
  const int64_t total = shape.batch * count;
  const int64_t* image_offsets = state.image_offsets.data_ptr<int64_t>();
  const int32_t* compact_ids = state.compact_ids.data_ptr<int32_t>();
  // Compact slot of each Gaussian, -1: culled. Each thread fills the part for its own range of
  // Gaussians, scanning the slots of the images there (scattering all slots from all threads
  // made them write into the same cache lines).
  const std::unique_ptr<int32_t[]> slot_of(new int32_t[total]);
#pragma omp parallel num_threads(shape.threads)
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
}

template <typename T>
Gradients BackwardImpl(const Inputs& in, const splat::RasterSettings& settings,
                       const ForwardState& state, const torch::Tensor& grad_features_in,
                       const torch::Tensor& grad_alpha_in, const torch::Tensor& grad_depth_in) {
  PhaseTimer timer("bwd");
  const PassShape shape = MakePassShape(in, settings);
  const int64_t batch = shape.batch;
  const int channels = shape.channels;
  const auto scalar_options = in.means.options();
  const auto pixel_shape = std::vector<int64_t>{batch, shape.height, shape.width};
  const torch::Tensor grad_features =
      GradOrZeros(grad_features_in, {batch, shape.height, shape.width, channels}, scalar_options);
  const torch::Tensor grad_alpha = GradOrZeros(grad_alpha_in, pixel_shape, scalar_options);
  const torch::Tensor grad_depth = GradOrZeros(grad_depth_in, pixel_shape, scalar_options);
  const BackwardInputs<T> inputs{ViewBinned<T>(state),
                                 state.final_transmittance.data_ptr<T>(),
                                 state.last_contributor.data_ptr<int32_t>(),
                                 in.background.data_ptr<T>(),
                                 grad_features.data_ptr<T>(),
                                 grad_alpha.data_ptr<T>(),
                                 grad_depth.data_ptr<T>()};
  const int64_t num_visible = state.compact_ids.size(0);
  // Per-thread gradient buffers over the compact Gaussians (no atomics), reduced afterwards; the
  // background gradient sum_pixels T_final dL/dC per thread too.
  const int64_t stride = kGradParams + shape.channels_ext;
  std::vector<std::vector<T>> thread_grads(shape.threads);
  std::vector<std::vector<T>> thread_bg(shape.threads);
  const std::vector<int64_t> row_jobs = RowJobsByWork(inputs.binned.offsets, shape);
  const int64_t num_row_jobs = static_cast<int64_t>(row_jobs.size());
#pragma omp parallel num_threads(shape.threads)
  {
    std::vector<T>& grads = thread_grads[omp_get_thread_num()];
    grads.assign(size_t(num_visible * stride), T(0));
    std::vector<T>& g_bg = thread_bg[omp_get_thread_num()];
    g_bg.assign(size_t(batch * channels), T(0));
    std::vector<T> g_pix(size_t(shape.channels_ext) * kTilePixels);
    // Static round robin over the jobs (largest first): which thread adds which job's gradients
    // into its buffer no longer depends on timing, so a run on N threads is reproducible (with a
    // dynamic schedule the per-thread sums, and so the training runs, differed in the last bits).
#pragma omp for schedule(static, 1)
    for (int64_t rank = 0; rank < num_row_jobs; ++rank) {
      const int64_t b = row_jobs[rank] / shape.tiles_y;
      const int row_first = static_cast<int>(row_jobs[rank] % shape.tiles_y) * shape.tiles_x;
      for (int tile = row_first; tile < row_first + shape.tiles_x; ++tile) {
        BackwardTile(shape, inputs, b, tile, g_pix.data(), grads.data(),
                     g_bg.data() + b * channels);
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
  T* g_background = out.background.data_ptr<T>();
  for (int64_t j = 0; j < batch * channels; ++j) {
    T sum = 0;
    for (int t = 0; t < shape.threads; ++t) sum += thread_bg[t][j];
    g_background[j] = sum;
  }
  timer.Mark("reduce_bg_alloc");
  ReduceAndProject(in, settings, shape, state, thread_grads, &out);
  timer.Mark("reduce_project");
  return out;
}

}  // namespace

Gradients Backward(const Inputs& in, const splat::RasterSettings& settings,
                   const ForwardState& state, const torch::Tensor& grad_features,
                   const torch::Tensor& grad_alpha, const torch::Tensor& grad_depth_sum) {
  return WithScalarType(in, "splat::Backward", [&](auto t) {
    return BackwardImpl<decltype(t)>(in, settings, state, grad_features, grad_alpha,
                                     grad_depth_sum);
  });
}

}  // namespace gh::splat
