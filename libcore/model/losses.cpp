#include "model/losses.h"

#include "base/camera.h"

namespace gh::model {

using torch::indexing::Slice;

torch::Tensor ScaleRangePenalty(const torch::Tensor& scales_world, double scale_min_mm,
                                double scale_max_mm) {
  auto s = scales_world / kWorldUnitsPerMm;
  auto below = 10.0 * (scale_min_mm - s).clamp_min(0.0);
  auto above = (s - scale_max_mm).clamp_min(0.0).square();
  return (below + above).mean();
}

torch::Tensor OffsetNormMm(const torch::Tensor& offsets_world) {
  // sqrt with a floor: the norm's gradient is undefined at the zero offsets we start from.
  return ((offsets_world / kWorldUnitsPerMm).square().sum(-1) + 1e-8).sqrt().mean();
}

torch::Tensor SegCrossEntropy(const torch::Tensor& seg_probs, const torch::Tensor& labels) {
  auto p = seg_probs.gather(1, labels.unsqueeze(1)).squeeze(1);
  return -torch::log(p.clamp_min(1e-6)).mean();
}

torch::Tensor RegionMeanColourError(const torch::Tensor& rgb, const torch::Tensor& real_rgb,
                                    const torch::Tensor& labels, int64_t min_pixels) {
  TORCH_CHECK(rgb.dim() == 4 && rgb.sizes() == real_rgb.sizes(), "RegionMeanColourError: shapes");
  TORCH_CHECK(labels.dim() == 3 && labels.size(0) == rgb.size(0) && labels.size(1) == rgb.size(2) &&
                  labels.size(2) == rgb.size(3),
              "RegionMeanColourError: labels shape");
  torch::Tensor total = torch::zeros({}, rgb.options());
  for (int64_t label : {1, 2}) {
    const auto weight = (labels == label).unsqueeze(1).to(rgb.scalar_type());  // [B,1,H,W]
    const auto pixels = weight.sum({1, 2, 3});                                 // [B]
    const auto keep = (pixels >= static_cast<double>(min_pixels)).to(rgb.scalar_type());
    const auto denom = pixels.clamp_min(1.0).unsqueeze(1);         // [B,1]
    const auto mean_student = (rgb * weight).sum({2, 3}) / denom;  // [B,3]
    const auto mean_teacher = (real_rgb * weight).sum({2, 3}) / denom;
    total = total + ((mean_student - mean_teacher).square().sum(1) * keep).mean();
  }
  return 0.5 * total;
}

torch::Tensor UvTotalVariation(const torch::Tensor& uv, const torch::Tensor& mask,
                               const torch::Tensor& seg_probs) {
  torch::Tensor valid, label;
  {
    torch::NoGradGuard no_grad;
    valid = mask.squeeze(1) > 0.05;
    label = seg_probs.argmax(1);
  }
  auto pair_term = [&](int dim) {
    const int64_t n = uv.size(dim + 1);
    auto a = uv.narrow(dim + 1, 0, n - 1), b = uv.narrow(dim + 1, 1, n - 1);
    auto keep = valid.narrow(dim, 0, n - 1) & valid.narrow(dim, 1, n - 1) &
                (label.narrow(dim, 0, n - 1) == label.narrow(dim, 1, n - 1));
    auto weight = keep.unsqueeze(1).to(uv.scalar_type());
    // Per image, then the batch mean: a data-parallel slice gives the same mean of its images.
    const std::vector<int64_t> dims = {1, 2, 3};
    return (((a - b).abs() * weight).sum(dims) / (2.0 * weight.sum(dims)).clamp_min(1.0)).mean();
  };
  return pair_term(2) + pair_term(1);  // along x (width) and along y (height)
}

torch::Tensor Psnr(const torch::Tensor& a, const torch::Tensor& b) {
  auto mse = (a - b).square().flatten(1).mean(1).clamp_min(1e-10);
  return -10.0 * torch::log10(mse);
}

}  // namespace gh::model
