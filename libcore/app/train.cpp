#include "app/train.h"

#include <memory>

#include "base/log.h"
#include "base/rng.h"
#include "eval/fidelity.h"
#include "model/head_renderer.h"

namespace gh::model {

namespace {

// The fidelity of the EMA generator on the options' held-out subjects at each snapshot. The
// teacher's renders are made at the first snapshot and kept.
SnapshotEvaluation HeldOutFidelity(const TrainOptions& o) {
  auto evaluation = std::make_shared<std::unique_ptr<FidelityEvaluation>>();
  return [o, evaluation](Generator& g_ema, const torch::Device& device) {
    if (!*evaluation) {
      Timer timer;
      FidelitySet set;
      set.seeds = ParseSeedList(o.eval_seeds, "eval_seeds");
      set.cameras = o.eval_cameras;
      set.resolution = o.image_res;
      set.baseline_subjects = o.baseline_subjects;
      *evaluation = std::make_unique<FidelityEvaluation>(set);
      LogInfo("fidelity set: %zu held-out subjects x %d cameras (%s)", set.seeds.size(),
              set.cameras, FormatDuration(timer.Seconds()).c_str());
    }
    HeadRenderer renderer(g_ema, device);
    Json line;
    line["metric"] = "fidelity";
    line["results"] = (*evaluation)->Evaluate(renderer);
    line["num_views"] = (*evaluation)->Views();
    line["resolution"] = o.image_res;
    return line;
  };
}

}  // namespace

TrainSummary RunTrain(const TrainOptions& o) {
  return RunTrain(o, DistributedEnvFromEnvironment());
}

TrainSummary RunTrain(const TrainOptions& o, const DistributedEnv& env) {
  const bool evaluate = env.rank == 0 && !o.eval_seeds.empty() && o.eval_cameras > 0;
  return Train(o, env, evaluate ? HeldOutFidelity(o) : SnapshotEvaluation());
}

}  // namespace gh::model
