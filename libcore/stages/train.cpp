#include "stages/train.h"

#include <memory>

#include "base/log.h"
#include "base/rng.h"
#include "eval/fidelity.h"
#include "model/head_renderer.h"

namespace gh::stages {
namespace {

using model::Generator;
using model::TrainOptions;

// The fidelity of the EMA generator on the options' held-out subjects at each snapshot. The
// teacher's renders are made at the first snapshot and kept.
model::SnapshotEvaluation HeldOutFidelity(const TrainOptions& o) {
  auto evaluation = std::make_shared<std::unique_ptr<eval::FidelityEvaluation>>();
  return [o, evaluation](Generator& g_ema, const torch::Device& device) {
    if (!*evaluation) {
      Timer timer;
      eval::FidelitySet set;
      set.seeds = ParseSeedList(o.eval_seeds, "eval_seeds");
      set.cameras = o.eval_cameras;
      set.resolution = o.image_res;
      set.baseline_subjects = o.baseline_subjects;
      *evaluation = std::make_unique<eval::FidelityEvaluation>(set);
      LogInfo("fidelity set: %zu held-out subjects x %d cameras (%s)", set.seeds.size(),
              set.cameras, FormatDuration(timer.Seconds()).c_str());
    }
    model::HeadRenderer renderer(g_ema, device);
    Json line;
    line["metric"] = "fidelity";
    line["results"] = (*evaluation)->Evaluate(renderer);
    line["num_views"] = (*evaluation)->Views();
    line["resolution"] = o.image_res;
    return line;
  };
}

}  // namespace

model::TrainSummary Train::Run(const TrainOptions& o) {
  return Run(o, model::DistributedEnvFromEnvironment());
}

model::TrainSummary Train::Run(const TrainOptions& o, const model::DistributedEnv& env) {
  const bool evaluate = env.rank == 0 && !o.eval_seeds.empty() && o.eval_cameras > 0;
  return model::Train(o, env, evaluate ? HeldOutFidelity(o) : model::SnapshotEvaluation());
}

}  // namespace gh::stages
