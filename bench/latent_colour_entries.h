// The entries bench/latent_colour trains and scores on (teacher images or the teacher's albedos)
// and the fidelity metric's colour figures over them; included by that bench alone.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "base/error.h"
#include "base/rng.h"
#include "io/dataset.h"
#include "model/data.h"
#include "model/train.h"
#include "teacher/style.h"

namespace latent_colour {

// Teacher images of a data set with their latents, cameras and regions' mean colours.
struct Entries {
  torch::Tensor z, labels, rgb, mask, seg;  // [N,512], [N,25], [N,3,H,W], [N,1,H,W], [N,H,W]
  torch::Tensor colour[3], present[3];      // per label 1 / 2: mean colour [N,3], pixels >= 16
};

// Mean colour [N,3] of `rgb` over the pixels where seg == label, and whether it has 16 pixels.
inline std::pair<torch::Tensor, torch::Tensor> RegionColour(const torch::Tensor& rgb,
                                                            const torch::Tensor& seg, int label) {
  auto in = (seg == label).unsqueeze(1).to(rgb.dtype());
  auto pixels = in.sum({1, 2, 3});
  return {(rgb * in).sum({2, 3}) / pixels.clamp_min(1.0).unsqueeze(1), pixels >= 16};
}

inline Entries LoadEntries(const gh::io::Dataset& dataset, int n, int res) {
  std::vector<torch::Tensor> rgb(n), mask(n), seg(n), z(n), label(n);
  for (int e = 0; e < n; ++e) {
    gh::model::LoadEntry(dataset, e, res, &rgb[e], &mask[e], &seg[e]);
    z[e] = gh::model::EntryLatent(dataset, e);
    label[e] = gh::model::EntryLabel(dataset, e);
    // The pairing train relies on: the entry's latent is its seed's.
    const auto expected = gh::model::LatentsFromSeeds({dataset.entries[e].seed})[0];
    if (!torch::allclose(z[e], expected)) throw gh::Error("latent of entry " + std::to_string(e));
  }
  Entries d;
  d.z = torch::stack(z), d.labels = torch::stack(label), d.rgb = torch::stack(rgb);
  d.mask = torch::stack(mask), d.seg = torch::stack(seg);
  for (int l : {1, 2}) std::tie(d.colour[l], d.present[l]) = RegionColour(d.rgb, d.seg, l);
  return d;
}

// --target style: the teacher's skin (label 1) and hair (label 2) albedo of each seed, with a
// camera label drawn from `cameras` [M,25] for the pose conditioning.
inline Entries StyleEntries(const std::vector<uint32_t>& seeds, const torch::Tensor& cameras) {
  Entries d;
  d.z = gh::model::LatentsFromSeeds(seeds);
  const int64_t n = static_cast<int64_t>(seeds.size());
  d.labels = cameras.index_select(0, torch::randint(cameras.size(0), {n}, torch::kLong));
  auto skin = torch::zeros({n, 3}), hair = torch::zeros({n, 3});
  for (int64_t i = 0; i < n; ++i) {
    const auto style = gh::teacher::StyleFromLatent(gh::LatentFromSeed(seeds[i]));
    for (int k = 0; k < 3; ++k) {
      skin[i][k] = style.skin_rgb[k];
      hair[i][k] = style.hair_rgb[k];
    }
  }
  d.colour[1] = skin, d.colour[2] = hair;
  for (int l : {1, 2}) d.present[l] = torch::ones({n}, torch::kBool);
  return d;
}

inline std::vector<uint32_t> SeedRange(uint32_t first, int count) {
  std::vector<uint32_t> seeds(count);
  for (int i = 0; i < count; ++i) seeds[i] = first + static_cast<uint32_t>(i);
  return seeds;
}

inline Entries Concat(const Entries& a, const Entries& b) {
  Entries d;
  d.z = torch::cat({a.z, b.z}), d.labels = torch::cat({a.labels, b.labels});
  for (int l : {1, 2}) {
    d.colour[l] = torch::cat({a.colour[l], b.colour[l]});
    d.present[l] = torch::cat({a.present[l], b.present[l]});
  }
  return d;
}

// Rec. 709 luma of each row of colours [N,3] -> [N].
inline torch::Tensor Luma(const torch::Tensor& c) {
  return c.matmul(torch::tensor({0.2126, 0.7152, 0.0722}, c.options()));
}

// Luma correlation and colour error / spread of predicted against teacher colours [N,3].
inline std::pair<double, double> Score(const torch::Tensor& predicted, const torch::Tensor& teacher,
                                       const torch::Tensor& present) {
  auto idx = present.nonzero().view(-1);
  auto p = predicted.index_select(0, idx).to(torch::kDouble);
  auto t = teacher.index_select(0, idx).to(torch::kDouble);
  const double error = (p - t).norm(2, 1).mean().item<double>();
  const double spread = (t - t.mean(0, true)).norm(2, 1).mean().item<double>();
  auto lp = Luma(p), lt = Luma(t);
  lp = lp - lp.mean(), lt = lt - lt.mean();
  const double corr = (lp * lt).sum().item<double>() /
                      (lp.norm().item<double>() * lt.norm().item<double>() + 1e-12);
  return {corr, error / spread};
}

}  // namespace latent_colour
