#pragma once
// The CPU splatting kernels behind RenderGaussians (render.h), exposed for the autograd wrapper,
// the benchmark and the tests: Forward (rasterize_forward.cpp: projection, binning.cpp's tile
// lists, compositing) and Backward (rasterize_backward.cpp). Templated inside on the scalar type:
// float for training, double so that the finite-difference gradient checks are meaningful. Every
// tensor here is a contiguous CPU tensor. Notation: B images, N Gaussians per image, C feature
// channels, H x W pixels, V visible (projected, not culled) Gaussians in all, tiles = tiles per
// image (kSplatTileSize pixels square), pairs = (Gaussian, tile) pairs in all.
#include <torch/torch.h>

#include "base/error.h"
#include "splat/render.h"

namespace gh::splat {

// What the backward pass needs from the forward pass, held as tensors (autograd context).
struct ForwardState {
  torch::Tensor compact_ids;    // int32 [V]: b*N+n of each visible Gaussian, depth-sorted per image
  torch::Tensor image_offsets;  // int64 [B+1]: image b owns compact slots [off[b], off[b+1])
  torch::Tensor compact_params;    // scalar [V,6]: pixel mean x, y; conic a, b, c; opacity
  torch::Tensor compact_features;  // scalar [V,C+1]: the features, then the camera depth
  torch::Tensor tile_offsets;      // int64 [B*tiles+1]: CSR offsets into tile_lists
  torch::Tensor tile_lists;        // int32 [pairs]: compact ids per tile, front to back
  torch::Tensor tile_rows;         // uint8 [pairs]: first and last tile row reached, r0 | r1 << 3
  torch::Tensor final_transmittance;  // scalar [B,H,W]
  torch::Tensor last_contributor;     // int32 [B,H,W]: position in the tile's list, -1 when none
};

struct ForwardResult {
  torch::Tensor features;   // [B,H,W,C], background blended in
  torch::Tensor alpha;      // [B,H,W]
  torch::Tensor depth_sum;  // [B,H,W], sum of weight * camera depth (not yet divided by alpha)
  ForwardState state;
};

// dL/d(each input), shaped as the inputs (zero for culled Gaussians).
struct Gradients {
  torch::Tensor means, quats, scales, opacities, features, background;
};

// The inputs as RenderGaussians takes them, already checked: same dtype, contiguous, CPU.
struct Inputs {
  torch::Tensor means;           // [B,N,3] world
  torch::Tensor quats;           // [B,N,4] w, x, y, z (normalised inside)
  torch::Tensor scales;          // [B,N,3] world standard deviations
  torch::Tensor opacities;       // [B,N]
  torch::Tensor features;        // [B,N,C]
  torch::Tensor world_from_cam;  // [B,4,4] rigid, OpenCV axes
  torch::Tensor k_norm;          // [B,3,3] intrinsics normalised by the image size
  torch::Tensor background;      // [B,C]
};

// f(T()) with T the inputs' scalar type, float or double (every pass is a template on it); an
// Error naming `pass` for any other type.
template <typename F>
auto WithScalarType(const Inputs& in, const char* pass, F&& f) {
  if (in.means.scalar_type() == torch::kFloat32) return f(float());
  if (in.means.scalar_type() == torch::kFloat64) return f(double());
  throw Error(std::string(pass) + ": tensors must be float32 or float64");
}

ForwardResult Forward(const Inputs& in, const splat::RasterSettings& settings);

// grad_features [B,H,W,C], grad_alpha [B,H,W], grad_depth_sum [B,H,W]: dL/d(Forward's outputs),
// each may be undefined (treated as zero). state: Forward's, for the same inputs and settings.
Gradients Backward(const Inputs& in, const splat::RasterSettings& settings,
                   const ForwardState& state, const torch::Tensor& grad_features,
                   const torch::Tensor& grad_alpha, const torch::Tensor& grad_depth_sum);

}  // namespace gh::splat
