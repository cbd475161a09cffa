// LibTorch glue of the CUDA splatting passes: allocates the outputs and scratch as tensors on the
// inputs' device and queues the launchers of splat/cuda on LibTorch's current stream. Compiled
// only in CUDA builds; the tile pair count is read back once per forward pass (one sync).
#include "splat/render_cuda.h"

#if defined(GH_WITH_CUDA)

#include <limits>
#include <type_traits>

#include "base/cuda_stream.h"
#include "base/error.h"
#include "splat/cuda/splat_cuda.h"

namespace gh::splat {
namespace {

namespace kc = gh::splat::cuda;

kc::SplatShape ShapeOf(const Inputs& in, const splat::RasterSettings& settings) {
  kc::SplatShape shape;
  shape.batch = in.means.size(0);
  shape.count = in.means.size(1);
  shape.channels = static_cast<int>(in.features.size(2));
  shape.width = settings.width;
  shape.height = settings.height;
  shape.near_plane = settings.near_plane;
  shape.far_plane = settings.far_plane;
  shape.eps2d = settings.eps2d;
  return shape;
}

torch::Tensor Scratch(size_t bytes, const torch::Tensor& like) {
  return torch::empty({static_cast<int64_t>(std::max<size_t>(bytes, 1))},
                      like.options().dtype(torch::kUInt8));
}

// Bits of the sort key: the depth (32) and the tile index up to the sentinel K itself.
int KeyBits(int64_t num_tiles) {
  int bits = 1;
  while ((int64_t(1) << bits) <= num_tiles) ++bits;
  return 32 + bits;
}

template <typename T>
CudaForwardResult ForwardImpl(const Inputs& in, const splat::RasterSettings& settings) {
  const c10::DeviceGuard guard(in.means.device());
  void* stream = CurrentCudaStream();
  const kc::SplatShape shape = ShapeOf(in, settings);
  if (shape.channels > kc::kMaxChannels) {
    throw Error("RenderGaussians: the CUDA kernels take at most " +
                std::to_string(kc::kMaxChannels) + " feature channels, got " +
                std::to_string(shape.channels));
  }
  const int64_t total = shape.batch * shape.count, num_tiles = shape.NumTiles();
  const auto i32 = in.means.options().dtype(torch::kInt32);
  torch::Tensor splats = Scratch(sizeof(kc::ScreenSplat<T>) * total, in.means);
  auto* splat_ptr = reinterpret_cast<kc::ScreenSplat<T>*>(splats.data_ptr<uint8_t>());
  kc::ProjectForward<T>(shape, in.means.data_ptr<T>(), in.quats.data_ptr<T>(),
                        in.scales.data_ptr<T>(), in.opacities.data_ptr<T>(),
                        in.world_from_cam.data_ptr<T>(), in.k_norm.data_ptr<T>(), splat_ptr,
                        stream);
  torch::Tensor counts = torch::empty({total}, i32);
  kc::CountTiles<T>(shape, splat_ptr, counts.data_ptr<int32_t>(), stream);
  const int64_t pairs = total ? counts.sum(torch::kInt64).item<int64_t>() : 0;
  if (pairs > std::numeric_limits<int32_t>::max()) {
    throw Error("RenderGaussians: " + std::to_string(pairs) +
                " (Gaussian, tile) pairs in one call, more than 2^31: split the batch");
  }
  torch::Tensor ends = torch::empty({total}, i32);
  torch::Tensor scan_temp = Scratch(kc::ScanTempBytes(total), in.means);
  kc::InclusiveScan(counts.data_ptr<int32_t>(), ends.data_ptr<int32_t>(), total,
                    scan_temp.data_ptr<uint8_t>(), scan_temp.numel(), stream);
  const auto i64 = in.means.options().dtype(torch::kInt64);
  torch::Tensor keys = torch::empty({pairs}, i64), keys_sorted = torch::empty({pairs}, i64);
  torch::Tensor ids = torch::empty({pairs}, i32), ids_sorted = torch::empty({pairs}, i32);
  auto* keys_ptr = reinterpret_cast<uint64_t*>(keys.data_ptr<int64_t>());
  auto* keys_sorted_ptr = reinterpret_cast<uint64_t*>(keys_sorted.data_ptr<int64_t>());
  kc::WriteTilePairs<T>(shape, splat_ptr, ends.data_ptr<int32_t>(), keys_ptr,
                        ids.data_ptr<int32_t>(), stream);
  const int key_bits = KeyBits(num_tiles);
  torch::Tensor sort_temp =
      Scratch(kc::SortTempBytes(pairs, std::is_same_v<T, double> ? 64 : key_bits), in.means);
  if constexpr (std::is_same_v<T, double>) {
    // Pre-sort by the float64 depth (stable), so the main sort's float32 depths tie-break exactly.
    torch::Tensor depth_keys = torch::empty({pairs}, i64),
                  depth_sorted = torch::empty({pairs}, i64);
    torch::Tensor order = torch::arange(pairs, i32), order_sorted = torch::empty({pairs}, i32);
    kc::PairDepthKeys(splat_ptr, ids.data_ptr<int32_t>(), pairs,
                      reinterpret_cast<uint64_t*>(depth_keys.data_ptr<int64_t>()), stream);
    kc::SortTilePairs(reinterpret_cast<const uint64_t*>(depth_keys.data_ptr<int64_t>()),
                      reinterpret_cast<uint64_t*>(depth_sorted.data_ptr<int64_t>()),
                      order.data_ptr<int32_t>(), order_sorted.data_ptr<int32_t>(), pairs, 64,
                      sort_temp.data_ptr<uint8_t>(), sort_temp.numel(), stream);
    const torch::Tensor index = order_sorted.to(torch::kInt64);
    keys = keys.index_select(0, index);
    ids = ids.index_select(0, index);
    keys_ptr = reinterpret_cast<uint64_t*>(keys.data_ptr<int64_t>());
  }
  kc::SortTilePairs(keys_ptr, keys_sorted_ptr, ids.data_ptr<int32_t>(),
                    ids_sorted.data_ptr<int32_t>(), pairs, key_bits, sort_temp.data_ptr<uint8_t>(),
                    sort_temp.numel(), stream);
  torch::Tensor tile_ranges = torch::empty({num_tiles, 2}, i32);
  kc::TileRanges(keys_sorted_ptr, pairs, num_tiles, tile_ranges.data_ptr<int32_t>(), stream);

  const auto scalar = in.means.options();
  const int64_t b = shape.batch, h = shape.height, w = shape.width;
  CudaForwardResult r;
  r.features = torch::empty({b, h, w, shape.channels}, scalar);
  r.alpha = torch::empty({b, h, w}, scalar);
  r.depth_sum = torch::empty({b, h, w}, scalar);
  torch::Tensor final_t = torch::empty({b, h, w}, scalar);
  torch::Tensor last = torch::empty({b, h, w}, i32);
  const kc::RasterInputs<T> raster{splat_ptr, in.features.data_ptr<T>(),
                                   in.background.data_ptr<T>(), tile_ranges.data_ptr<int32_t>(),
                                   ids_sorted.data_ptr<int32_t>()};
  kc::RasterizeForward<T>(shape, raster, r.features.data_ptr<T>(), r.alpha.data_ptr<T>(),
                          r.depth_sum.data_ptr<T>(), final_t.data_ptr<T>(),
                          last.data_ptr<int32_t>(), stream);
  r.state = {splats, tile_ranges, ids_sorted, final_t, last};
  return r;
}

torch::Tensor GradOrZeros(const torch::Tensor& g, std::vector<int64_t> shape,
                          const torch::Tensor& like) {
  return g.defined() ? g.contiguous() : torch::zeros(shape, like.options());
}

template <typename T>
Gradients BackwardImpl(const Inputs& in, const splat::RasterSettings& settings,
                       const std::vector<torch::Tensor>& state, const torch::Tensor& grad_features,
                       const torch::Tensor& grad_alpha, const torch::Tensor& grad_depth_sum) {
  const c10::DeviceGuard guard(in.means.device());
  void* stream = CurrentCudaStream();
  const kc::SplatShape shape = ShapeOf(in, settings);
  if (state.size() != 5) throw Error("RenderGaussians: CUDA backward state is incomplete");
  const auto* splat_ptr = reinterpret_cast<const kc::ScreenSplat<T>*>(state[0].data_ptr<uint8_t>());
  const int64_t b = shape.batch, n = shape.count, h = shape.height, w = shape.width;
  const torch::Tensor g_features = GradOrZeros(grad_features, {b, h, w, shape.channels}, in.means);
  const torch::Tensor g_alpha = GradOrZeros(grad_alpha, {b, h, w}, in.means);
  const torch::Tensor g_depth = GradOrZeros(grad_depth_sum, {b, h, w}, in.means);
  torch::Tensor grad_screen = torch::zeros({b * n, 6}, in.means.options());
  torch::Tensor grad_depth_g = torch::zeros({b * n}, in.means.options());
  Gradients out;
  out.features = torch::zeros_like(in.features);
  out.background = torch::zeros_like(in.background);
  const kc::RasterInputs<T> raster{splat_ptr, in.features.data_ptr<T>(),
                                   in.background.data_ptr<T>(), state[1].data_ptr<int32_t>(),
                                   state[2].data_ptr<int32_t>()};
  kc::RasterizeBackward<T>(shape, raster, state[3].data_ptr<T>(), state[4].data_ptr<int32_t>(),
                           g_features.data_ptr<T>(), g_alpha.data_ptr<T>(), g_depth.data_ptr<T>(),
                           grad_screen.data_ptr<T>(), out.features.data_ptr<T>(),
                           grad_depth_g.data_ptr<T>(), out.background.data_ptr<T>(), stream);
  out.means = torch::empty_like(in.means);
  out.quats = torch::empty_like(in.quats);
  out.scales = torch::empty_like(in.scales);
  out.opacities = torch::empty_like(in.opacities);
  kc::ProjectBackward<T>(
      shape, in.means.data_ptr<T>(), in.quats.data_ptr<T>(), in.scales.data_ptr<T>(),
      in.world_from_cam.data_ptr<T>(), in.k_norm.data_ptr<T>(), splat_ptr,
      grad_screen.data_ptr<T>(), grad_depth_g.data_ptr<T>(), out.means.data_ptr<T>(),
      out.quats.data_ptr<T>(), out.scales.data_ptr<T>(), out.opacities.data_ptr<T>(), stream);
  return out;
}

}  // namespace

CudaForwardResult ForwardCuda(const Inputs& in, const splat::RasterSettings& settings) {
  return WithScalarType(in, "splat::ForwardCuda",
                        [&](auto t) { return ForwardImpl<decltype(t)>(in, settings); });
}

Gradients BackwardCuda(const Inputs& in, const splat::RasterSettings& settings,
                       const std::vector<torch::Tensor>& state, const torch::Tensor& grad_features,
                       const torch::Tensor& grad_alpha, const torch::Tensor& grad_depth_sum) {
  return WithScalarType(in, "splat::BackwardCuda", [&](auto t) {
    return BackwardImpl<decltype(t)>(in, settings, state, grad_features, grad_alpha,
                                     grad_depth_sum);
  });
}

}  // namespace gh::splat

#endif  // GH_WITH_CUDA
