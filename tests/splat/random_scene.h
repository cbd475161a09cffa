#pragma once
// Random scenes for the splatting tests, and the gradients of a loss through the fast renderer and
// through the dense reference renderer (autograd).
#include <torch/torch.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "splat/reference_renderer.h"
#include "splat/scene.h"

namespace gh::test {

// world_from_cam of a camera `distance` away from the origin, looking at it, rotated by a random
// unit quaternion (OpenCV axes: column 2 of the rotation is the viewing direction).
inline torch::Tensor LookAtOrigin(std::mt19937& rng, double distance) {
  std::normal_distribution<double> normal;
  double q[4];
  double norm = 0;
  for (double& v : q) {
    v = normal(rng);
    norm += v * v;
  }
  norm = std::sqrt(norm);
  for (double& v : q) v /= norm;
  const torch::Tensor rot = test::RotationsFromQuats(
      torch::tensor({q[0], q[1], q[2], q[3]}, torch::kFloat64).view({1, 4}))[0];
  torch::Tensor m = torch::eye(4, torch::kFloat64);
  m.index_put_({torch::indexing::Slice(0, 3), torch::indexing::Slice(0, 3)}, rot);
  m.index_put_({torch::indexing::Slice(0, 3), 3}, -distance * rot.select(1, 2));
  return m;
}

inline torch::Tensor Intrinsics(double focal_norm, double cx_norm, double cy_norm, double aspect) {
  return torch::tensor({focal_norm, 0.0, cx_norm, 0.0, focal_norm * aspect, cy_norm, 0.0, 0.0, 1.0},
                       torch::kFloat64)
      .view({3, 3});
}

// Random Gaussians around the origin, seen by cameras 2.7 units away; sizes of 0.5-4 px.
inline Scene RandomScene(uint32_t seed, int batch, int count, int channels, int width, int height) {
  torch::manual_seed(seed);
  std::mt19937 rng(seed);
  const auto f64 = torch::kFloat64;
  Scene s = test::RandomGaussians(batch, count, channels, width, height);
  std::vector<torch::Tensor> cams, ks;
  for (int b = 0; b < batch; ++b) {
    cams.push_back(LookAtOrigin(rng, 2.7));
    // Focal so the scene fills most of the image; a slightly off-centre principal point.
    ks.push_back(Intrinsics(4.2647 * 0.5, 0.5 + 0.03 * b, 0.47, double(width) / height));
  }
  s.world_from_cam = torch::stack(cams);
  s.k_norm = torch::stack(ks);
  s.background = torch::rand({batch, channels}, f64);
  return s;
}

inline double MaxAbs(const torch::Tensor& t) { return t.abs().max().item<double>(); }

// Analytic gradients of the loss for the inputs in kDifferentiable.
inline std::vector<torch::Tensor> FastGradients(Scene s, const Loss& loss) {
  // Fresh leaves: the scene's tensors are shared with the caller's copy.
  for (int i : kDifferentiable) *s.Inputs()[i] = s.Inputs()[i]->detach().requires_grad_(true);
  const splat::RenderOutput out = Render(s);
  loss(out.features, out.alpha, out.depth).backward();
  std::vector<torch::Tensor> grads;
  for (int i : kDifferentiable) grads.push_back(s.Inputs()[i]->grad().clone());
  return grads;
}

inline std::vector<torch::Tensor> ReferenceGradients(Scene s, const Loss& loss) {
  for (int i : kDifferentiable) *s.Inputs()[i] = s.Inputs()[i]->detach().requires_grad_(true);
  const test::ReferenceOutput out =
      ReferenceRender(s.means, s.quats, s.scales, s.opacities, s.features, s.world_from_cam,
                      s.k_norm, s.background, s.settings);
  loss(out.features, out.alpha, out.depth).backward();
  std::vector<torch::Tensor> grads;
  for (int i : kDifferentiable) grads.push_back(s.Inputs()[i]->grad().clone());
  return grads;
}

}  // namespace gh::test
