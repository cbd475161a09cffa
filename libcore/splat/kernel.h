#pragma once
// The splatting kernels behind RenderGaussians (render.h), exposed for the autograd wrapper, the
// benchmark and the tests. Templated on the scalar type: float for training, double so that the
// finite-difference gradient checks are meaningful. Every tensor here is a contiguous CPU tensor.
#include <torch/torch.h>

#include "splat/render.h"

namespace gh::splat {

// What the backward pass needs from the forward pass, held as tensors (autograd context).
struct ForwardState {
  torch::Tensor compact_ids;    // int32 [V]: b*N+n of each visible Gaussian, depth-sorted per image
  torch::Tensor image_offsets;  // int64 [B+1]: image b owns compact slots [off[b], off[b+1])
  torch::Tensor compact_params;       // scalar [V,6]: pixel mean x, y; conic a, b, c; opacity
  torch::Tensor compact_features;     // scalar [V,C+1]: the features, then the camera depth
  torch::Tensor tile_offsets;         // int64 [B*tiles+1]: CSR offsets into tile_lists
  torch::Tensor tile_lists;           // int32 [pairs]: compact ids per tile, front to back
  torch::Tensor final_transmittance;  // scalar [B,H,W]
  torch::Tensor last_contributor;     // int32 [B,H,W]: position in the tile's list, -1 when none
};

struct ForwardResult {
  torch::Tensor features;   // [B,H,W,C], background blended in
  torch::Tensor alpha;      // [B,H,W]
  torch::Tensor depth_sum;  // [B,H,W], sum of weight * camera depth (not yet divided by alpha)
  ForwardState state;
};

struct Gradients {
  torch::Tensor means, quats, scales, opacities, features, background;
};

// The inputs as RenderGaussians takes them, already checked: same dtype, contiguous, CPU.
struct Inputs {
  torch::Tensor means, quats, scales, opacities, features, world_from_cam, k_norm, background;
};

ForwardResult Forward(const Inputs& in, const RasterSettings& settings);

// grad_* may be undefined (treated as zero).
Gradients Backward(const Inputs& in, const RasterSettings& settings, const ForwardState& state,
                   const torch::Tensor& grad_features, const torch::Tensor& grad_alpha,
                   const torch::Tensor& grad_depth_sum);

// exp(x) for x <= 0 (clamped below at -87), branch-free so that the pixel loops vectorise; relative
// error below 2e-7. The double version is std::exp.
inline float ExpNonPositive(float x);
inline double ExpNonPositive(double x);

}  // namespace gh::splat

#include <cmath>
#include <cstdint>
#include <cstring>

namespace gh::splat {

inline float ExpNonPositive(float x) {
  x = x < -87.0f ? -87.0f : (x > 0.0f ? 0.0f : x);
  // x = n ln2 + r with |r| <= ln2 / 2 (Cody-Waite split of ln2), exp(r) by Cephes' polynomial.
  const float t = x * 1.44269504088896341f - 0.5f;
  const int n = static_cast<int>(t);  // truncation of a negative number: ceil(t), nearest to x/ln2
  const float fn = static_cast<float>(n);
  float r = x - fn * 0.693359375f;
  r = r - fn * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const float e = p * r * r + r + 1.0f;
  const int32_t bits = (n + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return e * scale;
}

inline double ExpNonPositive(double x) { return std::exp(x > 0.0 ? 0.0 : x); }

}  // namespace gh::splat
