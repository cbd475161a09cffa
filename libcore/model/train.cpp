#include "model/train.h"

#include <algorithm>

#include "base/error.h"
#include "base/fileio.h"
#include "base/rng.h"
#include "geom/pca.h"
#include "io/formats.h"
#include "model/losses.h"

namespace gh::model {

GeneratorConfig GeneratorConfigFromOptions(const TrainOptions& o) {
  // The options that are config fields, by name (the config's JSON keeps its defaults for every
  // key the options lack), and the synthesis channels, which the options name g_*.
  GeneratorConfig c = Json(o).get<GeneratorConfig>();
  c.channel_base = o.g_channel_base;
  c.channel_max = o.g_channel_max;
  return c;
}

GeneratorAssets LoadGeneratorAssets(const std::string& templates_dir, const std::string& pca_dir,
                                    int texture_res) {
  RequireDir(templates_dir, "templates folder");
  io::ReadManifest(fs::path(templates_dir) / "manifest.json", io::kTemplatesFormat);
  const TriMesh face = ReadMesh((fs::path(templates_dir) / "face.obj").string());
  const TriMesh hair = ReadMesh((fs::path(templates_dir) / "hair.obj").string());
  RequireDir(pca_dir, "hair PCA folder");
  const HairBasis basis = HairBasisFromPca(geom::ReadHairPca(pca_dir));
  return BuildGeneratorAssets(face, hair, basis, texture_res, templates_dir + " with " + pca_dir);
}

torch::Tensor LatentsFromSeeds(const std::vector<uint32_t>& seeds) {
  auto z = torch::empty({static_cast<int64_t>(seeds.size()), kLatentDim}, torch::kFloat);
  for (size_t i = 0; i < seeds.size(); ++i) {
    const auto v = LatentFromSeed(seeds[i]);
    for (int k = 0; k < kLatentDim; ++k) z[i][k] = static_cast<float>(v[k]);
  }
  return z;
}

std::map<std::string, torch::Tensor> GeneratorTerms(
    const GeneratorOutput& gen, const RenderedBatch& r, const torch::Tensor& real_rgb,
    const torch::Tensor& real_mask, const torch::Tensor& real_seg, const TrainOptions& o) {
  std::map<std::string, torch::Tensor> terms;
  const auto rgb_diff = r.rgb - real_rgb;
  terms["rgb"] = rgb_diff.abs().mean();
  // A mean, not a median, estimator of the colour a latent decides (issue 21): where the student
  // cannot yet tell a rare colour's seeds (grey hair) from their neighbours, L1 alone keeps it at
  // the common colour.
  if (o.lambda_rgb_l2 > 0) terms["rgb_l2"] = rgb_diff.square().mean();
  if (o.lambda_region_colour > 0) {
    terms["region_colour"] =
        RegionMeanColourError(r.rgb, real_rgb, real_seg, kMinColourRegionPixels);
  }
  terms["mask"] = (r.mask - real_mask).abs().mean();
  terms["seg"] = SegCrossEntropy(r.seg, real_seg);
  if (r.mesh_labels.defined()) {
    terms["seg_mesh"] = (r.mesh_labels - real_seg.to(torch::kFloat)).abs().mean();
  }
  terms["pos"] = 0.5 * (OffsetNormMm(gen.face.offsets) + OffsetNormMm(gen.hair.offsets));
  terms["scale"] = 0.5 * (ScaleRangePenalty(gen.face.scales, o.scale_min_mm, o.scale_max_mm) +
                          ScaleRangePenalty(gen.hair.scales, o.scale_min_mm, o.scale_max_mm));
  terms["uv"] = UvTotalVariation(r.uv, r.mask, r.seg);
  return terms;
}

std::map<std::string, double> GeneratorTermWeights(const TrainOptions& o) {
  return {{"adv", o.lambda_adv},           {"rgb", o.lambda_rgb},
          {"rgb_l2", o.lambda_rgb_l2},     {"region_colour", o.lambda_region_colour},
          {"mask", o.lambda_mask},         {"seg", o.lambda_seg},
          {"seg_mesh", o.lambda_seg_mesh}, {"pos", o.lambda_pos},
          {"scale", o.lambda_scale},       {"uv", o.lambda_uv}};
}

void CopyWeights(torch::nn::Module& dst, const torch::nn::Module& src) {
  torch::NoGradGuard no_grad;
  auto src_params = src.named_parameters();
  for (auto& p : dst.named_parameters()) p.value().copy_(src_params[p.key()]);
  auto src_buffers = src.named_buffers();
  for (auto& b : dst.named_buffers()) b.value().copy_(src_buffers[b.key()]);
}

void EmaUpdate(torch::nn::Module& ema, const torch::nn::Module& g, double beta) {
  torch::NoGradGuard no_grad;
  auto g_params = g.named_parameters();
  for (auto& p : ema.named_parameters()) p.value().lerp_(g_params[p.key()], 1.0 - beta);
  auto g_buffers = g.named_buffers();
  for (auto& b : ema.named_buffers()) b.value().copy_(g_buffers[b.key()]);
}

double LearningRateFactor(const TrainOptions& o, double kimg) {
  if (o.lr_decay_kimg <= 0) return 1.0;
  return std::clamp((o.total_kimg - kimg) / o.lr_decay_kimg, 0.0, 1.0);
}

long BalanceEndStep(const TrainOptions& o) {
  if (o.balance_hair_colour <= 0 || o.balance_until_kimg < 0) return -1;
  return static_cast<long>(std::ceil(o.balance_until_kimg * 1000.0 / o.batch - 1e-9));
}

void SetAdamLearningRate(torch::optim::Adam& optimizer, double lr) {
  for (auto& group : optimizer.param_groups())
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
}

HairBasis HairBasisFromPca(const geom::HairPca& pca) {
  torch::NoGradGuard no_grad;
  const geom::HairPcaModel model(pca);
  const int k = model.NumComponents();
  auto zero = torch::zeros({1, k});
  HairBasis basis;
  basis.mean = model.Vertices(zero)[0].to(torch::kFloat).contiguous();
  // The model is linear in theta: unit coefficient vectors give the blend shapes sigma X_k.
  basis.basis =
      (model.Vertices(torch::eye(k)).to(torch::kFloat) - basis.mean.unsqueeze(0)).contiguous();
  // theta_n has variance lambda_n, so f_geom outputs theta in units of its standard deviation
  // (padding components with no data get scale 0 and stay unused).
  basis.theta_scale = model.Variances().to(torch::kFloat).clamp_min(0.0).sqrt();
  basis.faces = model.Faces().to(torch::kLong);
  return basis;
}

}  // namespace gh::model
