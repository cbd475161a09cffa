#pragma once
// Differentiable 3D Gaussian splatting (EWA projection and front-to-back compositing with
// gsplat's thresholds; ../shared/notes/splatting.md). Forward and backward are hand-written
// kernels wrapped as one LibTorch autograd function: C++ multithreaded over (image, tile) with
// OpenMP on the CPU (kernel.cpp), and CUDA kernels (splat/cuda) for CUDA tensors in a CUDA build.
#include <torch/torch.h>

#include "splat/thresholds.h"

namespace gh::splat {

struct RasterSettings {
  int width = 128;           // pixels, image width
  int height = 128;          // pixels, image height
  double near_plane = 0.01;  // world units, Gaussians with camera depth below this are culled
  double far_plane = 100.0;  // world units, Gaussians with camera depth above this are culled
  double eps2d = 0.3;        // pixels^2, low-pass dilation added to the 2D covariance diagonal

  void Check() const;  // throws OptionError naming the bad field
};

struct RenderOutput {
  torch::Tensor features;  // [B,H,W,C] composited features, background blended in
  torch::Tensor alpha;     // [B,H,W] accumulated opacity, 1 - final transmittance
  torch::Tensor depth;  // [B,H,W] expected camera depth of the visible surface, 0 where alpha = 0
};

// Renders B images, each of its own N Gaussians seen by its own camera.
// means [B,N,3] world; quats [B,N,4] w,x,y,z (normalised inside); scales [B,N,3] world units
// (standard deviations, not logs); opacities [B,N] in [0,1]; features [B,N,C], any C >= 1;
// world_from_cam [B,4,4] OpenCV camera axes; k_norm [B,3,3] intrinsics normalised by the image size
// (pixel centres at +0.5); background [B,C], composited behind the Gaussians.
// All tensors on one device and of one floating dtype (float32, or float64 for gradient checks):
// the CPU, or a CUDA device in a CUDA build (GH_WITH_CUDA; the kernels of splat/cuda, the same
// thresholds and gradients; at most 32 feature channels there).
// Gradients flow to means, quats, scales, opacities, features and background; the camera is a
// constant (no gradient to world_from_cam or k_norm).
RenderOutput RenderGaussians(const torch::Tensor& means, const torch::Tensor& quats,
                             const torch::Tensor& scales, const torch::Tensor& opacities,
                             const torch::Tensor& features, const torch::Tensor& world_from_cam,
                             const torch::Tensor& k_norm, const torch::Tensor& background,
                             const RasterSettings& settings);

}  // namespace gh::splat
