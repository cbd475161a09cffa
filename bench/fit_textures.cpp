// How fast can the Gaussians of the 3DGH generator fit one teacher image? Fits the entries of a
// dataset (all views of its subject) either with the raw Gaussian textures and theta as free
// parameters (--mode free: the renderer, the templates and the activations alone) or through the
// synthesis network of a training profile (--mode net: everything train's generator step has but
// the discriminator). Same loss terms and weights as train without the adversarial one. Prints the
// RGB L1 per step and writes the teacher and the fit side by side for every entry. --mode geom
// trains only the mapping network and f_geom on the mesh label loss (see FitGeometry).
//   fit_textures --data DIR --templates DIR --pca DIR --profile configs/train/cpu.json
//                [--mode free|net|geom] [--steps 300] [--lr L] [--beta1 B] [--out PREFIX]
//                [--torgb-init X] [--texture-bias true|false (default: the profile's)]
//                [--entries N (first N of the data set)] [--batch B (geom mode, default 8)]
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include "base/config.h"
#include "base/image.h"
#include "base/log.h"
#include "io/dataset.h"
#include "model/data.h"
#include "model/generator.h"
#include "model/losses.h"
#include "model/train.h"

namespace {

// Mean over a batch of the IoU of two masks [B,1,H,W] in [0, 1], each thresholded at 0.5.
double MeanMaskIou(const torch::Tensor& a, const torch::Tensor& b) {
  auto label_image = [](const torch::Tensor& m) {
    const torch::Tensor bytes = ((m > 0.5).to(torch::kUInt8) * 255).cpu().contiguous();
    gh::LabelImage image(static_cast<int>(bytes.size(-1)), static_cast<int>(bytes.size(-2)));
    std::memcpy(image.data.data(), bytes.data_ptr<uint8_t>(), image.data.size());
    return image;
  };
  double sum = 0;
  for (int64_t i = 0; i < a.size(0); ++i) sum += gh::MaskIou(label_image(a[i]), label_image(b[i]));
  return sum / static_cast<double>(std::max<int64_t>(a.size(0), 1));
}

gh::Image ToImage(const torch::Tensor& chw) {
  auto hwc = chw.detach().clamp(0.0, 1.0).permute({1, 2, 0}).contiguous().to(torch::kFloat);
  gh::Image image(static_cast<int>(hwc.size(1)), static_cast<int>(hwc.size(0)),
                  static_cast<int>(hwc.size(2)));
  std::memcpy(image.data.data(), hwc.data_ptr<float>(), image.data.size() * sizeof(float));
  return image;
}

// --mode geom: how fast the mapping network and f_geom learn the hair shape of many subjects from
// the mesh label loss alone (no synthesis, no Gaussians). The last 64 entries are held out.
int FitGeometry(gh::model::Generator& g, const gh::model::TrainOptions& o, const torch::Tensor& zs,
                const torch::Tensor& labels, const torch::Tensor& real_seg, int steps, int batch,
                double lr, double beta1) {
  const int64_t n = zs.size(0), held = std::min<int64_t>(64, n / 4), train_n = n - held;
  std::vector<torch::Tensor> params;
  for (auto& p : g->mapping->parameters()) params.push_back(p);
  for (auto& p : g->geom_hidden->parameters()) params.push_back(p);
  for (auto& p : g->geom_out->parameters()) params.push_back(p);
  torch::optim::Adam opt(params, torch::optim::AdamOptions(lr).betas({beta1, o.adam_beta2}));
  auto mesh_l1 = [&](const torch::Tensor& idx) {
    auto z = zs.index_select(0, idx), c = labels.index_select(0, idx);
    auto [w_hair, w_face] = g->Map(z, c, 1.0);
    auto [world_from_cam, k_norm] = gh::model::SplitCameraLabels(c);
    auto rendered = gh::model::RenderHeadMeshLabels(g, g->HairVertices(g->Theta(w_hair)),
                                                    world_from_cam, k_norm, o.image_res);
    return (rendered - real_seg.index_select(0, idx).to(torch::kFloat)).abs().mean();
  };
  auto held_out = [&]() {
    torch::NoGradGuard no_grad;
    return mesh_l1(torch::arange(train_n, n)).item<double>();
  };
  std::printf(
      "fit_textures: mode geom, %lld training entries, %lld held out, batch %d, lr %g, "
      "beta1 %g, %d steps\n",
      static_cast<long long>(train_n), static_cast<long long>(held), batch, lr, beta1, steps);
  std::printf("step    0  held-out mesh label L1 %.4f\n", held_out());
  gh::Timer timer;
  double running = 0;
  int count = 0;
  for (int step = 1; step <= steps; ++step) {
    auto idx = torch::randint(train_n, {batch}, torch::kLong);
    auto loss = mesh_l1(idx);
    opt.zero_grad();
    loss.backward();
    opt.step();
    running += loss.item<double>(), ++count;
    if (step % 250 == 0 || step == steps) {
      std::printf("step %4d  train mesh label L1 %.4f  held-out %.4f  %.3f s/step\n", step,
                  running / count, held_out(), timer.Seconds() / step);
      std::fflush(stdout);
      running = 0, count = 0;
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string data, templates, pca, profile, mode = "free", out = "fit";
  int steps = 300, threads = 2, entries = 0, batch = 8;
  double lr = -1.0, beta1 = -1.0, torgb_init = -1.0;
  int texture_bias = -1;  // -1: as the profile says
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--data") data = value;
    if (key == "--templates") templates = value;
    if (key == "--pca") pca = value;
    if (key == "--profile") profile = value;
    if (key == "--mode") mode = value;
    if (key == "--out") out = value;
    if (key == "--steps") steps = std::atoi(value.c_str());
    if (key == "--threads") threads = std::atoi(value.c_str());
    if (key == "--entries") entries = std::atoi(value.c_str());
    if (key == "--batch") batch = std::atoi(value.c_str());
    if (key == "--lr") lr = std::atof(value.c_str());
    if (key == "--beta1") beta1 = std::atof(value.c_str());
    if (key == "--torgb-init") torgb_init = std::atof(value.c_str());
    if (key == "--texture-bias") texture_bias = value == "true" ? 1 : 0;
  }
  if (data.empty() || templates.empty() || pca.empty() || profile.empty() ||
      (mode != "free" && mode != "net" && mode != "geom")) {
    std::fprintf(stderr,
                 "usage: fit_textures --data DIR --templates DIR --pca DIR --profile JSON "
                 "[--mode free|net|geom] [--steps N] [--lr L] [--beta1 B] [--out PREFIX] "
                 "[--torgb-init X] [--texture-bias true|false] [--entries N] [--batch B]\n");
    return 2;
  }
  try {
    torch::manual_seed(0);
    torch::set_num_threads(threads);
    gh::model::TrainOptions o;
    gh::model::from_json(gh::ReadConfigFile(profile), o);
    if (lr < 0) lr = mode == "free" ? 0.01 : o.g_lr;
    if (beta1 < 0) beta1 = mode == "free" ? 0.9 : o.adam_beta1;
    const gh::io::Dataset dataset = gh::io::ReadDataset(data);
    const int n = entries > 0 ? std::min<int>(entries, dataset.entries.size())
                              : static_cast<int>(dataset.entries.size());
    std::vector<torch::Tensor> rgb(n), mask(n), seg(n), z(n), label(n);
    for (int e = 0; e < n; ++e) {
      gh::model::LoadEntry(dataset, e, o.image_res, &rgb[e], &mask[e], &seg[e]);
      z[e] = gh::model::EntryLatent(dataset, e);
      label[e] = gh::model::EntryLabel(dataset, e);
    }
    auto real_rgb = torch::stack(rgb), real_mask = torch::stack(mask), real_seg = torch::stack(seg);
    auto labels = torch::stack(label), zs = torch::stack(z);
    auto [wfc, k] = gh::model::SplitCameraLabels(labels);

    gh::model::GeneratorConfig config = gh::model::GeneratorConfigFromOptions(o);
    if (torgb_init > 0) config.torgb_init = torgb_init;
    if (texture_bias >= 0) config.texture_bias = texture_bias == 1;
    gh::model::Generator g(config,
                           gh::model::LoadGeneratorAssets(templates, pca, config.texture_res));
    if (mode == "geom") return FitGeometry(g, o, zs, labels, real_seg, steps, batch, lr, beta1);
    const int t = config.texture_res;
    auto face_tex = torch::zeros({1, gh::model::kTextureChannels, t, t}, torch::requires_grad());
    auto hair_tex = torch::zeros({1, gh::model::kTextureChannels, t, t}, torch::requires_grad());
    // Free theta in f_geom's unit (standard deviations of the PCA coefficients), so that one
    // learning rate suits the textures and the hair shape, as in training.
    auto theta = torch::zeros({1, g->config().pca_components}, torch::requires_grad());
    std::vector<torch::Tensor> params;
    if (mode == "free") {
      params = {face_tex, hair_tex, theta};
      // The offset heads map the raw position channels; free textures train them too.
      for (auto& p : g->face_offset_head->parameters()) params.push_back(p);
      for (auto& p : g->hair_offset_head->parameters()) params.push_back(p);
    } else {
      params = g->parameters();
    }
    torch::optim::Adam opt(params, torch::optim::AdamOptions(lr).betas({beta1, o.adam_beta2}));
    std::printf(
        "fit_textures: mode %s, %d entries at %d px, textures %d^2 (%d face + %d hair "
        "Gaussians), lr %g, beta1 %g, %d steps\n",
        mode.c_str(), n, o.image_res, t, g->config().face_texels, g->config().hair_texels, lr,
        beta1, steps);
    const auto weights = gh::model::GeneratorTermWeights(o);
    gh::Timer timer;
    gh::model::RenderedBatch r;
    for (int step = 0; step <= steps; ++step) {
      gh::model::GeneratorOutput gen;
      if (mode == "free") {
        gen = g->FromTextures(face_tex.expand({n, -1, -1, -1}), hair_tex.expand({n, -1, -1, -1}),
                              (theta * g->theta_scale).expand({n, -1}));
      } else {
        gh::model::SynthesisControl control;
        control.noise_mode = gh::model::NoiseMode::kConst;
        gen = g->forward(zs, labels, 1.0, control);
      }
      r = gh::model::RenderGenerated(g, gen, wfc, k, o.image_res, true);
      const auto terms = gh::model::GeneratorTerms(gen, r, real_rgb, real_mask, real_seg, o);
      auto loss = torch::zeros({});
      for (const auto& [name, value] : terms) loss = loss + weights.at(name) * value;
      const torch::Tensor& l1 = terms.at("rgb");
      if (step % 25 == 0 || step == steps) {
        const double psnr = gh::model::Psnr(r.rgb.detach(), real_rgb).mean().item<double>();
        const double iou = MeanMaskIou(r.mask.detach(), real_mask);
        std::printf(
            "step %4d  rgb L1 %.4f  PSNR %.2f  mask IoU %.3f  mesh label L1 %.4f  loss %.4f  "
            "%.2f s/step\n",
            step, l1.item<double>(), psnr, iou, terms.at("seg_mesh").item<double>(),
            loss.item<double>(), step ? timer.Seconds() / step : 0.0);
        std::fflush(stdout);
      }
      if (step == steps) break;
      opt.zero_grad();
      loss.backward();
      opt.step();
    }
    for (int e = 0; e < n; ++e) {
      gh::WriteImage(out + "_" + std::to_string(e) + ".png",
                     gh::MakeGrid({ToImage(real_rgb[e]), ToImage(r.rgb[e])}, 2));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fit_textures: %s\n", e.what());
    return 1;
  }
  return 0;
}
