#pragma once
// `train`: the 3DGH objective (paper sec. 3.3) on a teacher data set, in a StyleGAN-style run
// folder (model/trainer.h), with the held-out fidelity of each snapshot (eval/fidelity.h) in
// metric-fidelity.jsonl. Options: model/train_options.h; a profile (configs/train/<name>.json) is
// merged under --config, and flags win over both.
#include <string>

#include "base/options.h"
#include "model/distributed.h"
#include "model/train.h"
#include "model/train_options.h"

namespace gh::stages {

struct Train {
  GH_STAGE(model::TrainOptions, "train",
           "Train the 3DGH generator (dual hair/face Gaussian branches) on a teacher dataset");
  // Trains as one process of the data-parallel job that the environment describes (torchrun or
  // Slurm variables, see DistributedEnvFromEnvironment; a single process when they are absent).
  static model::TrainSummary Run(const Options& options);
  // Trains as process env.rank of env.world_size: each takes its slice of every global batch
  // (options.batch must be a multiple of world_size), gradients are averaged, rank 0 writes files.
  static model::TrainSummary Run(const Options& options, const model::DistributedEnv& env);
  static std::string FindProfile(const std::string& name) { return model::FindTrainProfile(name); }
};

}  // namespace gh::stages
