// Tests of the CPU splatting kernels against calculus and the dense reference renderer: finite
// differences for every input (in double), the fast renderer's outputs and gradients against the
// reference's, in double and in float. Culling, thresholds, batching, threads and errors:
// render_cases_test.cpp.
#include "splat/render.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "splat/random_scene.h"

namespace gh {
namespace {

using test::FastGradients;
using test::kDifferentiable;
using test::kNames;
using test::Loss;
using test::MaxAbs;
using test::RandomScene;
using test::ReferenceGradients;
using test::ReferenceRender;
using test::Render;
using test::Scene;

TEST(SplatRender, GradientsMatchFiniteDifferencesForEveryInput) {
  // Double precision end to end, so a central difference with h = 1e-6 is accurate to ~1e-8 and
  // threshold crossings inside +-h are improbable. Every entry of every input is checked.
  Scene scene = RandomScene(7, 2, 14, 3, 29, 22);
  const Loss loss(scene, 99);
  const std::vector<torch::Tensor> analytic = FastGradients(scene, loss);
  const double h = 1e-6;
  for (size_t k = 0; k < std::size(kDifferentiable); ++k) {
    const int input = kDifferentiable[k];
    torch::Tensor& x = *scene.Inputs()[input];
    torch::Tensor flat = x.view({-1});
    const torch::Tensor g = analytic[k].reshape({-1});
    std::vector<double> fds(flat.numel());
    for (int64_t j = 0; j < flat.numel(); ++j) {
      const double x0 = flat[j].item<double>();
      flat[j] = x0 + h;
      splat::RenderOutput plus = Render(scene);
      const double lp = loss(plus.features, plus.alpha, plus.depth).item<double>();
      flat[j] = x0 - h;
      splat::RenderOutput minus = Render(scene);
      const double lm = loss(minus.features, minus.alpha, minus.depth).item<double>();
      flat[j] = x0;
      fds[j] = (lp - lm) / (2 * h);
    }
    const double max_grad = MaxAbs(g);
    double max_error = 0;
    int checked_nonzero = 0;
    for (int64_t j = 0; j < flat.numel(); ++j) {
      const double an = g[j].item<double>();
      // Relative error, with an absolute floor far above the rounding noise of the difference.
      max_error = std::max(max_error, std::abs(fds[j] - an) / (1e-5 * max_grad + std::abs(fds[j])));
      checked_nonzero += std::abs(an) > 1e-6 * max_grad;
    }
    EXPECT_LT(max_error, 1e-4) << kNames[input];
    // The check means something only when the gradients are not all zero.
    EXPECT_GT(max_grad, 1e-3) << kNames[input];
    EXPECT_GT(checked_nonzero, flat.numel() / 2) << kNames[input];
  }
}

// The fast renderer's outputs of a double scene against the dense reference renderer's.
void ExpectOutputsMatchReference(const Scene& scene, uint32_t seed) {
  const splat::RenderOutput fast = Render(scene);
  const test::ReferenceOutput ref =
      ReferenceRender(scene.means, scene.quats, scene.scales, scene.opacities, scene.features,
                      scene.world_from_cam, scene.k_norm, scene.background, scene.settings);
  EXPECT_LT(MaxAbs(fast.features - ref.features), 1e-10) << seed;
  EXPECT_LT(MaxAbs(fast.alpha - ref.alpha), 1e-10) << seed;
  EXPECT_LT(MaxAbs(fast.depth - ref.depth), 1e-9) << seed;
  EXPECT_GT(ref.alpha.max().item<double>(), 0.9) << seed;  // the scene covers something
}

// The analytic gradients of the loss of seed `loss_seed` against the reference's (autograd); with
// `nonzero`, every one must also be far from zero.
void ExpectGradientsMatchReference(const Scene& scene, uint32_t loss_seed, bool nonzero) {
  const Loss loss(scene, loss_seed);
  const auto g_fast = FastGradients(scene, loss);
  const auto g_ref = ReferenceGradients(scene, loss);
  for (size_t k = 0; k < g_fast.size(); ++k) {
    const double scale = MaxAbs(g_ref[k]);
    if (nonzero) {
      EXPECT_GT(scale, 1e-3) << kNames[kDifferentiable[k]];
    }
    EXPECT_LT(MaxAbs(g_fast[k] - g_ref[k]), 1e-8 * (1 + scale)) << kNames[kDifferentiable[k]];
  }
}

TEST(SplatRender, FastMatchesReferenceInDouble) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    const Scene scene = RandomScene(seed, 2, 60, 4, 37, 27);
    ExpectOutputsMatchReference(scene, seed);
    ExpectGradientsMatchReference(scene, seed + 100, /*nonzero=*/true);
  }
}

TEST(SplatRender, LargeElongatedGaussiansMatchReference) {
  // Splats of 1-20 px across many 8x8 tiles, thin and rotated: the tile binning and the rows a
  // Gaussian reaches in each tile follow its ellipse, not its bounding box; nothing may be lost.
  for (uint32_t seed : {5u, 6u}) {
    Scene scene = RandomScene(seed, 1, 40, 3, 70, 53);
    torch::manual_seed(seed);
    scene.scales = scene.scales * torch::tensor({12.0, 1.0, 4.0}, torch::kFloat64) *
                   (0.5 + torch::rand({1, 40, 1}, torch::kFloat64));
    ExpectOutputsMatchReference(scene, seed);
    ExpectGradientsMatchReference(scene, seed + 200, /*nonzero=*/false);
  }
}

TEST(SplatRender, FloatKernelMatchesDoubleReference) {
  const Scene scene64 = RandomScene(11, 2, 200, 3, 64, 48);
  const Scene scene32 = scene64.To(torch::kFloat32);
  const splat::RenderOutput fast = Render(scene32);
  ASSERT_EQ(fast.features.scalar_type(), torch::kFloat32);
  const test::ReferenceOutput ref = ReferenceRender(
      scene64.means, scene64.quats, scene64.scales, scene64.opacities, scene64.features,
      scene64.world_from_cam, scene64.k_norm, scene64.background, scene64.settings);
  // Float rounding can flip a 1/255 threshold: a pixel may then differ by ~alpha T / 255, rarely.
  const torch::Tensor diff = (fast.features.to(torch::kFloat64) - ref.features).abs();
  EXPECT_LT(diff.mean().item<double>(), 1e-5);
  EXPECT_LT(diff.max().item<double>(), 1e-2);
  EXPECT_LT((fast.alpha.to(torch::kFloat64) - ref.alpha).abs().mean().item<double>(), 1e-5);

  const Loss loss(scene64, 5);
  const auto g32 = FastGradients(scene32, loss);
  const auto g64 = ReferenceGradients(scene64, loss);
  for (size_t k = 0; k < g32.size(); ++k) {
    const torch::Tensor d = (g32[k].to(torch::kFloat64) - g64[k]);
    const double rel = d.norm().item<double>() / g64[k].norm().item<double>();
    EXPECT_LT(rel, 1e-3) << kNames[kDifferentiable[k]];
  }
}

}  // namespace
}  // namespace gh
