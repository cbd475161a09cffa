// The CUDA splatting kernels against the CPU kernels (the tested reference): forward images,
// alpha, depth and every gradient on random scenes, in double (tight: both use exact exp) and in
// float (the training precision), finite differences on the GPU, batching, channel counts and
// culling. Skipped, with the reason, without a CUDA build or device.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <random>

#include "cuda_skip.h"
#include "splat/render.h"
#include "splat/scene.h"

namespace gh {
namespace {

using test::kDifferentiable;
using test::kNames;
using test::Loss;
using test::Render;
using test::Scene;

// B images of N random Gaussians around the origin (0.5-4 px), each seen by its own camera 2.7
// units away looking at the origin, C channels; double on the CPU.
Scene RandomScene(uint32_t seed, int batch, int count, int channels, int width, int height) {
  torch::manual_seed(seed);
  const auto f64 = torch::kFloat64;
  Scene s = test::RandomGaussians(batch, count, channels, width, height);
  std::vector<torch::Tensor> cams, ks;
  for (int b = 0; b < batch; ++b) {
    // A random rotation (QR of a Gaussian matrix, sign-fixed), camera centre -2.7 * its z axis.
    torch::Tensor q = std::get<0>(torch::linalg_qr(torch::randn({3, 3}, f64)));
    if (torch::det(q).item<double>() < 0) q.select(1, 0).neg_();
    torch::Tensor m = torch::eye(4, f64);
    m.slice(0, 0, 3).slice(1, 0, 3).copy_(q);
    m.slice(0, 0, 3).select(1, 3).copy_(-2.7 * q.select(1, 2));
    cams.push_back(m);
    ks.push_back(
        torch::tensor({2.13, 0.0, 0.5 + 0.02 * b, 0.0, 2.13 * width / height, 0.47, 0.0, 0.0, 1.0},
                      f64)
            .view({3, 3}));
  }
  s.world_from_cam = torch::stack(cams);
  s.k_norm = torch::stack(ks);
  s.background = torch::rand({batch, channels}, f64);
  return s;
}

// Forward outputs and the gradients of the inputs in kDifferentiable, all back on the CPU.
struct Result {
  torch::Tensor features, alpha, depth;
  std::vector<torch::Tensor> grads;
};

Result RenderAndBackward(Scene s, const Loss& loss) {
  for (int i : kDifferentiable) *s.Inputs()[i] = s.Inputs()[i]->detach().requires_grad_(true);
  const splat::RenderOutput out = Render(s);
  loss(out).backward();
  Result r{out.features.detach().cpu().to(torch::kFloat64),
           out.alpha.detach().cpu().to(torch::kFloat64),
           out.depth.detach().cpu().to(torch::kFloat64),
           {}};
  for (int i : kDifferentiable) r.grads.push_back(s.Inputs()[i]->grad().cpu().to(torch::kFloat64));
  return r;
}

double MaxAbs(const torch::Tensor& t) { return t.numel() ? t.abs().max().item<double>() : 0.0; }

// Every output and gradient of `gpu` within rel * (largest magnitude of the CPU's) + abs.
void ExpectClose(const Result& cpu, const Result& gpu, double rel, const std::string& what) {
  EXPECT_LE(MaxAbs(gpu.features - cpu.features), rel * MaxAbs(cpu.features) + 1e-12) << what;
  EXPECT_LE(MaxAbs(gpu.alpha - cpu.alpha), rel + 1e-12) << what;
  EXPECT_LE(MaxAbs(gpu.depth - cpu.depth), rel * MaxAbs(cpu.depth) + 1e-12) << what;
  for (size_t k = 0; k < cpu.grads.size(); ++k) {
    const double scale = MaxAbs(cpu.grads[k]);
    EXPECT_GT(scale, 0.0) << what << " " << kNames[kDifferentiable[k]];
    EXPECT_LE(MaxAbs(gpu.grads[k] - cpu.grads[k]), rel * scale + 1e-12)
        << what << " " << kNames[kDifferentiable[k]];
  }
}

const torch::TensorOptions kCuda64 = torch::dtype(torch::kFloat64).device(torch::kCUDA);
const torch::TensorOptions kCuda32 = torch::dtype(torch::kFloat32).device(torch::kCUDA);

TEST(CudaSplatRender, MatchesCpuInDoubleOnRandomScenes) {
  GH_REQUIRE_CUDA();
  // Both sides use exact exp in double: outputs and gradients agree to rounding (the GPU sums the
  // gradients in another order). Sizes not multiples of the tiles; 3, 8 and 20 channels (the
  // register bounds 4, 8 and 32 of the compositing kernels).
  struct Case {
    uint32_t seed;
    int batch, count, channels, width, height;
  };
  for (const Case& c :
       {Case{1, 2, 400, 3, 61, 47}, Case{2, 3, 900, 8, 80, 64}, Case{3, 1, 300, 20, 33, 70}}) {
    const Scene cpu = RandomScene(c.seed, c.batch, c.count, c.channels, c.width, c.height);
    const Loss loss(cpu, c.seed + 100);
    ExpectClose(RenderAndBackward(cpu, loss), RenderAndBackward(cpu.To(kCuda64), loss), 1e-9,
                "seed " + std::to_string(c.seed));
  }
}

TEST(CudaSplatRender, MatchesCpuInFloat) {
  GH_REQUIRE_CUDA();
  // float32: the CPU's polynomial exp and the GPU's __expf differ by ~1e-7 relative, so a
  // Gaussian right at the 1/255 cut or the 1e-4 transmittance stop can be kept on one side only
  // (a step of ~1/255 at that pixel). Bound: max error 1e-2, mean error below 1e-5 per value.
  const Scene scene = RandomScene(11, 2, 3000, 3, 128, 128);
  const Loss loss(scene, 5);
  const Result cpu = RenderAndBackward(scene.To(torch::kFloat32), loss);
  const Result gpu = RenderAndBackward(scene.To(kCuda32), loss);
  EXPECT_LT(MaxAbs(gpu.features - cpu.features), 1e-2);
  EXPECT_LT((gpu.features - cpu.features).abs().mean().item<double>(), 1e-5);
  EXPECT_LT((gpu.alpha - cpu.alpha).abs().mean().item<double>(), 1e-5);
  EXPECT_LT((gpu.depth - cpu.depth).abs().mean().item<double>(), 1e-4);
  for (size_t k = 0; k < cpu.grads.size(); ++k) {
    // Relative error of the whole gradient (Frobenius norms).
    const double rel =
        (gpu.grads[k] - cpu.grads[k]).norm().item<double>() / cpu.grads[k].norm().item<double>();
    EXPECT_LT(rel, 1e-3) << kNames[kDifferentiable[k]];
  }
}

TEST(CudaSplatRender, GradientsMatchFiniteDifferencesOnTheGpu) {
  GH_REQUIRE_CUDA();
  // The CPU test's check, on the GPU in double: central differences (h = 1e-6) of every entry.
  Scene scene = RandomScene(7, 2, 14, 3, 29, 22).To(kCuda64);
  const Loss loss(scene, 99);
  const Result analytic = RenderAndBackward(scene, loss);
  const double h = 1e-6;
  for (size_t k = 0; k < std::size(kDifferentiable); ++k) {
    torch::Tensor flat = scene.Inputs()[kDifferentiable[k]]->view({-1});
    const torch::Tensor g = analytic.grads[k].reshape({-1});
    const double max_grad = MaxAbs(g);
    double max_error = 0;
    for (int64_t j = 0; j < flat.numel(); ++j) {
      const double x0 = flat[j].item<double>();
      flat[j] = x0 + h;
      const double lp = loss(Render(scene)).item<double>();
      flat[j] = x0 - h;
      const double lm = loss(Render(scene)).item<double>();
      flat[j] = x0;
      const double fd = (lp - lm) / (2 * h);
      max_error = std::max(max_error,
                           std::abs(fd - g[j].item<double>()) / (1e-5 * max_grad + std::abs(fd)));
    }
    EXPECT_LT(max_error, 1e-4) << kNames[kDifferentiable[k]];
    EXPECT_GT(max_grad, 1e-3) << kNames[kDifferentiable[k]];
  }
}

TEST(CudaSplatRender, BatchedEqualsOneByOne) {
  GH_REQUIRE_CUDA();
  const Scene scene = RandomScene(31, 3, 500, 5, 48, 40).To(kCuda64);
  const Loss loss(scene, 8);
  const Result batched = RenderAndBackward(scene, loss);
  for (int64_t b = 0; b < 3; ++b) {
    Scene one = scene;
    for (torch::Tensor* t : one.Inputs()) *t = t->slice(0, b, b + 1).contiguous();
    Loss one_loss = loss;
    one_loss.wf = loss.wf.slice(0, b, b + 1);
    one_loss.wa = loss.wa.slice(0, b, b + 1);
    one_loss.wd = loss.wd.slice(0, b, b + 1);
    const Result single = RenderAndBackward(one, one_loss);
    // The forward pass is per pixel in a fixed order: exactly equal.
    EXPECT_EQ(MaxAbs(single.features - batched.features.slice(0, b, b + 1)), 0.0);
    EXPECT_EQ(MaxAbs(single.alpha - batched.alpha.slice(0, b, b + 1)), 0.0);
    EXPECT_EQ(MaxAbs(single.depth - batched.depth.slice(0, b, b + 1)), 0.0);
    // Gradients are summed atomically (any order): equal to rounding.
    for (size_t k = 0; k < single.grads.size(); ++k) {
      const torch::Tensor part = batched.grads[k].slice(0, b, b + 1);
      EXPECT_LE(MaxAbs(single.grads[k] - part), 1e-10 * MaxAbs(part) + 1e-14)
          << kNames[kDifferentiable[k]];
    }
  }
}

TEST(CudaSplatRender, CulledGaussiansAndTheirGradientsAsOnTheCpu) {
  GH_REQUIRE_CUDA();
  // Behind the camera, beyond the far plane, transparent, non-finite: drawn by neither device,
  // zero gradients on both.
  Scene scene = RandomScene(21, 1, 60, 3, 40, 40);
  auto means = scene.means.accessor<double, 3>();
  const torch::Tensor wfc = scene.world_from_cam[0];
  for (int c = 0; c < 3; ++c) {
    means[0][0][c] = wfc[c][3].item<double>() - wfc[c][2].item<double>();  // behind the camera
    means[0][1][c] = wfc[c][3].item<double>() + 200.0 * wfc[c][2].item<double>();  // too far
  }
  scene.opacities[0][2] = 1e-3;
  scene.scales[0][3][1] = std::numeric_limits<double>::quiet_NaN();
  scene.quats[0][4][0] = std::numeric_limits<double>::infinity();
  const Loss loss(scene, 3);
  const Result cpu = RenderAndBackward(scene, loss);
  const Result gpu = RenderAndBackward(scene.To(kCuda64), loss);
  ExpectClose(cpu, gpu, 1e-9, "culling");
  for (size_t k = 0; k < gpu.grads.size(); ++k) {
    EXPECT_EQ(MaxAbs(gpu.grads[k][0].slice(0, 0, 5).nan_to_num()), 0.0)
        << kNames[kDifferentiable[k]];
  }
}

TEST(CudaSplatRender, InputsOnAnotherDeviceThanMeansAreRefused) {
  GH_REQUIRE_CUDA();
  const Scene cpu = RandomScene(5, 1, 10, 3, 16, 16);
  Scene mixed = cpu.To(kCuda64);
  mixed.background = cpu.background;
  try {
    Render(mixed);
    ADD_FAILURE() << "no error for a CPU background with CUDA means";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("'background' is on cpu"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gh
