#pragma once
// `train`: the 3DGH objective (paper sec. 3.3) on a teacher dataset, in a StyleGAN-style run
// folder: training_options.json, log.txt, stats.jsonl (one line per tick), reals.png,
// fakes<kimg>.png, network-snapshot-<kimg>.pt (G, G_ema, D, optimiser states, step, options),
// metric-fidelity.jsonl. `resume` continues from the newest snapshot exactly.
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/fileio.h"
#include "geom/pca.h"
#include "model/distributed.h"
#include "model/generator.h"
#include "model/train_options.h"

namespace gh::model {

// What a finished (or resumed and finished) run reports.
struct TrainSummary {
  long steps = 0;             // optimisation steps done in total
  double kimg = 0.0;          // thousands of images seen
  double seconds = 0.0;       // wall time of this invocation
  double sec_per_step = 0.0;  // mean over this invocation
  std::string last_snapshot;  // path of the final snapshot
  Json final_stats;           // the last stats.jsonl line
  Json final_metrics;         // the last metric-fidelity.jsonl line (empty if none)
};

// Trains as one process of the data-parallel job that the environment describes (torchrun or
// Slurm variables, see DistributedEnvFromEnvironment; a single process when they are absent).
TrainSummary RunTrain(const TrainOptions& options);
// Trains as process env.rank of env.world_size: each takes its slice of every global batch
// (options.batch must be a multiple of world_size), gradients are averaged, rank 0 writes files.
TrainSummary RunTrain(const TrainOptions& options, const DistributedEnv& env);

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

// The linear hair model of a PCA as mean + basis (read off the model at theta = 0 and unit
// vectors).
HairBasis HairBasisFromPca(const HairPca& pca);

// Snapshots. LoadGenerator returns the EMA generator of a snapshot (eval mode) on `device`.
Generator LoadGenerator(const std::string& snapshot_path,
                        const torch::Device& device = torch::kCPU);
// The newest network-snapshot-*.pt in `dir` ("" if none).
std::string FindLatestSnapshot(const std::string& dir);

// Batch of a generator sampled for viewing: z from seeds, camera labels [B,25].
torch::Tensor LatentsFromSeeds(const std::vector<uint32_t>& seeds);

}  // namespace gh::model
