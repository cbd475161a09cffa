#pragma once
// What the CPU and the CUDA splatting tests share: a scene's inputs, rendering it, and a scalar
// loss of every output with fixed random weights.
#include <torch/torch.h>

#include <vector>

#include "splat/render.h"

namespace gh::test {

struct Scene {
  torch::Tensor means, quats, scales, opacities, features, world_from_cam, k_norm, background;
  splat::RasterSettings settings;

  std::vector<torch::Tensor*> Inputs() {
    return {&means, &quats, &scales, &opacities, &features, &world_from_cam, &k_norm, &background};
  }
  // The scene in another dtype or on another device (a dtype converts to the options).
  Scene To(const torch::TensorOptions& options) const {
    Scene s = *this;
    for (torch::Tensor* t : s.Inputs()) *t = t->to(options).detach().contiguous();
    return s;
  }
};

// A scene of `width` x `height` pixels with B images of N random Gaussians around the origin
// (means in a cube of side 0.6, scales 0.004-0.034, opacities 0.15-0.95) and C random features, in
// double, drawn from torch's generator in that order; no cameras or background yet.
inline Scene RandomGaussians(int batch, int count, int channels, int width, int height) {
  const auto f64 = torch::kFloat64;
  Scene s;
  s.settings.width = width;
  s.settings.height = height;
  s.means = (torch::rand({batch, count, 3}, f64) - 0.5) * 0.6;
  s.quats = torch::randn({batch, count, 4}, f64);
  s.scales = 0.004 + 0.03 * torch::rand({batch, count, 3}, f64);
  s.opacities = 0.15 + 0.8 * torch::rand({batch, count}, f64);
  s.features = torch::rand({batch, count, channels}, f64);
  return s;
}

inline splat::RenderOutput Render(const Scene& s) {
  return splat::RenderGaussians(s.means, s.quats, s.scales, s.opacities, s.features,
                                s.world_from_cam, s.k_norm, s.background, s.settings);
}

// Indices into Scene::Inputs() and their names.
inline const char* kNames[] = {"means",    "quats",          "scales", "opacities",
                               "features", "world_from_cam", "k_norm", "background"};
inline const int kDifferentiable[] = {0, 1, 2, 3, 4, 7};

// A scalar loss touching every output with fixed random weights, made on the CPU in the scene's
// dtype and moved to the outputs' device.
struct Loss {
  torch::Tensor wf, wa, wd;
  Loss(const Scene& s, uint32_t seed) {
    torch::manual_seed(seed);
    const int64_t b = s.means.size(0), c = s.features.size(2);
    const int64_t h = s.settings.height, w = s.settings.width;
    const auto opts = torch::TensorOptions().dtype(s.means.dtype());
    wf = torch::randn({b, h, w, c}, opts);
    wa = torch::randn({b, h, w}, opts);
    wd = torch::randn({b, h, w}, opts) * 0.3;
  }
  torch::Tensor operator()(const torch::Tensor& f, const torch::Tensor& a,
                           const torch::Tensor& d) const {
    return (f * wf.to(f.options())).sum() + (a * wa.to(a.options())).sum() +
           (d * wd.to(d.options())).sum();
  }
  torch::Tensor operator()(const splat::RenderOutput& o) const {
    return (*this)(o.features, o.alpha, o.depth);
  }
};

}  // namespace gh::test
