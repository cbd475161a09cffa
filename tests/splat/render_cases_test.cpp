// Tests of the CPU splatting kernels' edge cases: culling (behind the camera, outside the image,
// non-finite Gaussians), the alpha and depth thresholds, batching, thread counts, bad inputs and
// non-contiguous inputs. Calculus and the reference renderer: render_test.cpp.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>

#include "base/error.h"
#include "splat/kernel.h"
#include "splat/random_scene.h"
#include "splat/render.h"

namespace gh {
namespace {

using test::FastGradients;
using test::Intrinsics;
using test::kDifferentiable;
using test::kNames;
using test::Loss;
using test::MaxAbs;
using test::RandomScene;
using test::ReferenceRender;
using test::Render;
using test::Scene;

TEST(SplatRender, BehindCameraOrOutsideImageContributesNothing) {
  Scene scene = RandomScene(21, 1, 30, 3, 32, 32);
  const splat::RenderOutput before = Render(scene);
  // Extra Gaussians: one behind the camera, one beside the image, one in front of the near plane,
  // one beyond the far plane; large and opaque so that any leak would show.
  const torch::Tensor wfc = scene.world_from_cam[0];
  const torch::Tensor centre = wfc.index({torch::indexing::Slice(0, 3), 3});
  const torch::Tensor forward = wfc.index({torch::indexing::Slice(0, 3), 2});
  const torch::Tensor right = wfc.index({torch::indexing::Slice(0, 3), 0});
  const torch::Tensor extra_means = torch::stack({centre - 0.5 * forward,                // behind
                                                  centre + 2.7 * forward + 3.0 * right,  // beside
                                                  centre + 0.005 * forward,    // before near
                                                  centre + 200.0 * forward});  // beyond far
  Scene more = scene;
  more.means = torch::cat({scene.means, extra_means.unsqueeze(0)}, 1);
  more.quats = torch::cat(
      {scene.quats, torch::tensor({1.0, 0.0, 0.0, 0.0}, torch::kFloat64).expand({1, 4, 4})}, 1);
  more.scales = torch::cat({scene.scales, torch::full({1, 4, 3}, 0.05, torch::kFloat64)}, 1);
  more.opacities = torch::cat({scene.opacities, torch::full({1, 4}, 0.9, torch::kFloat64)}, 1);
  more.features = torch::cat({scene.features, torch::full({1, 4, 3}, 5.0, torch::kFloat64)}, 1);
  const splat::RenderOutput after = Render(more);
  EXPECT_EQ(MaxAbs(after.features - before.features), 0.0);
  EXPECT_EQ(MaxAbs(after.alpha - before.alpha), 0.0);
  EXPECT_EQ(MaxAbs(after.depth - before.depth), 0.0);
  const Loss loss(more, 3);
  const auto grads = FastGradients(more, loss);
  for (size_t k = 0; k < grads.size() - 1; ++k) {  // the last input, background, is per image
    const torch::Tensor extra = grads[k].slice(1, 30);
    EXPECT_EQ(MaxAbs(extra), 0.0) << kNames[kDifferentiable[k]];
    EXPECT_GT(MaxAbs(grads[k].slice(1, 0, 30)), 0.0) << kNames[kDifferentiable[k]];
  }
  // The same Gaussian just inside the image does show: the test scene can see it.
  Scene inside = scene;
  inside.means = (centre + 2.7 * forward).view({1, 1, 3});
  inside.quats = torch::tensor({1.0, 0.0, 0.0, 0.0}, torch::kFloat64).view({1, 1, 4});
  inside.scales = torch::full({1, 1, 3}, 0.05, torch::kFloat64);
  inside.opacities = torch::full({1, 1}, 0.9, torch::kFloat64);
  inside.features = torch::full({1, 1, 3}, 5.0, torch::kFloat64);
  EXPECT_GT(Render(inside).alpha.max().item<double>(), 0.5);
}

TEST(SplatRender, NonFiniteGaussiansAreCulled) {
  // The raster kernel is compiled assuming finite math; the projection must drop a Gaussian with a
  // NaN or infinite mean, quaternion, scale or opacity, in float (training) and double alike.
  for (const torch::ScalarType dtype : {torch::kFloat32, torch::kFloat64}) {
    const Scene scene = RandomScene(71, 1, 30, 3, 32, 32).To(dtype);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    // Four Gaussians at the scene centre, large and opaque: visible if their bad value were
    // ignored.
    const int extra = 4;
    Scene more = scene;
    const auto opts = scene.means.options();
    torch::Tensor means = torch::zeros({1, extra, 3}, opts);
    torch::Tensor quats = torch::tensor({1.0, 0.0, 0.0, 0.0}, opts).expand({1, extra, 4}).clone();
    torch::Tensor scales = torch::full({1, extra, 3}, 0.05, opts);
    torch::Tensor opacities = torch::full({1, extra}, 0.9, opts);
    means[0][0][1] = nan;
    quats[0][1][2] = nan;
    scales[0][2][0] = inf;
    opacities[0][3] = nan;
    more.means = torch::cat({scene.means, means}, 1);
    more.quats = torch::cat({scene.quats, quats}, 1);
    more.scales = torch::cat({scene.scales, scales}, 1);
    more.opacities = torch::cat({scene.opacities, opacities}, 1);
    more.features = torch::cat({scene.features, torch::full({1, extra, 3}, 5.0, opts)}, 1);
    const splat::RenderOutput before = Render(scene), after = Render(more);
    EXPECT_TRUE(torch::isfinite(after.features).all().item<bool>()) << dtype;
    EXPECT_TRUE(torch::isfinite(after.alpha).all().item<bool>()) << dtype;
    EXPECT_TRUE(torch::isfinite(after.depth).all().item<bool>()) << dtype;
    EXPECT_EQ(MaxAbs(after.features - before.features), 0.0) << dtype;
    EXPECT_EQ(MaxAbs(after.alpha - before.alpha), 0.0) << dtype;
    EXPECT_EQ(MaxAbs(after.depth - before.depth), 0.0) << dtype;
    // The centre Gaussians would be seen with finite values: the test scene can see them.
    Scene finite = more;
    finite.means = torch::cat({scene.means, torch::zeros({1, extra, 3}, opts)}, 1);
    finite.quats = torch::cat(
        {scene.quats, torch::tensor({1.0, 0.0, 0.0, 0.0}, opts).expand({1, extra, 4})}, 1);
    finite.scales = torch::cat({scene.scales, torch::full({1, extra, 3}, 0.05, opts)}, 1);
    finite.opacities = torch::cat({scene.opacities, torch::full({1, extra}, 0.9, opts)}, 1);
    EXPECT_GT(MaxAbs(Render(finite).features - before.features), 0.5) << dtype;
    // Gradients: the other Gaussians get exactly what they get without the bad ones, and nothing
    // is NaN anywhere (the culled ones get zero).
    const Loss loss(more, 13);
    Loss scene_loss = loss;
    const auto g_more = FastGradients(more, loss);
    const auto g_scene = FastGradients(scene, scene_loss);
    for (size_t k = 0; k < g_more.size(); ++k) {
      const char* name = kNames[kDifferentiable[k]];
      EXPECT_TRUE(torch::isfinite(g_more[k]).all().item<bool>()) << name << " " << dtype;
      if (kDifferentiable[k] == 7) {  // background, per image
        EXPECT_EQ(MaxAbs(g_more[k] - g_scene[k]), 0.0) << name << " " << dtype;
        continue;
      }
      EXPECT_EQ(MaxAbs(g_more[k].slice(1, 0, 30) - g_scene[k]), 0.0) << name << " " << dtype;
      EXPECT_EQ(MaxAbs(g_more[k].slice(1, 30)), 0.0) << name << " " << dtype;
      EXPECT_GT(MaxAbs(g_scene[k]), 0.0) << name << " " << dtype;
    }
  }
}

// One camera on the -z side looking along +z, pixel-sized Gaussians on the axis.
Scene AxisScene(int count, double opacity, int size) {
  Scene s;
  s.settings.width = s.settings.height = size;
  const auto f64 = torch::kFloat64;
  s.world_from_cam = torch::eye(4, f64).unsqueeze(0);
  // The principal point on the centre of pixel (size/2, size/2): there sigma = 0, alpha = opacity.
  const double c = (size / 2 + 0.5) / size;
  s.k_norm = Intrinsics(2.0, c, c, 1.0).unsqueeze(0);
  s.means = torch::zeros({1, count, 3}, f64);
  for (int i = 0; i < count; ++i) s.means[0][i][2] = 2.0 + 0.1 * i;
  s.quats = torch::tensor({1.0, 0.0, 0.0, 0.0}, f64).expand({1, count, 4}).clone();
  s.scales = torch::full({1, count, 3}, 0.05, f64);
  s.opacities = torch::full({1, count}, opacity, f64);
  s.features = torch::rand({1, count, 2}, f64);
  s.background = torch::tensor({0.25, 0.75}, f64).view({1, 2});
  return s;
}

TEST(SplatRender, AlphaAndDepthAtTheThresholds) {
  const int size = 16, centre = size / 2;
  {
    // Stacked Gaussians of opacity 0.5 (at the centre pixel nearly 0.5): compositing stops before
    // T falls to 1e-4, after 13 of them.
    Scene s = AxisScene(20, 0.5, size);
    const splat::RenderOutput out = Render(s);
    const test::ReferenceOutput ref =
        ReferenceRender(s.means, s.quats, s.scales, s.opacities, s.features, s.world_from_cam,
                        s.k_norm, s.background, s.settings);
    const double alpha = out.alpha[0][centre][centre].item<double>();
    EXPECT_NEAR(alpha, ref.alpha[0][centre][centre].item<double>(), 1e-12);
    // Recompute by hand: the same alpha for all, T_k = (1-a)^k, stop when it would reach 1e-4.
    Scene one = AxisScene(1, 0.5, size);
    const double a = Render(one).alpha[0][centre][centre].item<double>();
    int used = 0;
    double t = 1, depth = 0;
    while (t * (1 - a) > splat::kSplatMinTransmittance && used < 20) {
      depth += a * t * (2.0 + 0.1 * used);
      t *= 1 - a;
      ++used;
    }
    EXPECT_EQ(used, 13);
    EXPECT_NEAR(alpha, 1 - t, 1e-12);
    EXPECT_GT(1 - alpha, splat::kSplatMinTransmittance);
    EXPECT_NEAR(out.depth[0][centre][centre].item<double>(), depth / (1 - t), 1e-12);
    // Depth is an expectation over the visible Gaussians: between the first and the 13th.
    EXPECT_GT(out.depth[0][centre][centre].item<double>(), 2.0);
    EXPECT_LT(out.depth[0][centre][centre].item<double>(), 2.0 + 0.1 * 12);
  }
  {
    // Opacity 0.999: alpha clamps at 0.99 and the opacity gets no gradient from that pixel.
    Scene s = AxisScene(1, 0.999, size);
    s.scales = torch::full({1, 1, 3}, 0.2, torch::kFloat64);  // flat top over the centre pixels
    s.opacities.requires_grad_(true);
    const splat::RenderOutput out = Render(s);
    EXPECT_DOUBLE_EQ(out.alpha[0][centre][centre].item<double>(), splat::kSplatMaxAlpha);
    out.alpha[0][centre][centre].backward();
    EXPECT_EQ(s.opacities.grad()[0][0].item<double>(), 0.0);
  }
  {
    // Opacity below 1/255: culled, nothing drawn, the background shows, depth is 0.
    Scene s = AxisScene(3, 0.99 / 255.0, size);
    const splat::RenderOutput out = Render(s);
    EXPECT_EQ(MaxAbs(out.alpha), 0.0);
    EXPECT_EQ(MaxAbs(out.depth), 0.0);
    EXPECT_EQ(MaxAbs(out.features - s.background.view({1, 1, 1, 2})), 0.0);
  }
  {
    // Far from its centre a Gaussian falls below alpha 1/255 and stops contributing exactly there.
    Scene s = AxisScene(1, 0.8, size);
    const splat::RenderOutput out = Render(s);
    const torch::Tensor a = out.alpha[0];
    const torch::Tensor drawn = a > 0;
    EXPECT_GE(a.masked_select(drawn).min().item<double>(), splat::kSplatMinAlpha * (1 - 1e-12));
    EXPECT_GT((a == 0).sum().item<int64_t>(), 0);
    // Depth is the Gaussian's depth wherever it is drawn, 0 elsewhere.
    EXPECT_LT(MaxAbs(out.depth.masked_select(drawn.unsqueeze(0)) - 2.0), 1e-12);
    EXPECT_EQ(MaxAbs(out.depth.masked_select(~drawn.unsqueeze(0))), 0.0);
  }
}

TEST(SplatRender, BatchedEqualsOneByOne) {
  Scene scene = RandomScene(31, 3, 50, 5, 24, 40);
  const Loss loss(scene, 8);
  const splat::RenderOutput batched = Render(scene);
  const auto g_batched = FastGradients(scene, loss);
  for (int64_t b = 0; b < 3; ++b) {
    Scene one = scene;
    for (torch::Tensor* t : one.Inputs()) *t = t->slice(0, b, b + 1).contiguous();
    const splat::RenderOutput single = Render(one);
    EXPECT_EQ(MaxAbs(single.features - batched.features.slice(0, b, b + 1)), 0.0);
    EXPECT_EQ(MaxAbs(single.alpha - batched.alpha.slice(0, b, b + 1)), 0.0);
    EXPECT_EQ(MaxAbs(single.depth - batched.depth.slice(0, b, b + 1)), 0.0);
    Loss one_loss = loss;
    one_loss.wf = loss.wf.slice(0, b, b + 1);
    one_loss.wa = loss.wa.slice(0, b, b + 1);
    one_loss.wd = loss.wd.slice(0, b, b + 1);
    const auto g_one = FastGradients(one, one_loss);
    for (size_t k = 0; k < g_one.size(); ++k) {
      EXPECT_LT(MaxAbs(g_one[k] - g_batched[k].slice(0, b, b + 1)), 1e-12)
          << kNames[kDifferentiable[k]];
    }
  }
}

TEST(SplatRender, ThreadCountDoesNotChangeTheResult) {
  const Scene scene = RandomScene(41, 2, 300, 3, 64, 64).To(torch::kFloat32);
  const Loss loss(scene, 1);
  const int saved = at::get_num_threads();
  at::set_num_threads(1);
  const splat::RenderOutput one = Render(scene);
  const auto g_one = FastGradients(scene, loss);
  // Three threads too: the tile lists are then put together from three per-thread parts.
  for (const int threads : {2, 3}) {
    at::set_num_threads(threads);
    const splat::RenderOutput many = Render(scene);
    const auto g_many = FastGradients(scene, loss);
    // The forward pass is deterministic per tile; the backward sums thread buffers in another
    // order.
    EXPECT_EQ(MaxAbs(one.features - many.features), 0.0) << threads << " threads";
    EXPECT_EQ(MaxAbs(one.alpha - many.alpha), 0.0) << threads << " threads";
    EXPECT_EQ(MaxAbs(one.depth - many.depth), 0.0) << threads << " threads";
    for (size_t k = 0; k < g_one.size(); ++k) {
      EXPECT_LT(MaxAbs(g_one[k] - g_many[k]), 1e-4 * (1 + MaxAbs(g_one[k])))
          << kNames[kDifferentiable[k]] << ", " << threads << " threads";
    }
    // On a given number of threads the gradients are bit-identical from call to call: which
    // thread sums which tile rows does not depend on timing, so training runs are reproducible.
    for (int repeat = 0; repeat < 4; ++repeat) {
      const auto g_again = FastGradients(scene, loss);
      for (size_t k = 0; k < g_many.size(); ++k) {
        EXPECT_TRUE(torch::equal(g_again[k], g_many[k]))
            << kNames[kDifferentiable[k]] << ", " << threads << " threads, repeat " << repeat;
      }
    }
  }
  at::set_num_threads(saved);
}

TEST(SplatRender, TileListsDoNotDependOnTheThreadCount) {
  // Each thread bins a share of the Gaussians; the lists are put together per tile from all the
  // shares and must come out the same, in depth order, whatever the number of threads.
  const Scene scene = RandomScene(43, 3, 500, 2, 61, 47).To(torch::kFloat32);
  splat::Inputs in;
  in.means = scene.means;
  in.quats = scene.quats;
  in.scales = scene.scales;
  in.opacities = scene.opacities;
  in.features = scene.features;
  in.world_from_cam = scene.world_from_cam;
  in.k_norm = scene.k_norm;
  in.background = scene.background;
  const int saved = at::get_num_threads();
  at::set_num_threads(1);
  const splat::ForwardState one = splat::Forward(in, scene.settings).state;
  ASSERT_GT(one.tile_lists.size(0), 1000);
  for (const int threads : {2, 3, 5}) {
    at::set_num_threads(threads);
    const splat::ForwardState many = splat::Forward(in, scene.settings).state;
    EXPECT_TRUE(torch::equal(one.compact_ids, many.compact_ids)) << threads << " threads";
    EXPECT_TRUE(torch::equal(one.tile_offsets, many.tile_offsets)) << threads << " threads";
    EXPECT_TRUE(torch::equal(one.tile_lists, many.tile_lists)) << threads << " threads";
    EXPECT_TRUE(torch::equal(one.tile_rows, many.tile_rows)) << threads << " threads";
    EXPECT_TRUE(torch::equal(one.last_contributor, many.last_contributor)) << threads << " threads";
  }
  at::set_num_threads(saved);
}

TEST(SplatRender, RejectsBadInputsWithClearErrors) {
  Scene s = RandomScene(51, 1, 5, 3, 16, 16).To(torch::kFloat32);
  auto expect_error = [&](const Scene& bad, const std::string& needle) {
    try {
      Render(bad);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  Scene wrong_shape = s;
  wrong_shape.scales = s.scales.slice(2, 0, 2);
  expect_error(wrong_shape, "'scales' has shape");
  Scene wrong_dtype = s;
  wrong_dtype.opacities = s.opacities.to(torch::kFloat64);
  expect_error(wrong_dtype, "'opacities' has dtype");
  Scene wrong_bg = s;
  wrong_bg.background = torch::zeros({1, 4});
  expect_error(wrong_bg, "'background' has shape");
  // A tensor on another device than 'means' (a CUDA one where CUDA exists; else the meta device).
  Scene off_cpu = s;
  off_cpu.features =
      torch::cuda::is_available()
          ? s.features.cuda()
          : torch::empty(s.features.sizes(), s.features.options().device(torch::kMeta));
  expect_error(off_cpu, "but 'means' is on cpu");
  Scene all_meta = s;
  for (torch::Tensor* t :
       {&all_meta.means, &all_meta.quats, &all_meta.scales, &all_meta.opacities, &all_meta.features,
        &all_meta.world_from_cam, &all_meta.k_norm, &all_meta.background}) {
    *t = torch::empty(t->sizes(), t->options().device(torch::kMeta));
  }
  expect_error(all_meta, "run on the CPU or on CUDA devices");
  Scene bad_settings = s;
  bad_settings.settings.width = 0;
  EXPECT_THROW(Render(bad_settings), OptionError);
}

TEST(SplatRender, NonContiguousInputsAndManyChannels) {
  // Inputs that are views (transposed storage) and 7 feature channels give the same result.
  const Scene scene = RandomScene(61, 2, 40, 7, 20, 20);
  Scene strided = scene;
  strided.means = scene.means.transpose(1, 2).contiguous().transpose(1, 2);
  strided.features = scene.features.transpose(1, 2).contiguous().transpose(1, 2);
  ASSERT_FALSE(strided.means.is_contiguous());
  const splat::RenderOutput a = Render(scene), b = Render(strided);
  EXPECT_EQ(MaxAbs(a.features - b.features), 0.0);
  EXPECT_EQ(a.features.size(3), 7);
  EXPECT_GT(MaxAbs(a.features), 0.0);
}

}  // namespace
}  // namespace gh
