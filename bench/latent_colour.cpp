// How fast does the generator learn what the latent decides? The teacher's mean face and hair
// colour of each entry of a data set (one view per subject) are the targets; the generator of a
// training profile is trained on them alone and the held-out entries (the last --held) are scored
// with the fidelity metric's figures: luma correlation and colour error / spread of the mean
// colour per region. Isolates the path z -> w -> styles -> texture colour from the renderer
// (--target texture: every texel of G_face (G_hair) is pulled toward the seed's face (hair)
// colour) or keeps it (--target render: train's reconstruction terms, no discriminator; the
// scores are then the rendered colours in the teacher's regions; --target style: as texture, with
// the teacher's albedos, StyleFromLatent's skin and hair colour, for --subjects seeds or, with
// --subjects 0, fresh seeds every step: how many subjects the path needs, the data set's size
// aside; the data set gives only the cameras).
//   latent_colour --data DIR --templates DIR --pca DIR --profile JSON [--target texture|render]
//                 [--train all|mapping|synthesis|torgb] [--steps 600] [--batch B] [--lr L]
//                 [--entries N] [--held 128] [--swap-prob P] [--face-drop P] [--psi-eval X]
//                 [--mapping-lr-mult M] [--z-dim Z] [--ema-kimg K] [--threads 1]
//                 [--subjects N (--target style)] [--hair-only true] [--readout texture|linear|mlp]
//                 [--l2 K] [--lambda-rgb-l2 L] [--lr-group NAME_PART --lr-group-mult M]
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

#include "base/config.h"
#include "base/error.h"
#include "base/log.h"
#include "base/rng.h"
#include "io/dataset.h"
#include "latent_colour_entries.h"
#include "model/data.h"
#include "model/generator.h"
#include "model/snapshot.h"
#include "model/train.h"

namespace {

using latent_colour::Concat;
using latent_colour::Entries;
using latent_colour::LoadEntries;
using latent_colour::Luma;
using latent_colour::RegionColour;
using latent_colour::Score;
using latent_colour::SeedRange;
using latent_colour::StyleEntries;

using torch::indexing::Slice;

struct Args {
  std::string data, templates, pca, profile, target = "texture", train = "all";
  int steps = 600, batch = -1, entries = 0, held = 128, threads = 1, report = 100;
  double lr = -1.0, swap_prob = 0.0, face_drop = 0.0, psi_eval = 1.0, mapping_lr_mult = -1.0;
  double ema_kimg = 0.0;  // 0: no EMA generator scored
  double beta1 = -1.0;
  double torgb_init = -1.0;  // > 0: the generator's initial ToRGB weight scale replaced
  std::string lr_group;      // parameters whose name contains this get lr * lr_group_mult
  double lr_group_mult = 1.0;
  double l2 = 0.0;              // texture / style targets: weight of a squared-error term beside L1
  double lambda_rgb_l2 = -1.0;  // >= 0: the profile's lambda_rgb_l2 replaced (--target render)
  int z_dim = 0;                // > 0: the profile's z_dim replaced
  int subjects = -1;            // --target style: training seeds 0..N-1; 0: fresh seeds every step
  bool grad_shares = false;
  bool hair_only = false;           // texture / style targets: the face's term left out
  std::string readout = "texture";  // "linear": see HeadColour
  std::string score = "render";     // --target render: scored by rendered colours (render: in the
                                    // teacher's regions, own: in the student's) or by texel colours
  std::string network;              // a snapshot to probe instead of training
};

// The parameters --train names, split into those whose name contains `group` (second) and the
// others (first).
std::pair<std::vector<torch::Tensor>, std::vector<torch::Tensor>> TrainedParameters(
    gh::model::Generator& g, const std::string& which, const std::string& group) {
  std::pair<std::vector<torch::Tensor>, std::vector<torch::Tensor>> params;
  for (auto& p : g->named_parameters()) {
    const std::string& name = p.key();
    const bool mapping = name.rfind("mapping.", 0) == 0;
    const bool synthesis = name.rfind("g_face.", 0) == 0 || name.rfind("g_hair.", 0) == 0;
    const bool torgb = name.find("_torgb.") != std::string::npos;
    if (which == "all" || (which == "mapping" && mapping) || (which == "synthesis" && synthesis) ||
        (which == "torgb" && torgb)) {
      const bool grouped = !group.empty() && name.find(group) != std::string::npos;
      (grouped ? params.second : params.first).push_back(p.value());
    }
  }
  return params;
}

// Mean activated colour of each branch's Gaussians [B,3]: G_face -> face, G_hair -> hair.
torch::Tensor BranchColour(const gh::model::GeneratorOutput& gen, int label) {
  return (label == 1 ? gen.face.rgb : gen.hair.rgb).mean(1);
}

struct Model {
  gh::model::Generator g{nullptr};
  gh::model::TrainOptions o;
  torch::nn::Linear head{nullptr};  // --readout linear / mlp: the hair colour read from w_hair
  gh::model::MappingNetwork z_mapping{nullptr};  // --readout mlp
};

// --readout linear: the seed's hair colour as a linear map of w_hair with the texture's colour
// activation, bypassing G_hair (what the mapping network alone gives). 0.1: w_hair's entries are
// ~8 at initialisation, which would saturate the tanh.
// --readout mlp: the same with a mapping network of the profile's shape that sees z alone (no
// camera), trained from its own initialisation.
torch::Tensor HeadColour(Model& m, const torch::Tensor& z, const torch::Tensor& c) {
  auto w_hair = m.z_mapping
                    ? m.z_mapping->forward(z.narrow(1, 0, m.o.z_dim), {}).narrow(1, 0, m.o.w_dim)
                    : m.g->Map(z, c, 1.0).first;
  return 0.5 + 0.5 * torch::tanh(m.head->forward(0.1 * w_hair));
}

// Held-out scores of a generator: face and hair (luma corr, error / spread).
std::string Evaluate(Model& m, gh::model::Generator& g, const Entries& d, int64_t first,
                     const Args& a) {
  torch::NoGradGuard no_grad;
  g->eval();
  const int64_t n = d.z.size(0) - first;
  auto z = d.z.narrow(0, first, n), c = d.labels.narrow(0, first, n);
  gh::model::SynthesisControl control;
  control.noise_mode = gh::model::NoiseMode::kConst;
  auto gen = g->forward(z, c, a.psi_eval, control);
  torch::Tensor predicted[3];
  if (a.target == "render" && a.score != "texel") {
    auto [wfc, k] = gh::model::SplitCameraLabels(c);
    auto r = gh::model::RenderGenerated(g, gen, wfc, k, m.o.image_res, false);
    // "render": in the teacher's regions; "own": in the student's (as the fidelity metric).
    auto regions = a.score == "own" ? r.seg.argmax(1) : d.seg.narrow(0, first, n);
    for (int l : {1, 2}) predicted[l] = RegionColour(r.rgb, regions, l).first;
  } else {
    for (int l : {1, 2}) predicted[l] = BranchColour(gen, l);
    if (m.head) predicted[2] = HeadColour(m, z, c);
  }
  std::string text;
  for (int l : {1, 2}) {
    auto [corr, ratio] =
        Score(predicted[l], d.colour[l].narrow(0, first, n), d.present[l].narrow(0, first, n));
    char part[96];
    std::snprintf(part, sizeof(part), "  %s luma corr %.3f err/spread %.3f",
                  l == 1 ? "face" : "hair", corr, ratio);
    text += part;
  }
  // The mean luma of each region, student / teacher: a bias (say hair drawn lighter than the
  // teacher's, through the white background behind semi-transparent hair) shows here.
  for (int l : {1, 2}) {
    auto keep = d.present[l].narrow(0, first, n).nonzero().view(-1);
    char part[96];
    std::snprintf(
        part, sizeof(part), "  %s mean luma %.3f / %.3f", l == 1 ? "face" : "hair",
        Luma(predicted[l].index_select(0, keep)).mean().item<double>(),
        Luma(d.colour[l].narrow(0, first, n).index_select(0, keep)).mean().item<double>());
    text += part;
  }
  // The rare light hair (grey, 5-11 % of seeds, and the lightest blond): does the student
  // follow it, or only the smooth part of the palette?
  auto teacher_luma = Luma(d.colour[2].narrow(0, first, n)), student_luma = Luma(predicted[2]);
  auto light = teacher_luma > 0.45;
  if (light.any().item<bool>()) {
    char part[128];
    std::snprintf(part, sizeof(part), "  light hair (%lld): luma %.3f, teacher %.3f",
                  static_cast<long long>(light.sum().item<int64_t>()),
                  student_luma.index({light}).mean().item<double>(),
                  teacher_luma.index({light}).mean().item<double>());
    text += part;
  }
  g->train();
  return text;
}

// The loss of one batch: texel colours against the seed's region colours, or train's terms.
torch::Tensor BatchLoss(Model& m, const Entries& d, const torch::Tensor& idx, const Args& a) {
  auto z = d.z.index_select(0, idx), c = d.labels.index_select(0, idx);
  const int64_t b = idx.size(0);
  // Pose conditioning as in train: the mapping sees another sample's camera with swap_prob.
  auto swap = torch::rand({b, 1}) < a.swap_prob;
  auto c_cond = torch::where(swap, c.roll(1, 0), c);
  gh::model::SynthesisControl control;
  control.drop_face = torch::rand({b}) < a.face_drop;
  auto gen = m.g->forward(z, c_cond, 1.0, control);
  if (a.target == "texture" || a.target == "style") {
    auto loss = torch::zeros({});
    for (int l : {1, 2}) {
      if (a.hair_only && l == 1) continue;
      auto rgb = l == 1 ? gen.face.rgb : gen.hair.rgb;  // [B,N,3]
      if (m.head && l == 2) rgb = HeadColour(m, z, c_cond).unsqueeze(1);
      auto target = d.colour[l].index_select(0, idx).unsqueeze(1);
      auto keep = d.present[l].index_select(0, idx).view({b, 1, 1}).to(rgb.dtype());
      const auto diff = rgb - target;
      loss = loss + ((diff.abs() + a.l2 * diff.square()) * keep).mean();
    }
    return loss;
  }
  auto [wfc, k] = gh::model::SplitCameraLabels(c);
  auto r = gh::model::RenderGenerated(m.g, gen, wfc, k, m.o.image_res, m.o.lambda_seg_mesh > 0);
  const auto terms =
      gh::model::GeneratorTerms(gen, r, d.rgb.index_select(0, idx), d.mask.index_select(0, idx),
                                d.seg.index_select(0, idx), m.o);
  const auto weights = gh::model::GeneratorTermWeights(m.o);
  auto loss = torch::zeros({});
  for (const auto& [name, value] : terms) loss = loss + weights.at(name) * value;
  return loss;
}

// --grad-shares: the gradient norm each of train's terms sends to the mapping, G_face and G_hair
// on one batch (which term the per-parameter normalisation of Adam is dominated by).
void GradientShares(Model& m, const Entries& d, const Args& a) {
  auto idx = torch::arange(std::min<int64_t>(16, d.z.size(0)));
  auto z = d.z.index_select(0, idx), c = d.labels.index_select(0, idx);
  gh::model::SynthesisControl control;
  auto gen = m.g->forward(z, c, 1.0, control);
  auto [wfc, k] = gh::model::SplitCameraLabels(c);
  auto r = gh::model::RenderGenerated(m.g, gen, wfc, k, m.o.image_res, true);
  auto terms =
      gh::model::GeneratorTerms(gen, r, d.rgb.index_select(0, idx), d.mask.index_select(0, idx),
                                d.seg.index_select(0, idx), m.o);
  const auto weights = gh::model::GeneratorTermWeights(m.o);
  for (const auto& [name, value] : terms) {
    std::printf("grad of %-9s x %-6g:", name.c_str(), weights.at(name));
    for (const char* part : {"mapping", "g_face", "g_hair", "geom"}) {
      std::vector<torch::Tensor> params;
      for (auto& p : m.g->named_parameters())
        if (p.key().rfind(part, 0) == 0) params.push_back(p.value());
      auto grads = torch::autograd::grad({weights.at(name) * value}, params, {}, true, false, true);
      double sq = 0;
      for (auto& g : grads)
        if (g.defined()) sq += g.square().sum().item<double>();
      std::printf("  %s %.3e", part, std::sqrt(sq));
    }
    std::printf("\n");
  }
}

// --train ridge: the best linear map z -> region colour (ridge regression on the training
// entries), a reference for what the training entries allow.
void RidgeReference(const Entries& d, int64_t first, double lambda, bool camera) {
  auto x = torch::cat({d.z, torch::ones({d.z.size(0), 1})}, 1).to(torch::kDouble);
  if (camera) x = torch::cat({x, d.labels.to(torch::kDouble)}, 1);
  std::string text;
  for (int l : {1, 2}) {
    auto keep = d.present[l].narrow(0, 0, first).nonzero().view(-1);
    auto xt = x.narrow(0, 0, first).index_select(0, keep);
    auto yt = d.colour[l].narrow(0, 0, first).index_select(0, keep).to(torch::kDouble);
    auto gram = xt.t().mm(xt) + lambda * torch::eye(x.size(1), torch::kDouble);
    auto coef = torch::linalg_solve(gram, xt.t().mm(yt));
    auto predicted = x.narrow(0, first, x.size(0) - first).mm(coef).to(torch::kFloat);
    auto [corr, ratio] = Score(predicted, d.colour[l].narrow(0, first, x.size(0) - first),
                               d.present[l].narrow(0, first, x.size(0) - first));
    std::printf("ridge %g%s  %s luma corr %.3f err/spread %.3f\n", lambda,
                camera ? " (z, camera)" : " (z)", l == 1 ? "face" : "hair", corr, ratio);
  }
}

// Share of a tensor's variation [B, ...] that differs between seeds: the per-seed standard
// deviation of each element over the root mean square of the element, averaged (a dominant constant
// makes it small even when the seeds differ).
double SeedShare(const torch::Tensor& x) {
  auto flat = x.flatten(1).to(torch::kDouble);
  return (flat.std(0) / flat.square().mean(0).sqrt().clamp_min(1e-12)).mean().item<double>();
}

// --network SNAPSHOT: where a trained generator's per-seed signal goes (held-out entries).
void Probe(gh::model::Generator& g, const Entries& d, int64_t first) {
  torch::NoGradGuard no_grad;
  const int64_t n = d.z.size(0) - first;
  auto z = d.z.narrow(0, first, n), c = d.labels.narrow(0, first, n);
  auto [w_hair, w_face] = g->Map(z, c, 1.0);
  gh::model::SynthesisControl control;
  control.noise_mode = gh::model::NoiseMode::kConst;
  auto gen = g->Synthesize(w_hair, w_face, control);
  using torch::indexing::Slice;
  auto colour = [](const torch::Tensor& t) { return t.index({Slice(), Slice(10, 13)}); };
  std::printf("seed share: w_face %.3f  w_hair %.3f  face colour raw %.3f  hair colour raw %.3f\n",
              SeedShare(w_face), SeedShare(w_hair), SeedShare(colour(gen.face_texture)),
              SeedShare(colour(gen.hair_texture)));
  std::printf(
      "            face rgb %.3f  hair rgb %.3f  |w_face mean| %.3f  w_face seed std %.3f\n",
      SeedShare(gen.face.rgb), SeedShare(gen.hair.rgb), w_face.mean(0).norm().item<double>(),
      w_face.std(0).norm().item<double>());
}

int Run(const Args& a) {
  Model m;
  gh::model::from_json(gh::ReadConfigFile(a.profile), m.o);
  if (a.mapping_lr_mult > 0) m.o.mapping_lr_mult = a.mapping_lr_mult;
  if (a.z_dim > 0) m.o.z_dim = a.z_dim;
  if (a.lambda_rgb_l2 >= 0) m.o.lambda_rgb_l2 = a.lambda_rgb_l2;
  const double lr = a.lr > 0 ? a.lr : m.o.g_lr;
  if (a.beta1 >= 0) m.o.adam_beta1 = a.beta1;
  const int batch = a.batch > 0 ? a.batch : m.o.batch;
  const gh::io::Dataset dataset = gh::io::ReadDataset(a.data);
  const int n = a.entries > 0 ? std::min<int>(a.entries, dataset.entries.size())
                              : static_cast<int>(dataset.entries.size());
  const Entries images = LoadEntries(dataset, n, m.o.image_res);
  const bool style = a.target == "style", fresh = style && a.subjects == 0;
  // --target style: held-out seeds from 5,000,000 on, training seeds from 0 (fresh: 10,000,000).
  // The held-out seeds' cameras are drawn from a fixed seed, so every run scores the same views.
  Entries held_style;
  torch::manual_seed(1);
  if (style) held_style = StyleEntries(SeedRange(5000000, a.held), images.labels);
  const Entries d = !style ? images
                    : fresh
                        ? held_style
                        : Concat(StyleEntries(SeedRange(0, a.subjects), images.labels), held_style);
  const int64_t train_n = !style ? n - a.held : fresh ? 0 : a.subjects;
  uint32_t next_fresh_seed = 10000000;
  if (a.train == "ridge") {
    for (bool camera : {false, true})
      for (double lambda : {1.0, 10.0, 100.0}) RidgeReference(d, train_n, lambda, camera);
    return 0;
  }
  auto config = gh::model::GeneratorConfigFromOptions(m.o);
  if (a.torgb_init > 0) config.torgb_init = a.torgb_init;
  const auto assets = gh::model::LoadGeneratorAssets(a.templates, a.pca, config.texture_res);
  torch::manual_seed(0);
  m.g = gh::model::Generator(config, assets);
  Probe(m.g, d, train_n);
  if (!a.network.empty()) {
    m.g = gh::model::LoadGenerator(a.network);
    Probe(m.g, d, train_n);
    std::printf("snapshot%s\n", Evaluate(m, m.g, d, train_n, a).c_str());
    return 0;
  }
  gh::model::Generator ema(config, assets);
  gh::model::EmaUpdate(*ema, *m.g, 0.0);
  ema->eval();
  auto [trained, grouped] = TrainedParameters(m.g, a.train, a.lr_group);
  if (!a.lr_group.empty() && grouped.empty()) {
    throw gh::Error("--lr-group '" + a.lr_group + "' names no trained parameter");
  }
  if (a.readout != "texture") {
    m.head = torch::nn::Linear(m.o.w_dim, 3);
    for (auto& p : m.head->parameters()) trained.push_back(p);
  }
  if (a.readout == "mlp") {
    m.z_mapping = gh::model::MappingNetwork(m.o.z_dim, 0, m.o.w_dim, 2, m.o.mapping_layers,
                                            m.o.mapping_lr_mult, 0.998, m.o.mapping_normalize_z);
    for (auto& p : m.z_mapping->parameters()) trained.push_back(p);
  }
  const auto adam = torch::optim::AdamOptions(lr).betas({m.o.adam_beta1, m.o.adam_beta2});
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(trained, std::make_unique<torch::optim::AdamOptions>(adam));
  if (!grouped.empty()) {
    auto options = std::make_unique<torch::optim::AdamOptions>(adam);
    options->lr(lr * a.lr_group_mult);
    groups.emplace_back(grouped, std::move(options));
    std::printf("lr x %g for %zu tensors matching '%s'\n", a.lr_group_mult, grouped.size(),
                a.lr_group.c_str());
  }
  torch::optim::Adam opt(std::move(groups), adam);
  std::printf(
      "latent_colour: target %s, train %s, %lld entries%s (%d held out), batch %d, lr %g, "
      "mapping_lr_mult %g, swap %g, face drop %g, psi %g\n",
      a.target.c_str(), a.train.c_str(), static_cast<long long>(train_n),
      fresh ? " (fresh seeds every step)" : "", a.held, batch, lr, m.o.mapping_lr_mult, a.swap_prob,
      a.face_drop, a.psi_eval);
  if (a.grad_shares && !style) GradientShares(m, d, a);
  std::printf("step %4d%s\n", 0, Evaluate(m, m.g, d, train_n, a).c_str());
  gh::Timer timer;
  for (int step = 1; step <= a.steps; ++step) {
    torch::Tensor loss;
    if (fresh) {
      loss = BatchLoss(m, StyleEntries(SeedRange(next_fresh_seed, batch), images.labels),
                       torch::arange(batch), a);
      next_fresh_seed += batch;
    } else {
      loss = BatchLoss(m, d, torch::randint(train_n, {batch}, torch::kLong), a);
    }
    opt.zero_grad();
    loss.backward();
    opt.step();
    if (a.ema_kimg > 0)
      gh::model::EmaUpdate(*ema, *m.g, std::pow(0.5, batch / (a.ema_kimg * 1000.0)));
    if (step % a.report == 0 || step == a.steps) {
      std::printf("step %4d%s  loss %.4f  %.3f s/step\n", step,
                  Evaluate(m, m.g, d, train_n, a).c_str(), loss.item<double>(),
                  timer.Seconds() / step);
      if (a.ema_kimg > 0) std::printf("      ema%s\n", Evaluate(m, ema, d, train_n, a).c_str());
      std::fflush(stdout);
    }
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  Args a;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--data") a.data = value;
    if (key == "--templates") a.templates = value;
    if (key == "--pca") a.pca = value;
    if (key == "--profile") a.profile = value;
    if (key == "--target") a.target = value;
    if (key == "--train") a.train = value;
    if (key == "--z-dim") a.z_dim = std::stoi(value);
    if (key == "--subjects") a.subjects = std::stoi(value);
    if (key == "--steps") a.steps = std::atoi(value.c_str());
    if (key == "--batch") a.batch = std::atoi(value.c_str());
    if (key == "--entries") a.entries = std::atoi(value.c_str());
    if (key == "--held") a.held = std::atoi(value.c_str());
    if (key == "--threads") a.threads = std::atoi(value.c_str());
    if (key == "--report") a.report = std::atoi(value.c_str());
    if (key == "--lr") a.lr = std::atof(value.c_str());
    if (key == "--swap-prob") a.swap_prob = std::atof(value.c_str());
    if (key == "--face-drop") a.face_drop = std::atof(value.c_str());
    if (key == "--psi-eval") a.psi_eval = std::atof(value.c_str());
    if (key == "--mapping-lr-mult") a.mapping_lr_mult = std::atof(value.c_str());
    if (key == "--ema-kimg") a.ema_kimg = std::atof(value.c_str());
    if (key == "--beta1") a.beta1 = std::atof(value.c_str());
    if (key == "--torgb-init") a.torgb_init = std::atof(value.c_str());
    if (key == "--lr-group") a.lr_group = value;
    if (key == "--lr-group-mult") a.lr_group_mult = std::atof(value.c_str());
    if (key == "--l2") a.l2 = std::atof(value.c_str());
    if (key == "--lambda-rgb-l2") a.lambda_rgb_l2 = std::atof(value.c_str());
    if (key == "--network") a.network = value;
    if (key == "--score") a.score = value;
    if (key == "--grad-shares") a.grad_shares = value == "true";
    if (key == "--hair-only") a.hair_only = value == "true";
    if (key == "--readout") a.readout = value;
  }
  if (a.data.empty() || a.templates.empty() || a.pca.empty() || a.profile.empty() ||
      (a.target != "texture" && a.target != "render" && a.target != "style") ||
      (a.target == "style" && a.subjects < 0) ||
      (a.readout != "texture" &&
       ((a.readout != "linear" && a.readout != "mlp") || a.target == "render"))) {
    std::fprintf(stderr,
                 "usage: latent_colour --data DIR --templates DIR --pca DIR --profile JSON "
                 "[--target texture|render|style] [--subjects N] [--hair-only true] "
                 "[--readout texture|linear|mlp] [--train all|mapping|synthesis|torgb] "
                 "[--steps N] "
                 "[--batch B] [--lr L] [--entries N] [--held N] [--swap-prob P] [--face-drop P] "
                 "[--psi-eval X] [--mapping-lr-mult M] [--ema-kimg K] [--threads T] [--l2 K] "
                 "[--lambda-rgb-l2 L] [--lr-group NAME_PART --lr-group-mult M]\n");
    return 2;
  }
  try {
    torch::set_num_threads(a.threads);
    return Run(a);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "latent_colour: %s\n", e.what());
    return 1;
  }
}
