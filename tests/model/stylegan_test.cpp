// StyleGAN2 blocks: shapes, equivalence with reference formulas, CFG, gradients, R1.
#include "model/stylegan.h"

#include <gtest/gtest.h>

#include <cmath>

namespace gh::model {
namespace {

namespace F = torch::nn::functional;

// Every parameter of `module` has a defined, finite gradient that is not all zero.
void ExpectAllGradients(torch::nn::Module& module, const std::string& what) {
  for (const auto& item : module.named_parameters()) {
    if (!item.value().requires_grad()) continue;
    const auto& grad = item.value().grad();
    ASSERT_TRUE(grad.defined()) << what << ": no gradient for " << item.key();
    EXPECT_TRUE(torch::isfinite(grad).all().item<bool>()) << what << ": " << item.key();
    EXPECT_GT(grad.abs().max().item<double>(), 0.0) << what << ": zero gradient for " << item.key();
  }
}

TEST(StyleGan, Upsample2xIsTheFirFilterOnZeroStuffedInput) {
  torch::manual_seed(1);
  auto x = torch::randn({1, 2, 6, 6}, torch::kDouble);
  auto up = Upsample2x(x);
  ASSERT_EQ(up.sizes(), (std::vector<int64_t>{1, 2, 12, 12}));
  // Reference: zero-stuff by 2, filter with the separable [1,3,3,1] / 4 (gain 4 in 2D).
  auto stuffed = torch::zeros({1, 2, 12, 12}, torch::kDouble);
  stuffed.index_put_({torch::indexing::Slice(), torch::indexing::Slice(),
                      torch::indexing::Slice(0, 12, 2), torch::indexing::Slice(0, 12, 2)},
                     x);
  auto taps = torch::tensor({1.0, 3.0, 3.0, 1.0}, torch::kDouble) / 4.0;
  auto kernel = torch::outer(taps, taps).view({1, 1, 4, 4}).repeat({2, 1, 1, 1});
  auto ref = F::conv2d(F::pad(stuffed, F::PadFuncOptions({2, 1, 2, 1})), kernel,
                       F::Conv2dFuncOptions().groups(2));
  using torch::indexing::Slice;
  auto inner = Slice(2, 10);
  EXPECT_TRUE(torch::allclose(up.index({Slice(), Slice(), inner, inner}),
                              ref.index({Slice(), Slice(), inner, inner}), 1e-9, 1e-12));
}

TEST(StyleGan, GaussianBlurKeepsConstantsAndSmooths) {
  auto flat = torch::full({1, 1, 32, 32}, 0.7);
  auto blurred = GaussianBlur(flat, 2.0);
  EXPECT_NEAR(blurred[0][0][16][16].item<double>(), 0.7, 1e-5);
  auto spike = torch::zeros({1, 1, 33, 33});
  spike[0][0][16][16] = 1.0;
  auto spread = GaussianBlur(spike, 1.5);
  EXPECT_NEAR(spread.sum().item<double>(), 1.0, 1e-5);
  EXPECT_LT(spread.max().item<double>(), 0.2);
  EXPECT_TRUE(torch::equal(GaussianBlur(spike, 0.0), spike));
}

TEST(StyleGan, MappingTracksAverageAndTruncates) {
  torch::manual_seed(2);
  MappingNetwork mapping(16, 25, 8, 2, 2);
  auto z = torch::randn({5, 16});
  auto c = torch::randn({5, 25});
  mapping->train();
  auto w = mapping->forward(z, c);
  ASSERT_EQ(w.sizes(), (std::vector<int64_t>{5, 16}));
  EXPECT_GT(mapping->w_avg.abs().sum().item<double>(), 0.0);
  mapping->eval();
  auto avg = mapping->w_avg.clone();
  auto truncated = mapping->forward(z, c, 0.0);
  EXPECT_TRUE(torch::allclose(truncated, avg.expand_as(truncated)));
  EXPECT_TRUE(torch::equal(mapping->w_avg, avg));  // eval does not move the average
  auto half = mapping->forward(z, c, 0.5);
  EXPECT_TRUE(torch::allclose(half, 0.5 * (mapping->forward(z, c) + avg), 1e-5, 1e-6));
}

// StyleGAN's mapping sees only z's direction; with normalize_z off it also sees |z| (issue 21:
// the teacher reads raw z, so the radius is part of what the latent decides).
TEST(StyleGan, MappingSeesTheRadiusOfZOnlyWithoutNormalisation) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(4);
  const auto z = torch::randn({4, 16});
  const auto c = torch::randn({4, 25});
  for (const bool normalize : {true, false}) {
    MappingNetwork mapping(16, 25, 8, 2, 2, 0.01, 0.998, normalize);
    mapping->eval();
    const double change =
        (mapping->forward(1.5 * z, c) - mapping->forward(z, c)).abs().max().item<double>();
    if (normalize) {
      EXPECT_LT(change, 1e-5);
    } else {
      EXPECT_GT(change, 1e-2);
    }
  }
}

TEST(StyleGan, ModulatedConvMatchesPerSampleReference) {
  torch::manual_seed(3);
  ModulatedConv conv(4, 6, 8, 8, 3, false, true, false, false);
  torch::NoGradGuard no_grad;
  auto x = torch::randn({3, 4, 8, 8});
  auto w = torch::randn({3, 8});
  auto y = conv->forward(x, w, NoiseMode::kNone);
  auto styles = conv->named_modules()["affine"]->as<FullyConnected>()->forward(w);
  for (int b = 0; b < 3; ++b) {
    // StyleGAN's fused form: modulate and demodulate the weights of this sample, then convolve.
    auto wt = conv->weight * styles[b].view({1, -1, 1, 1});
    wt = wt * torch::rsqrt(wt.square().sum({1, 2, 3}, true) + 1e-8);
    auto ref = F::conv2d(x[b].unsqueeze(0), wt, F::Conv2dFuncOptions().padding(1)) +
               conv->bias.view({1, -1, 1, 1});
    EXPECT_TRUE(torch::allclose(y[b].unsqueeze(0), ref, 1e-4, 1e-5)) << "sample " << b;
  }
}

TEST(StyleGan, SynthesisShapesNoiseModesAndCfg) {
  torch::manual_seed(4);
  CrossAttentionConfig attention{16, 4, 2};
  SynthesisNetwork net(8, 16, 14, 256, 16, true, attention);
  auto w = torch::randn({2, 8});
  auto cond_a = torch::randn({2, 16});
  auto cond_b = torch::randn({2, 16});
  auto img = net->forward(w, cond_a, NoiseMode::kConst);
  ASSERT_EQ(img.sizes(), (std::vector<int64_t>{2, 14, 16, 16}));
  EXPECT_TRUE(torch::equal(img, net->forward(w, cond_a, NoiseMode::kConst)));
  // The condition matters at omega = 1 and not at all at omega = 0.
  EXPECT_GT((img - net->forward(w, cond_b, NoiseMode::kConst)).abs().max().item<double>(), 1e-4);
  auto null_a = net->forward(w, cond_a, NoiseMode::kConst, 0.0);
  auto null_b = net->forward(w, cond_b, NoiseMode::kConst, 0.0);
  EXPECT_TRUE(torch::equal(null_a, null_b));
  EXPECT_TRUE(torch::allclose(null_a, net->forward(w, torch::zeros_like(cond_a), NoiseMode::kConst),
                              1e-5, 1e-6));
  // omega = 0.5 lies between the two at the first block; overall it differs from both.
  auto half = net->forward(w, cond_a, NoiseMode::kConst, 0.5);
  EXPECT_GT((half - img).abs().max().item<double>(), 1e-5);
  EXPECT_GT((half - null_a).abs().max().item<double>(), 1e-5);
}

TEST(StyleGan, CrossAttentionIsARealAttentionOverTokens) {
  torch::manual_seed(5);
  CrossAttention attn(8, 16, 4, 2);
  auto x = torch::randn({1, 8, 3, 3});
  auto cond = torch::randn({1, 16});
  auto out = attn->forward(x, cond);
  ASSERT_EQ(out.sizes(), x.sizes());
  // With several tokens the output depends on the query: pixels differ from one another (a single
  // token would give every pixel the same value).
  auto flat = out.view({8, 9});
  EXPECT_GT((flat - flat.mean(1, true)).abs().max().item<double>(), 1e-4);
  // Gradients reach every parameter.
  (out.square().sum()).backward();
  ExpectAllGradients(*attn, "attention");
}

TEST(StyleGan, EveryParameterOfSynthesisAndDiscriminatorGetsAGradient) {
  torch::manual_seed(6);
  SynthesisNetwork net(8, 8, 4, 64, 8, true, CrossAttentionConfig{8, 2, 2});
  Discriminator disc(8, 4, 25, 64, 8, 8, 2, 2);
  auto w = torch::randn({4, 8});
  auto cond = torch::randn({4, 8});
  auto img = net->forward(w, cond, NoiseMode::kRandom);
  auto logits = disc->forward(img, torch::randn({4, 25}));
  ASSERT_EQ(logits.sizes(), (std::vector<int64_t>{4, 1}));
  // noise_strength starts at 0, so its gradient is the correlation with the noise: non-zero.
  (F::softplus(-logits).mean() + img.square().mean()).backward();
  ExpectAllGradients(*net, "synthesis");
  ExpectAllGradients(*disc, "discriminator");
}

TEST(StyleGan, R1PenaltyHasSecondOrderGradients) {
  torch::manual_seed(7);
  Discriminator disc(8, 4, 25, 64, 8, 8, 4, 2);
  auto real = torch::randn({4, 4, 8, 8}).requires_grad_(true);
  auto logits = disc->forward(real, torch::randn({4, 25}));
  auto grads = torch::autograd::grad({logits.sum()}, {real}, {}, /*retain_graph=*/true,
                                     /*create_graph=*/true)[0];
  auto penalty = grads.square().sum({1, 2, 3}).mean();
  EXPECT_GT(penalty.item<double>(), 0.0);
  penalty.backward();
  int with_grad = 0;
  for (const auto& p : disc->parameters()) {
    if (p.grad().defined() && p.grad().abs().max().item<double>() > 0) ++with_grad;
  }
  EXPECT_GT(with_grad, 10);
}

TEST(StyleGan, ChannelBudget) {
  EXPECT_EQ(ChannelsAt(1024, 64, 4), 64);
  EXPECT_EQ(ChannelsAt(1024, 64, 32), 32);
  EXPECT_EQ(ChannelsAt(32768, 512, 256), 128);
}

}  // namespace
}  // namespace gh::model
