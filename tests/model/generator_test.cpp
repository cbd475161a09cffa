// The 3DGH generator: Gaussian attributes, gradients of every parameter group, CFG, determinism,
// quaternion helpers, asset validation.
#include "model/generator.h"

#include <gtest/gtest.h>

#include <sstream>

#include "base/camera.h"
#include "base/error.h"
#include "base/rng.h"
#include "fixture.h"
#include "model/losses.h"
#include "model/train.h"

namespace gh::model {
namespace {

GeneratorConfig TinyConfig() {
  GeneratorConfig c;
  c.w_dim = 32;
  c.texture_res = 16;
  c.channel_base = 256;
  c.channel_max = 32;
  c.attention_tokens = 4;
  c.attention_heads = 2;
  c.scale_cap_mm = 40.0;
  return c;
}

GeneratorAssets TinyAssets() {
  const TriMesh face = test::TestFaceTemplate(), hair = test::TestHairTemplate();
  return BuildGeneratorAssets(face, hair, HairBasisFromPca(test::TestHairPca(hair)), 16, "test");
}

torch::Tensor FrontLabels(int batch) {
  const CameraLabel l = ToLabel(OrbitCamera(0.0, 0.0));
  return torch::from_blob(const_cast<float*>(l.data()), {1, 25}, torch::kFloat)
      .clone()
      .expand({batch, 25})
      .contiguous();
}

class GeneratorTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::manual_seed(11);
    assets_ = TinyAssets();
    g_ = Generator(TinyConfig(), assets_);
  }
  GeneratorAssets assets_;
  Generator g_{nullptr};
};

TEST_F(GeneratorTest, GaussianAttributesHaveShapesAndRanges) {
  auto z = torch::randn({2, 512});
  auto out = g_->forward(z, FrontLabels(2), 1.0, SynthesisControl{});
  const int64_t nf = g_->config().face_texels, nh = g_->config().hair_texels;
  ASSERT_GT(nf, 50);
  ASSERT_GT(nh, 50);
  EXPECT_EQ(out.face_texture.sizes(), (std::vector<int64_t>{2, kTextureChannels, 16, 16}));
  EXPECT_EQ(out.hair_texture.sizes(), (std::vector<int64_t>{2, kTextureChannels, 16, 16}));
  EXPECT_EQ(out.theta.size(1), g_->config().pca_components);
  for (const auto* g : {&out.face, &out.hair}) {
    const int64_t n = g == &out.face ? nf : nh;
    EXPECT_EQ(g->means.sizes(), (std::vector<int64_t>{2, n, 3}));
    EXPECT_EQ(g->quats.sizes(), (std::vector<int64_t>{2, n, 4}));
    EXPECT_EQ(g->scales.sizes(), (std::vector<int64_t>{2, n, 3}));
    EXPECT_EQ(g->opacities.sizes(), (std::vector<int64_t>{2, n}));
    EXPECT_EQ(g->rgb.sizes(), (std::vector<int64_t>{2, n, 3}));
    EXPECT_TRUE(torch::allclose(g->quats.norm(2, -1), torch::ones({2, n}), 1e-4, 1e-5));
    EXPECT_GT(g->scales.min().item<double>(), 0.0);
    EXPECT_LE(g->scales.max().item<double>(), 40.0 * kWorldUnitsPerMm + 1e-7);
    EXPECT_GE(g->opacities.min().item<double>(), 0.0);
    EXPECT_LE(g->opacities.max().item<double>(), 1.0);
    EXPECT_GT(g->rgb.min().item<double>(), 0.0);
    EXPECT_LT(g->rgb.max().item<double>(), 1.0);
    // Offsets start exactly at zero (zero-initialised position head).
    EXPECT_EQ(g->offsets.abs().max().item<double>(), 0.0);
  }
  // Face Gaussians sit on the face template at the start.
  auto corners = g_->face_vertices.index_select(0, g_->face_corner_ids.flatten()).view({nf, 3, 3});
  auto points = (corners * g_->face_bary.unsqueeze(-1)).sum(1);
  EXPECT_TRUE(torch::allclose(out.face.means[0], points, 1e-5, 1e-6));
}

TEST(GeneratorScales, NormalRatioThinsOnlyTheNormalAxisAtTheStart) {
  torch::manual_seed(11);
  const GeneratorAssets assets = TinyAssets();
  GeneratorConfig c = TinyConfig();
  Generator iso(c, assets);
  c.scale_init_normal_ratio = 0.25;
  Generator flat(c, assets);
  const int t = c.texture_res;
  auto zero = torch::zeros({1, kTextureChannels, t, t});
  auto theta = torch::zeros({1, iso->config().pca_components});
  for (bool hair : {false, true}) {
    const auto a = iso->FromTextures(zero, zero, theta), b = flat->FromTextures(zero, zero, theta);
    const auto& sa = hair ? a.hair.scales : a.face.scales;
    const auto& sb = hair ? b.hair.scales : b.face.scales;
    // Tangent axes unchanged, the normal axis (the frame's third) a quarter of the isotropic one.
    EXPECT_TRUE(torch::allclose(sb.slice(-1, 0, 2), sa.slice(-1, 0, 2)));
    EXPECT_TRUE(torch::allclose(sb.select(-1, 2), 0.25 * sa.select(-1, 2), 1e-4, 1e-9));
    EXPECT_TRUE(torch::allclose(sa.select(-1, 2), sa.select(-1, 0)));
  }
  c.scale_init_normal_ratio = 0.0;
  EXPECT_THROW(Generator(c, assets), Error);
}

TEST_F(GeneratorTest, OffsetsAreClampedAt40And20Mm) {
  {
    torch::NoGradGuard no_grad;
    g_->face_offset_head->weight.fill_(50.0);
    g_->hair_offset_head->weight.fill_(50.0);
  }
  auto out = g_->forward(torch::randn({2, 512}), FrontLabels(2), 1.0, SynthesisControl{});
  const double face_max = out.face.offsets.abs().max().item<double>() / kWorldUnitsPerMm;
  const double hair_max = out.hair.offsets.abs().max().item<double>() / kWorldUnitsPerMm;
  EXPECT_LE(face_max, 40.0 + 1e-3);
  EXPECT_LE(hair_max, 20.0 + 1e-3);
  EXPECT_GT(face_max, 30.0);  // the clamp is reached, not just unused
  EXPECT_GT(hair_max, 15.0);
}

// In the colour activation's tails the colours stay inside (0, 1) and still pass a gradient: a
// branch whose texels a dark target has pulled to raw -4 can learn a colour again (issue 21; the
// old clamp behind the tanh gave every texel past |raw| 3.45 an exactly zero gradient).
TEST_F(GeneratorTest, ColourActivationHasNoDeadZone) {
  const int t = g_->config().texture_res;
  auto theta = torch::zeros({1, g_->config().pca_components});
  for (double raw : {-4.0, 4.0}) {
    auto texture = torch::zeros({1, kTextureChannels, t, t});
    texture.slice(1, 10, 13).fill_(raw);
    texture.requires_grad_(true);
    const auto out = g_->FromTextures(texture, texture, theta);
    EXPECT_GT(out.hair.rgb.min().item<double>(), 0.0);
    EXPECT_LT(out.hair.rgb.max().item<double>(), 1.0);
    out.hair.rgb.sum().backward();
    auto grad = texture.grad().slice(1, 10, 13).flatten(2).index_select(2, g_->hair_texel_index);
    EXPECT_GT(grad.min().item<double>(), 1e-4) << "raw colour " << raw;
  }
}

// The squared RGB term (lambda_rgb_l2) and the region mean-colour term (lambda_region_colour) sit
// beside the paper's L1 only when they are weighted; the first is the mean squared error of the
// render against the teacher image.
TEST_F(GeneratorTest, SquaredRgbAndRegionColourTermsOnlyWhenWeighted) {
  const auto out = g_->forward(torch::randn({2, 512}), FrontLabels(2), 1.0, SynthesisControl{});
  RenderedBatch r;
  r.rgb = torch::rand({2, 3, 8, 8});
  r.mask = torch::rand({2, 1, 8, 8});
  r.seg = torch::softmax(torch::randn({2, 3, 8, 8}), 1);
  r.uv = torch::rand({2, 2, 8, 8});
  const auto real_rgb = torch::rand({2, 3, 8, 8});
  const auto real_mask = (torch::rand({2, 1, 8, 8}) > 0.5).to(torch::kFloat);
  const auto real_seg = torch::randint(0, 3, {2, 8, 8}, torch::kLong);
  TrainOptions o;
  const auto paper_terms = GeneratorTerms(out, r, real_rgb, real_mask, real_seg, o);
  EXPECT_EQ(paper_terms.count("rgb_l2"), 0u);
  EXPECT_EQ(paper_terms.count("region_colour"), 0u);
  o.lambda_rgb_l2 = 40.0;
  o.lambda_region_colour = 10.0;
  auto terms = GeneratorTerms(out, r, real_rgb, real_mask, real_seg, o);
  ASSERT_EQ(terms.count("region_colour"), 1u);
  EXPECT_NEAR(terms.at("region_colour").item<double>(),
              RegionMeanColourError(r.rgb, real_rgb, real_seg, 16).item<double>(), 1e-7);
  EXPECT_GT(terms.at("region_colour").item<double>(), 0.0);
  ASSERT_EQ(terms.count("rgb_l2"), 1u);
  EXPECT_NEAR(terms.at("rgb_l2").item<double>(), (r.rgb - real_rgb).square().mean().item<double>(),
              1e-6);
  EXPECT_NEAR(terms.at("rgb").item<double>(), (r.rgb - real_rgb).abs().mean().item<double>(), 1e-6);
  EXPECT_EQ(GeneratorTermWeights(o).at("rgb_l2"), 40.0);
}

TEST_F(GeneratorTest, EveryParameterGroupReceivesAGradient) {
  auto z = torch::randn({2, 512});
  auto labels = FrontLabels(2);
  auto [wfc, k] = SplitCameraLabels(labels);
  // f_geom through the mesh label loss alone.
  {
    auto out = g_->forward(z, labels, 1.0, SynthesisControl{});
    auto r = RenderGenerated(g_, out, wfc, k, 32, true);
    auto target = torch::full({2, 32, 32}, 2.0);
    (r.mesh_labels - target).abs().mean().backward();
    for (auto* m : {g_->geom_out.ptr().get(), g_->geom_hidden.ptr().get()}) {
      for (auto& p : m->parameters()) {
        ASSERT_TRUE(p.grad().defined());
        EXPECT_GT(p.grad().abs().sum().item<double>(), 0.0) << "f_geom via the mesh loss";
      }
    }
    g_->zero_grad();
  }
  // The cross-attention through the hair branch's Gaussians alone.
  {
    auto out = g_->forward(z, labels, 1.0, SynthesisControl{});
    (out.hair.rgb.square().mean() + out.hair.scales.mean() * 100.0).backward();
    int attention_params = 0;
    for (auto& item : g_->g_hair->named_parameters()) {
      if (item.key().find("_attn") == std::string::npos) continue;
      ++attention_params;
      ASSERT_TRUE(item.value().grad().defined()) << item.key();
      EXPECT_GT(item.value().grad().abs().sum().item<double>(), 0.0) << item.key();
    }
    EXPECT_GT(attention_params, 0);
    g_->zero_grad();
  }
  // The whole objective: every group.
  auto out = g_->forward(z, labels, 1.0, SynthesisControl{});
  auto r = RenderGenerated(g_, out, wfc, k, 32, true);
  auto target_rgb = torch::rand({2, 3, 32, 32});
  auto target_seg = torch::randint(0, 3, {2, 32, 32}, torch::kLong);
  auto loss = (r.rgb - target_rgb).abs().mean() + (r.mask - 0.5).abs().mean() +
              SegCrossEntropy(r.seg, target_seg) +
              (r.mesh_labels - target_seg.to(torch::kFloat)).abs().mean() +
              OffsetNormMm(out.face.offsets) + ScaleRangePenalty(out.hair.scales, 0.2, 5.0) +
              UvTotalVariation(r.uv, r.mask, r.seg);
  loss.backward();
  for (const char* group : {"mapping", "geom_hidden", "geom_out", "g_face", "g_hair",
                            "face_offset_head", "hair_offset_head"}) {
    double total = 0.0;
    for (auto& item : g_->named_parameters()) {
      if (item.key().rfind(group, 0) == 0 && item.value().grad().defined()) {
        total += item.value().grad().abs().sum().item<double>();
      }
    }
    EXPECT_GT(total, 0.0) << group;
  }
}

TEST_F(GeneratorTest, OmegaZeroMakesTheHairIgnoreWFace) {
  torch::NoGradGuard no_grad;
  auto w_hair = torch::randn({2, 32});
  auto face_a = torch::randn({2, 32}), face_b = torch::randn({2, 32});
  SynthesisControl c0;
  c0.noise_mode = NoiseMode::kConst;
  c0.cfg_omega = 0.0;
  auto a = g_->Synthesize(w_hair, face_a, c0), b = g_->Synthesize(w_hair, face_b, c0);
  EXPECT_TRUE(torch::equal(a.hair_texture, b.hair_texture));
  EXPECT_FALSE(torch::equal(a.face_texture, b.face_texture));  // the face still follows w_face
  SynthesisControl c1 = c0;
  c1.cfg_omega = 1.0;
  auto a1 = g_->Synthesize(w_hair, face_a, c1), b1 = g_->Synthesize(w_hair, face_b, c1);
  EXPECT_GT((a1.hair_texture - b1.hair_texture).abs().max().item<double>(), 1e-5);
  // CFG dropout in training is the same as omega = 0 for the dropped samples.
  SynthesisControl drop = c1;
  drop.drop_face = torch::tensor({true, false});
  auto d = g_->Synthesize(w_hair, face_a, drop);
  EXPECT_TRUE(torch::allclose(d.hair_texture[0], a.hair_texture[0], 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(d.hair_texture[1], a1.hair_texture[1], 1e-5, 1e-6));
}

TEST_F(GeneratorTest, SameSeedSameResult) {
  torch::manual_seed(11);
  Generator other(TinyConfig(), assets_);
  torch::NoGradGuard no_grad;
  auto z = LatentsFromSeeds({5, 6});
  SynthesisControl c;
  c.noise_mode = NoiseMode::kConst;
  auto a = g_->forward(z, FrontLabels(2), 1.0, c), b = other->forward(z, FrontLabels(2), 1.0, c);
  EXPECT_TRUE(torch::equal(a.face_texture, b.face_texture));
  EXPECT_TRUE(torch::equal(a.hair_texture, b.hair_texture));
  EXPECT_TRUE(torch::equal(a.theta, b.theta));
  // Different latents give different heads.
  auto c2 = g_->forward(LatentsFromSeeds({7, 8}), FrontLabels(2), 1.0, c);
  EXPECT_FALSE(torch::equal(a.face_texture, c2.face_texture));
}

// z_dim 64 reads the first 64 dimensions of the teacher's latent and nothing else: the rest of
// the latent does not change the head, the first 64 do; an out-of-range z_dim is an option error.
TEST_F(GeneratorTest, ZDimReadsTheLatentsFirstDimensionsOnly) {
  GeneratorConfig config = TinyConfig();
  config.z_dim = 64;
  torch::manual_seed(11);
  Generator narrow(config, assets_);
  torch::NoGradGuard no_grad;
  SynthesisControl c;
  c.noise_mode = NoiseMode::kConst;
  auto z = LatentsFromSeeds({5, 6});
  auto tail_changed = z.clone(), head_changed = z.clone();
  tail_changed.narrow(1, 64, kLatentDim - 64).normal_();
  head_changed.narrow(1, 0, 64).normal_();
  auto a = narrow->forward(z, FrontLabels(2), 1.0, c);
  auto b = narrow->forward(tail_changed, FrontLabels(2), 1.0, c);
  auto d = narrow->forward(head_changed, FrontLabels(2), 1.0, c);
  auto first64 = narrow->forward(z.narrow(1, 0, 64).contiguous(), FrontLabels(2), 1.0, c);
  EXPECT_TRUE(torch::equal(a.face_texture, b.face_texture));
  EXPECT_TRUE(torch::equal(a.hair_texture, b.hair_texture));
  EXPECT_TRUE(torch::equal(a.face_texture, first64.face_texture));
  EXPECT_FALSE(torch::allclose(a.face_texture, d.face_texture));
  EXPECT_THROW(narrow->forward(z.narrow(1, 0, 32), FrontLabels(2), 1.0, c), Error);
  for (int bad : {0, kLatentDim + 1}) {
    config.z_dim = bad;
    EXPECT_THROW(Generator(config, assets_), OptionError) << bad;
  }
}

// The learned per-texel textures start at zero (the network alone), receive a gradient, move the
// output when changed, and travel through save / load.
TEST_F(GeneratorTest, TextureBiasStartsAtZeroLearnsAndSaves) {
  GeneratorConfig config = TinyConfig();
  config.texture_bias = true;
  torch::manual_seed(11);
  Generator biased(config, assets_);
  ASSERT_TRUE(biased->face_texture_bias.defined());
  EXPECT_FALSE(g_->face_texture_bias.defined());
  EXPECT_EQ(biased->hair_texture_bias.sizes(), (std::vector<int64_t>{kTextureChannels, 16, 16}));
  auto z = LatentsFromSeeds({5, 6});
  SynthesisControl c;
  c.noise_mode = NoiseMode::kConst;
  {
    torch::NoGradGuard no_grad;
    auto a = g_->forward(z, FrontLabels(2), 1.0, c), b = biased->forward(z, FrontLabels(2), 1.0, c);
    EXPECT_TRUE(torch::equal(a.face_texture, b.face_texture));
    EXPECT_TRUE(torch::equal(a.hair_texture, b.hair_texture));
  }
  auto out = biased->forward(z, FrontLabels(2), 1.0, c);
  (out.face.rgb.square().mean() + out.hair.opacities.mean()).backward();
  for (const auto* p : {&biased->face_texture_bias, &biased->hair_texture_bias}) {
    ASSERT_TRUE(p->grad().defined());
    EXPECT_GT(p->grad().abs().sum().item<double>(), 0.0);
  }
  torch::NoGradGuard no_grad;
  biased->face_texture_bias.normal_();
  auto moved = biased->forward(z, FrontLabels(2), 1.0, c);
  EXPECT_FALSE(torch::allclose(moved.face.rgb, out.face.rgb));
  std::stringstream stream;
  {
    torch::serialize::OutputArchive archive;
    biased->save(archive);
    archive.save_to(stream);
  }
  torch::serialize::InputArchive archive;
  archive.load_from(stream);
  Generator loaded(biased->config());
  loaded->load(archive);
  EXPECT_TRUE(torch::equal(loaded->face_texture_bias, biased->face_texture_bias));
  EXPECT_TRUE(torch::equal(loaded->forward(z, FrontLabels(2), 1.0, c).face.rgb, moved.face.rgb));
}

TEST(GeneratorMath, QuatFromMatrixRoundTrip) {
  torch::manual_seed(3);
  auto q = torch::nn::functional::normalize(torch::randn({64, 4}, torch::kDouble),
                                            torch::nn::functional::NormalizeFuncOptions().dim(-1));
  auto w = q.select(1, 0), x = q.select(1, 1), y = q.select(1, 2), z = q.select(1, 3);
  auto r = torch::stack({1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
                         2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                         2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)},
                        -1)
               .view({64, 3, 3});
  auto back = QuatFromMatrix(r);
  // q and -q are the same rotation.
  auto dots = (back * q).sum(-1).abs();
  EXPECT_TRUE(torch::allclose(dots, torch::ones({64}, torch::kDouble), 1e-9, 1e-9));
  // Product of quaternions = product of rotations: (q q) from the matrix r r.
  auto qq = QuatMultiply(q, q);
  auto rr = torch::matmul(r, r);
  auto dots2 = (QuatFromMatrix(rr) * qq).sum(-1).abs();
  EXPECT_TRUE(torch::allclose(dots2, torch::ones({64}, torch::kDouble), 1e-9, 1e-9));
}

TEST(GeneratorMath, SurfaceFrameHasTheTriangleNormal) {
  auto vertices =
      torch::tensor({0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f}).view({1, 3, 3});
  auto corners = torch::tensor({0, 1, 2}, torch::kLong).view({1, 3});
  auto q = SurfaceFrameQuats(vertices, corners);  // frame = identity: x edge, z normal
  EXPECT_TRUE(
      torch::allclose(q.view({4}).abs(), torch::tensor({1.0f, 0.0f, 0.0f, 0.0f}), 1e-6, 1e-6));
}

TEST(GeneratorAssetsCheck, MismatchedPcaIsRefused) {
  const TriMesh face = test::TestFaceTemplate(), hair = test::TestHairTemplate();
  const TriMesh other = test::Ellipsoid({0, 0, 0}, {0.2, 0.3, 0.25}, 20, 10, 0.7);
  const HairBasis basis = HairBasisFromPca(test::TestHairPca(other));
  try {
    BuildGeneratorAssets(face, hair, basis, 16, "inputs");
    FAIL() << "a PCA of another topology was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("vertices"), std::string::npos) << e.what();
  }
  TriMesh no_uv = face;
  no_uv.uvs.resize(0, 2);
  no_uv.face_uvs.resize(0, 3);
  EXPECT_THROW(
      BuildGeneratorAssets(no_uv, hair, HairBasisFromPca(test::TestHairPca(hair)), 16, "inputs"),
      InputError);
}

TEST(Losses, TermsBehave) {
  // Scale penalty: zero inside the range, 10x linear below, quadratic above (mm).
  auto inside = torch::full({1, 4, 3}, 1.0 * kWorldUnitsPerMm);
  EXPECT_EQ(ScaleRangePenalty(inside, 0.2, 5.0).item<double>(), 0.0);
  auto small = torch::full({1, 4, 3}, 0.1 * kWorldUnitsPerMm);
  EXPECT_NEAR(ScaleRangePenalty(small, 0.2, 5.0).item<double>(), 1.0, 1e-4);
  auto big = torch::full({1, 4, 3}, 7.0 * kWorldUnitsPerMm);
  EXPECT_NEAR(ScaleRangePenalty(big, 0.2, 5.0).item<double>(), 4.0, 1e-3);
  // Offset norm in mm.
  auto off = torch::zeros({1, 2, 3});
  off[0][0][0] = 3.0 * kWorldUnitsPerMm;
  off[0][1][1] = 4.0 * kWorldUnitsPerMm;
  EXPECT_NEAR(OffsetNormMm(off).item<double>(), 3.5, 1e-3);
  // Cross-entropy of a perfect prediction is ~0, of a uniform one log 3.
  auto labels = torch::randint(0, 3, {1, 4, 4}, torch::kLong);
  auto onehot = torch::nn::functional::one_hot(labels, 3).permute({0, 3, 1, 2}).to(torch::kFloat);
  EXPECT_LT(SegCrossEntropy(onehot, labels).item<double>(), 1e-5);
  EXPECT_NEAR(SegCrossEntropy(torch::full({1, 3, 4, 4}, 1.0 / 3), labels).item<double>(),
              std::log(3.0), 1e-5);
  // uv TV: constant uv -> 0; a ramp -> its slope; background pairs and branch jumps ignored.
  auto mask = torch::ones({1, 1, 4, 4});
  auto seg = torch::zeros({1, 3, 4, 4});
  seg.index_put_({0, 1}, 1.0);
  auto ramp = torch::arange(4, torch::kFloat).view({1, 1, 1, 4}).expand({1, 2, 4, 4}) * 0.1;
  EXPECT_NEAR(UvTotalVariation(torch::zeros({1, 2, 4, 4}), mask, seg).item<double>(), 0.0, 1e-7);
  EXPECT_NEAR(UvTotalVariation(ramp.contiguous(), mask, seg).item<double>(), 0.1, 1e-5);
  auto empty = torch::zeros({1, 1, 4, 4});
  EXPECT_EQ(UvTotalVariation(ramp.contiguous(), empty, seg).item<double>(), 0.0);
  // Metrics.
  auto a = torch::rand({2, 3, 8, 8});
  EXPECT_GT(Psnr(a, a).min().item<double>(), 90.0);
}

}  // namespace
}  // namespace gh::model
