#pragma once
// network-snapshot-<kimg>.pt of a run folder (format "3dgh.snapshot" v1): G, G_ema, D, both
// optimisers' states, the step counters and the options of the run. Written by the trainer, read
// back by a resumed run, and by render and swap (LoadGenerator: the EMA generator only).
#include <torch/torch.h>

#include <string>

#include "base/fileio.h"
#include "model/generator.h"
#include "model/stylegan.h"

namespace gh::model {

// Where a training run stands.
struct TrainState {
  long step = 0;  // optimisation steps done
  long nimg = 0;  // images seen (global batch x steps)
  int tick = 0;   // stats lines written
};

// The networks and optimisers a snapshot holds.
struct TrainNetworks {
  Generator& g;
  Generator& g_ema;
  Discriminator& d;
  torch::optim::Adam& g_opt;
  torch::optim::Adam& d_opt;
};

// Writes the snapshot atomically; `options` is recorded as text.
void SaveSnapshot(const fs::path& path, const TrainNetworks& nets, const TrainState& state,
                  const Json& options);
// Loads a snapshot into networks of the same architecture (InputError otherwise, or when the file
// is corrupt or holds non-finite weights). The tensors stay on the CPU (see MoveAdamState).
TrainState LoadSnapshot(const std::string& path, const TrainNetworks& nets);
// Adam's moment estimates to `device` (a loaded optimizer keeps them where they were read).
void MoveAdamState(torch::optim::Adam& opt, const torch::Device& device);

// The EMA generator of a snapshot (eval mode) on `device`; where asked, the options of the run
// that wrote it, as recorded (an empty object when it records none; InputError when they are not
// a JSON object).
Generator LoadGenerator(const std::string& snapshot_path, const torch::Device& device = torch::kCPU,
                        Json* run_options = nullptr);
// The newest network-snapshot-*.pt in `dir` ("" if none).
std::string FindLatestSnapshot(const std::string& dir);

}  // namespace gh::model
