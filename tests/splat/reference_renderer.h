#pragma once
// A plain, obviously correct Gaussian renderer made of dense torch operations (every Gaussian
// evaluated at every pixel, autograd for the backward pass), to check the fast kernels against.
// Same function as RenderGaussians: EWA projection with the field-of-view clamp, 0.3 px dilation,
// culling by depth range, opacity and determinant, and gsplat's compositing thresholds.
#include <torch/torch.h>

#include "splat/render.h"

namespace gh::test {

struct ReferenceOutput {
  torch::Tensor features, alpha, depth;
};

inline torch::Tensor RotationsFromQuats(const torch::Tensor& quats /*[N,4]*/) {
  const torch::Tensor q = quats / quats.norm(2, -1, true);
  const torch::Tensor w = q.select(1, 0), x = q.select(1, 1), y = q.select(1, 2),
                      z = q.select(1, 3);
  const torch::Tensor rows[3] = {
      torch::stack({1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)}, -1),
      torch::stack({2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)}, -1),
      torch::stack({2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}, -1)};
  return torch::stack({rows[0], rows[1], rows[2]}, 1);  // [N,3,3]
}

inline ReferenceOutput ReferenceRenderImage(
    const torch::Tensor& means, const torch::Tensor& quats, const torch::Tensor& scales,
    const torch::Tensor& opacities, const torch::Tensor& features,
    const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
    const torch::Tensor& background, const splat::RasterSettings& s) {
  using torch::indexing::Slice;
  const double width = s.width, height = s.height;
  const torch::Tensor rotation_wc = world_from_cam.index({Slice(0, 3), Slice(0, 3)});
  const torch::Tensor centre = world_from_cam.index({Slice(0, 3), 3});
  const torch::Tensor rotation_cw = rotation_wc.transpose(0, 1);
  const torch::Tensor mean_cam = torch::matmul(means - centre, rotation_wc);  // rows: R_cw (m - c)
  const torch::Tensor x = mean_cam.select(1, 0), y = mean_cam.select(1, 1),
                      z = mean_cam.select(1, 2);
  const torch::Tensor m = RotationsFromQuats(quats) * scales.unsqueeze(1);  // R diag(s)
  const torch::Tensor cov_world = torch::matmul(m, m.transpose(1, 2));
  const torch::Tensor cov_cam = torch::matmul(torch::matmul(rotation_cw, cov_world), rotation_wc);
  const double fx = k_norm[0][0].item<double>() * width, cx = k_norm[0][2].item<double>() * width;
  const double fy = k_norm[1][1].item<double>() * height, cy = k_norm[1][2].item<double>() * height;
  const double clamp = splat::kSplatFovClampFraction;
  const torch::Tensor u = (x / z).clamp(-(cx / fx + clamp * 0.5 * width / fx),
                                        (width - cx) / fx + clamp * 0.5 * width / fx);
  const torch::Tensor v = (y / z).clamp(-(cy / fy + clamp * 0.5 * height / fy),
                                        (height - cy) / fy + clamp * 0.5 * height / fy);
  const torch::Tensor zeros = torch::zeros_like(z);
  const torch::Tensor jac = torch::stack({torch::stack({fx / z, zeros, -fx * u / z}, -1),
                                          torch::stack({zeros, fy / z, -fy * v / z}, -1)},
                                         1);  // [N,2,3]
  const torch::Tensor cov2d = torch::matmul(torch::matmul(jac, cov_cam), jac.transpose(1, 2));
  const torch::Tensor a = cov2d.select(1, 0).select(1, 0) + s.eps2d;
  const torch::Tensor b = 0.5 * (cov2d.select(1, 0).select(1, 1) + cov2d.select(1, 1).select(1, 0));
  const torch::Tensor c = cov2d.select(1, 1).select(1, 1) + s.eps2d;
  const torch::Tensor det = a * c - b * b;
  const torch::Tensor keep =
      (z >= s.near_plane) & (z <= s.far_plane) & (opacities >= splat::kSplatMinAlpha) & (det > 0);
  const torch::Tensor idx = torch::nonzero(keep).flatten();
  const torch::Tensor order =
      idx.index_select(0, std::get<1>(z.index_select(0, idx).sort(c10::optional<bool>(true), 0)));

  const torch::Tensor ys = torch::arange(s.height, means.options()) + 0.5;
  const torch::Tensor xs = torch::arange(s.width, means.options()) + 0.5;
  const std::vector<torch::Tensor> grid = torch::meshgrid({ys, xs}, "ij");
  const torch::Tensor px = grid[1].flatten(), py = grid[0].flatten();  // [P]
  const int64_t channels = features.size(1);
  if (order.numel() == 0) {
    ReferenceOutput out;
    out.features = background.expand({s.height, s.width, channels}).clone();
    out.alpha = torch::zeros({s.height, s.width}, means.options());
    out.depth = torch::zeros({s.height, s.width}, means.options());
    return out;
  }
  const torch::Tensor zk = z.index_select(0, order);
  const torch::Tensor det_k = det.index_select(0, order);
  const torch::Tensor conic_a = c.index_select(0, order) / det_k;
  const torch::Tensor conic_b = -b.index_select(0, order) / det_k;
  const torch::Tensor conic_c = a.index_select(0, order) / det_k;
  const torch::Tensor mean_x = (fx * x / z + cx).index_select(0, order);
  const torch::Tensor mean_y = (fy * y / z + cy).index_select(0, order);
  const torch::Tensor dx = mean_x.unsqueeze(1) - px.unsqueeze(0);  // [K,P]
  const torch::Tensor dy = mean_y.unsqueeze(1) - py.unsqueeze(0);
  const torch::Tensor sigma =
      0.5 * (conic_a.unsqueeze(1) * dx * dx + conic_c.unsqueeze(1) * dy * dy) +
      conic_b.unsqueeze(1) * dx * dy;
  const torch::Tensor alpha = (opacities.index_select(0, order).unsqueeze(1) * torch::exp(-sigma))
                                  .clamp_max(splat::kSplatMaxAlpha);
  const torch::Tensor valid = (sigma >= 0) & (alpha >= splat::kSplatMinAlpha);
  // Transmittance only falls, so "stop before T would reach the threshold" is the same as keeping
  // the valid Gaussians whose inclusive transmittance stays above it.
  const torch::Tensor inclusive = torch::cumprod(1 - alpha.detach() * valid, 0);
  const torch::Tensor include = valid & (inclusive > splat::kSplatMinTransmittance);
  const torch::Tensor a_used = alpha * include;
  const torch::Tensor after = torch::cumprod(1 - a_used, 0);
  const torch::Tensor before =
      torch::cat({torch::ones_like(after.slice(0, 0, 1)), after.slice(0, 0, -1)}, 0);
  const torch::Tensor weight = a_used * before;  // [K,P]
  const torch::Tensor final_t = after[-1];
  ReferenceOutput out;
  out.features = (torch::matmul(weight.transpose(0, 1), features.index_select(0, order)) +
                  final_t.unsqueeze(1) * background.unsqueeze(0))
                     .reshape({s.height, s.width, channels});
  out.alpha = (1 - final_t).reshape({s.height, s.width});
  const torch::Tensor depth_sum = torch::matmul(weight.transpose(0, 1), zk);
  out.depth = (depth_sum / out.alpha.flatten().clamp_min(1e-6)).reshape({s.height, s.width});
  return out;
}

// Batched: one image per row of every input.
inline ReferenceOutput ReferenceRender(const torch::Tensor& means, const torch::Tensor& quats,
                                       const torch::Tensor& scales, const torch::Tensor& opacities,
                                       const torch::Tensor& features,
                                       const torch::Tensor& world_from_cam,
                                       const torch::Tensor& k_norm, const torch::Tensor& background,
                                       const splat::RasterSettings& s) {
  std::vector<torch::Tensor> f, a, d;
  for (int64_t i = 0; i < means.size(0); ++i) {
    const ReferenceOutput o =
        ReferenceRenderImage(means[i], quats[i], scales[i], opacities[i], features[i],
                             world_from_cam[i], k_norm[i], background[i], s);
    f.push_back(o.features);
    a.push_back(o.alpha);
    d.push_back(o.depth);
  }
  return {torch::stack(f), torch::stack(a), torch::stack(d)};
}

}  // namespace gh::test
