#pragma once
// `train`: the trainer (model/trainer.h) with the held-out fidelity of each snapshot
// (eval/fidelity.h) written to metric-fidelity.jsonl.
#include "model/distributed.h"
#include "model/train.h"

namespace gh::model {

// Trains as one process of the data-parallel job that the environment describes (torchrun or
// Slurm variables, see DistributedEnvFromEnvironment; a single process when they are absent).
TrainSummary RunTrain(const TrainOptions& options);
// Trains as process env.rank of env.world_size: each takes its slice of every global batch
// (options.batch must be a multiple of world_size), gradients are averaged, rank 0 writes files.
TrainSummary RunTrain(const TrainOptions& options, const DistributedEnv& env);

}  // namespace gh::model
