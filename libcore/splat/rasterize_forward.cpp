// The forward splatting pass (kernel.h): projection, tile binning (binning.cpp) and front-to-back
// compositing. Layout and thresholds follow gsplat (../shared/notes/splatting.md). The pixel loop
// works on GCC vector types (simd.h), one tile row at a time, over only the rows of a tile that a
// Gaussian's ellipse reaches. Compiled assuming finite math (finite_math.h).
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

// Per-pixel outputs, [B,H,W] each (features [B,H,W,C]).
template <typename T>
struct ForwardPixels {
  T* features;
  T* alpha;
  T* depth_sum;
  T* transmittance;
  int32_t* last;
};

// Composites tile `tile` of image b front to back into `out`. acc: [C+1][64] scratch for the
// accumulated weight * feature of the tile's pixels.
template <typename T>
void CompositeTile(const PassShape& shape, const BinnedSplats<T>& in, const T* background,
                   int64_t b, int tile, T* acc, const ForwardPixels<T>& out) {
  using V = typename Simd<T>::V;
  using I = typename Simd<T>::I;
  const int channels = shape.channels, channels_ext = shape.channels_ext;
  const int width = shape.width, height = shape.height, tiles_x = shape.tiles_x;
  // Locals, so that the stores into acc (through memcpy) cannot alias them.
  const T* params = in.params;
  const T* feats = in.feats;
  // Per-pixel state of the tile, row-major, one vector per tile row; only the rows that a
  // Gaussian's extent reaches are visited.
  alignas(64) T trans[kTilePixels], active[kTilePixels], weight[kTilePixels];
  alignas(64) typename Simd<T>::Int last[kTilePixels];
  V px;
  for (int i = 0; i < kTile; ++i) px[i] = T(i) + T(0.5);
  const V zero = V{}, one = zero + T(1), max_alpha = zero + T(splat::kSplatMaxAlpha);
  const V min_alpha = zero + T(splat::kSplatMinAlpha),
          min_trans = zero + T(splat::kSplatMinTransmittance);

  const int64_t job = b * shape.num_tiles + tile;
  const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
  for (int p = 0; p < kTilePixels; ++p) {
    const int x = x0 + p % kTile, y = y0 + p / kTile;
    trans[p] = 1;
    active[p] = (x < width && y < height) ? T(1) : T(0);
    last[p] = -1;
  }
  std::fill(acc, acc + size_t(channels_ext) * kTilePixels, T(0));
  const int64_t begin = in.offsets[job], end = in.offsets[job + 1];
  const int32_t* list = in.lists + begin;
  const uint8_t* rows = in.rows + begin;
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
  T* out_features = out.features;
  for (int p = 0; p < kTilePixels; ++p) {
    const int x = x0 + p % kTile, y = y0 + p / kTile;
    if (x >= width || y >= height) continue;
    const int64_t pixel = (b * height + y) * width + x;
    for (int c = 0; c < channels; ++c) {
      out_features[pixel * channels + c] = acc[size_t(c) * kTilePixels + p] + trans[p] * bg[c];
    }
    out.depth_sum[pixel] = acc[size_t(channels) * kTilePixels + p];
    out.alpha[pixel] = T(1) - trans[p];
    out.transmittance[pixel] = trans[p];
    out.last[pixel] = static_cast<int32_t>(last[p]);
  }
}

// 1. Projects every Gaussian: splats [B*N], visible [B*N] (ProjectGaussian).
template <typename T>
void ProjectAll(const Inputs& in, const splat::RasterSettings& settings, const PassShape& shape,
                const std::vector<PixelCamera<T>>& cameras, Splat<T>* splats, uint8_t* visible) {
  const T* means = in.means.data_ptr<T>();
  const T* quats = in.quats.data_ptr<T>();
  const T* scales = in.scales.data_ptr<T>();
  const T* opacities = in.opacities.data_ptr<T>();
  const int64_t total = shape.batch * shape.count, count = shape.count;
#pragma omp parallel for schedule(static) num_threads(shape.threads)
  for (int64_t i = 0; i < total; ++i) {
    const int64_t b = i / count;
    visible[i] = ProjectGaussian(cameras[b], means + 3 * i, quats + 4 * i, scales + 3 * i,
                                 opacities[i], settings, &splats[i]);
  }
}

template <typename T>
ForwardResult ForwardImpl(const Inputs& in, const splat::RasterSettings& settings) {
  PhaseTimer timer("fwd");
  const PassShape shape = MakePassShape(in, settings);
  const int64_t batch = shape.batch;
  const int width = shape.width, height = shape.height;
  const std::vector<PixelCamera<T>> cameras = MakeCameras<T>(in, shape);
  timer.Mark("cameras");
  // Left uninitialised (new[] of trivial types): zeroing them on this thread would be serial and
  // would leave every cache line in this core, for the other threads to fetch before writing.
  const int64_t total = batch * shape.count;
  const std::unique_ptr<Splat<T>[]> splats(new Splat<T>[total]);
  const std::unique_ptr<uint8_t[]> visible(new uint8_t[total]);
  ProjectAll(in, settings, shape, cameras, splats.get(), visible.get());
  timer.Mark("project");
  // 2. to 4.: depth order, compact arrays, tile lists.
  const auto scalar_options = in.means.options();
  ForwardState state;
  BinSplats(shape, splats.get(), visible.get(), in.features.data_ptr<T>(), scalar_options, &timer,
            &state);

  timer.Mark("fill");
  // 5. Composite front to back, one row of tiles of one image per task (RowJobsByWork).
  ForwardResult result;
  result.features = torch::empty({batch, height, width, shape.channels}, scalar_options);
  result.alpha = torch::empty({batch, height, width}, scalar_options);
  result.depth_sum = torch::empty({batch, height, width}, scalar_options);
  state.final_transmittance = torch::empty({batch, height, width}, scalar_options);
  state.last_contributor = torch::empty({batch, height, width}, torch::kInt32);
  const ForwardPixels<T> out{
      result.features.data_ptr<T>(), result.alpha.data_ptr<T>(), result.depth_sum.data_ptr<T>(),
      state.final_transmittance.data_ptr<T>(), state.last_contributor.data_ptr<int32_t>()};
  const BinnedSplats<T> binned = ViewBinned<T>(state);
  const T* background = in.background.data_ptr<T>();
  const std::vector<int64_t> row_jobs = RowJobsByWork(binned.offsets, shape);
  const int64_t num_row_jobs = static_cast<int64_t>(row_jobs.size());
  timer.Mark("out_alloc");
#pragma omp parallel num_threads(shape.threads)
  {
    std::vector<T> acc(size_t(shape.channels_ext) * kTilePixels);
#pragma omp for schedule(dynamic)
    for (int64_t rank = 0; rank < num_row_jobs; ++rank) {
      const int64_t b = row_jobs[rank] / shape.tiles_y;
      const int row_first = static_cast<int>(row_jobs[rank] % shape.tiles_y) * shape.tiles_x;
      for (int tile = row_first; tile < row_first + shape.tiles_x; ++tile) {
        CompositeTile(shape, binned, background, b, tile, acc.data(), out);
      }
    }
  }
  timer.Mark("composite");
  result.state = std::move(state);
  return result;
}

}  // namespace

ForwardResult Forward(const Inputs& in, const splat::RasterSettings& settings) {
  return WithScalarType(in, "splat::Forward",
                        [&](auto t) { return ForwardImpl<decltype(t)>(in, settings); });
}

}  // namespace gh::splat
