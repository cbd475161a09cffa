#pragma once
// The 3DGH training objective's terms (paper sec. 3.3) and image metrics.
#include <torch/torch.h>

namespace gh::model {

// 10 |s - s_min| below s_min plus (s - s_max)^2 above s_max, per axis, in mm; mean over Gaussians
// and axes (the mean keeps the weight independent of the texture size).
torch::Tensor ScaleRangePenalty(const torch::Tensor& scales_world, double scale_min_mm,
                                double scale_max_mm);
// Mean over Gaussians of ||dp||_2 in mm. The paper writes a sum; a mean keeps lambda_pos = 0.1
// meaning the same at 64^2 and 256^2 textures (summed over the paper profile's 74K Gaussians it
// would outweigh every other term).
torch::Tensor OffsetNormMm(const torch::Tensor& offsets_world);
// Cross-entropy of rendered class probabilities seg [B,3,H,W] against labels [B,H,W] (int64).
torch::Tensor SegCrossEntropy(const torch::Tensor& seg_probs, const torch::Tensor& labels);
// A region's mean colour counts from this many pixels on, in the training term below and in the
// fidelity metric's colour figures alike.
constexpr int64_t kMinColourRegionPixels = 16;
// Squared RGB distance between the mean colour of rgb [B,3,H,W] and of real_rgb within each of the
// teacher's face and hair regions (labels [B,H,W], int64; 1 face, 2 hair), both means taken over
// the teacher's pixels of the region; regions under min_pixels pixels are left out. Averaged over
// the images and both regions. A seed's skin tone and hair colour are global: this term weighs a
// rare colour drawn wrong (grey hair drawn dark) by its error, where the per-pixel L1 weighs every
// pixel's error alike and so keeps the common colour while the student cannot yet tell the rare
// one.
torch::Tensor RegionMeanColourError(const torch::Tensor& rgb, const torch::Tensor& real_rgb,
                                    const torch::Tensor& labels, int64_t min_pixels);
// GGHead's uv total variation: mean |d uv| over horizontal and vertical pixel pairs where both
// pixels are covered (mask > 0.05) and show the same branch (argmax of seg), so the jump between
// the two UV layouts at the hair line is not penalised. Averaged per image, then over the batch.
torch::Tensor UvTotalVariation(const torch::Tensor& uv, const torch::Tensor& mask,
                               const torch::Tensor& seg_probs);

// PSNR (dB) of images in [0,1] per sample [B] (a training run's progress; the held-out metrics
// are eval/fidelity.h's).
torch::Tensor Psnr(const torch::Tensor& a, const torch::Tensor& b);

}  // namespace gh::model
