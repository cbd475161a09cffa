#pragma once
// The CUDA branch of RenderGaussians (render.cpp): the same inputs, outputs and gradients as the
// CPU kernel (kernel.h), computed by the launchers of splat/cuda on the inputs' device. Defined
// only in CUDA builds (GH_WITH_CUDA); the inputs are checked by RenderGaussians.
#include <torch/torch.h>

#include <vector>

#include "splat/kernel.h"

namespace gh::splat {

struct CudaForwardResult {
  torch::Tensor features, alpha, depth_sum;  // as ForwardResult
  std::vector<torch::Tensor> state;          // what BackwardCuda needs, opaque to the caller
};

CudaForwardResult ForwardCuda(const Inputs& in, const splat::RasterSettings& settings);

// grad_* may be undefined (treated as zero).
Gradients BackwardCuda(const Inputs& in, const splat::RasterSettings& settings,
                       const std::vector<torch::Tensor>& state, const torch::Tensor& grad_features,
                       const torch::Tensor& grad_alpha, const torch::Tensor& grad_depth_sum);

}  // namespace gh::splat
