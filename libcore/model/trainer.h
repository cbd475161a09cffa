#pragma once
// The training loop of `train` (paper sec. 3.3) in a StyleGAN-style run folder: training_options
// .json, log.txt, stats.jsonl (one line per tick), reals.png, fakes<kimg>.png,
// network-snapshot-<kimg>.pt and metric-fidelity.jsonl (what the caller's per-snapshot evaluation
// returns). A resumed run continues from the newest snapshot exactly.
#include <torch/torch.h>

#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "base/fileio.h"
#include "base/log.h"
#include "base/stop_signal.h"
#include "model/data.h"
#include "model/distributed.h"
#include "model/generator.h"
#include "model/snapshot.h"
#include "model/stylegan.h"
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

// Evaluates the EMA generator (eval mode, on `device`) at each snapshot, on rank 0: the line for
// metric-fidelity.jsonl (the trainer adds kimg and step), or null for none.
using SnapshotEvaluation = std::function<Json(Generator& g_ema, const torch::Device& device)>;

// Trains as process env.rank of env.world_size (each takes its slice of every global batch, rank
// 0 writes the files); `evaluate` may be empty.
TrainSummary Train(const TrainOptions& options, const DistributedEnv& env = {},
                   const SnapshotEvaluation& evaluate = {});

class Trainer {
 public:
  // Checks the options and inputs, opens the run folder, builds (or resumes) the networks.
  Trainer(const TrainOptions& options, const DistributedEnv& env, SnapshotEvaluation evaluate);
  ~Trainer();
  TrainSummary Run();

 private:
  struct Step;  // one step's batch on the device and its random draws

  void AnnounceProcess();
  torch::Device ResolveDevice() const;
  GeneratorAssets CheckInputs();
  void OpenRunFolder();
  void BuildNetworks(const GeneratorAssets& assets);
  void OpenLogs();

  Step NextStep();
  torch::Tensor GeneratorStep(const Step& s);
  void NoteGaussians(const GeneratorOutput& gen);
  void DiscriminatorStep(const Step& s, const torch::Tensor& fake_d_in);
  torch::Tensor R1Penalty(const torch::Tensor& real_logits, const torch::Tensor& real_in);
  void UpdateEma();
  void Tick(const Step& s, bool done);
  Json StatsLine(const Step& s, double secs);
  void Snapshot();
  void StopIfRequested(bool done);

  void Log(const std::string& line);
  TrainNetworks Nets() { return {g_, g_ema_, d_, *g_opt_, *d_opt_}; }
  fs::path RunFile(const char* stem, const char* ext) const;
  [[noreturn]] void Diverged(const std::string& what) const;

  // Declared in the order of construction (and so destroyed in reverse).
  const TrainOptions o_;
  const DistributedEnv env_;
  const bool main_rank_;
  SnapshotEvaluation evaluate_;
  Timer timer_;
  StopSignalScope stop_signals_;  // SIGTERM / SIGUSR1 / Ctrl-C: snapshot and stop
  torch::Device device_{torch::kCPU};
  fs::path out_;
  std::string latest_;  // newest snapshot in out_ when the run started ("" if none)
  bool resume_ = false;
  io::Dataset dataset_;
  std::unique_ptr<DataParallel> dp_;
  int local_batch_ = 0, slice_begin_ = 0;
  std::ofstream log_file_;
  Generator g_{nullptr}, g_ema_{nullptr};
  Discriminator d_{nullptr};
  std::unique_ptr<torch::optim::Adam> g_opt_, d_opt_;
  std::vector<torch::Tensor> g_trackers_, d_trackers_;  // w_avg buffers, averaged over processes
  TrainState st_;
  long total_steps_ = 0, steps_per_tick_ = 1;
  double ema_nimg_base_ = 0.0;
  std::unique_ptr<BatchLoader> loader_;
  std::map<std::string, double> sums_;  // loss statistics of the current tick
  long tick_steps_ = 0;
  Timer tick_timer_, run_timer_;
  TrainSummary summary_;
  long saved_step_ = -1;  // step of the snapshot written last by this run
  std::ofstream stats_file_, metrics_file_;
};

}  // namespace gh::model
