#pragma once
// What training is made of besides its loop (model/trainer.h): the generator of the options, its
// assets, the objective's terms and weights (paper eq. 7), latents of seeds. Includes the
// trainer's, the options' and the snapshots' headers.
#include <map>
#include <string>
#include <vector>

#include "geom/pca.h"
#include "model/generator.h"
#include "model/snapshot.h"
#include "model/train_options.h"
#include "model/trainer.h"

namespace gh::model {

// The generator architecture of the options (sizes of the assets are filled in later).
GeneratorConfig GeneratorConfigFromOptions(const TrainOptions& options);
// Reads face.obj / hair.obj (templates folder with its manifest) and the hair PCA folder and
// builds the generator's assets; mismatched templates and PCA are refused (InputError).
GeneratorAssets LoadGeneratorAssets(const std::string& templates_dir, const std::string& pca_dir,
                                    int texture_res);

// The generator's objective but the adversarial term, unweighted: rgb, mask, seg, seg_mesh (when
// r.mesh_labels is defined), pos, scale, uv. real_seg holds labels [B,H,W] (int64).
std::map<std::string, torch::Tensor> GeneratorTerms(
    const GeneratorOutput& gen, const RenderedBatch& r, const torch::Tensor& real_rgb,
    const torch::Tensor& real_mask, const torch::Tensor& real_seg, const TrainOptions& options);
// The weight of each term of the generator's objective (adv and those of GeneratorTerms).
std::map<std::string, double> GeneratorTermWeights(const TrainOptions& options);

// dst's parameters and buffers set to src's (modules of one architecture).
void CopyWeights(torch::nn::Module& dst, const torch::nn::Module& src);
// The EMA generator's update: parameters ema <- beta ema + (1 - beta) g, buffers copied.
void EmaUpdate(torch::nn::Module& ema, const torch::nn::Module& g, double beta);

// The factor on G's and D's learning rates at `kimg` images seen: 1, then over the last
// lr_decay_kimg falling linearly to 0 at total_kimg.
double LearningRateFactor(const TrainOptions& options, double kimg);
// The first step that draws uniformly after the hair colour balance (the first whose images begin
// at or after balance_until_kimg): -1 where the balance lasts the whole run or is off.
long BalanceEndStep(const TrainOptions& options);
// Sets the learning rate of every parameter group of an optimiser.
void SetAdamLearningRate(torch::optim::Adam& optimizer, double lr);

// The linear hair model of a PCA as mean + basis (read off the model at theta = 0 and unit
// vectors).
HairBasis HairBasisFromPca(const geom::HairPca& pca);

// Batch of a generator sampled for viewing: z from seeds [B,512].
torch::Tensor LatentsFromSeeds(const std::vector<uint32_t>& seeds);

}  // namespace gh::model
