#include "model/trainer.h"

#include <omp.h>

#include <cmath>
#include <cstdio>

#include "base/error.h"
#include "base/test_fault.h"
#include "base/torch_device.h"
#include "io/runrecord.h"
#include "model/losses.h"
#include "model/run_files.h"
#include "model/sampling.h"
#include "model/snapshot_io.h"
#include "model/train.h"
#include "model/train_grids.h"

namespace gh::model {

namespace F = torch::nn::functional;

namespace {

// Random-number streams of step s: a pure function of (seed, s).
void SeedStep(int seed, long step) {
  torch::manual_seed(static_cast<uint64_t>(seed) * 0x9E3779B97F4A7C15ull +
                     static_cast<uint64_t>(step) * 0x2545F4914F6CDD1Dull + 1);
}

void SetRequiresGrad(torch::nn::Module& m, bool on) {
  for (auto& p : m.parameters()) p.set_requires_grad(on);
}

// Images in [-1, 1] for the discriminator: RGB and mask (PanoHead's dual discrimination).
torch::Tensor DInput(const torch::Tensor& rgb, const torch::Tensor& mask) {
  return torch::cat({rgb * 2.0 - 1.0, mask * 2.0 - 1.0}, 1);
}

// Lazy R1: the regulariser runs every r1_interval steps, so D's Adam is rescaled (StyleGAN2).
double LazyR1Scale(const TrainOptions& o) {
  return static_cast<double>(o.r1_interval) / (o.r1_interval + 1);
}

const TrainOptions& Checked(const TrainOptions& o, const DistributedEnv& env) {
  o.Check();
  GH_CHECK_OPTION(
      o.batch % env.world_size == 0, "batch",
      "must be a multiple of the number of processes (" + std::to_string(env.world_size) + ")");
  return o;
}

}  // namespace

struct Trainer::Step {
  TrainBatch batch;
  torch::Tensor labels, z, real_rgb, real_mask, real_seg;  // on the device
  torch::Tensor wfc, k;                                    // the rendering cameras
  torch::Tensor c_cond;  // the mapping's camera (another sample's with probability swap_p)
  SynthesisControl control;
  double swap_p = 0.0, blur_sigma = 0.0, lr_factor = 1.0;
};

TrainSummary Train(const TrainOptions& options, const DistributedEnv& env,
                   const SnapshotEvaluation& evaluate) {
  Trainer trainer(options, env, evaluate);
  return trainer.Run();
}

Trainer::Trainer(const TrainOptions& options, const DistributedEnv& env,
                 SnapshotEvaluation evaluate)
    : o_(Checked(options, env)),
      env_(env),
      main_rank_(env.rank == 0),  // only rank 0 talks and writes files
      evaluate_(std::move(evaluate)) {
  AnnounceProcess();
  device_ = ResolveDevice();
  torch::set_num_threads(o_.threads);
  omp_set_num_threads(o_.threads);
  const GeneratorAssets assets = CheckInputs();
  // Every process has checked its inputs; now they meet (rank 0 waits for all of them).
  dp_ = std::make_unique<DataParallel>(env_, device_);
  local_batch_ = o_.batch / env_.world_size;
  slice_begin_ = env_.rank * local_batch_;
  OpenRunFolder();
  BuildNetworks(assets);
  total_steps_ = static_cast<long>(std::ceil(o_.total_kimg * 1000.0 / o_.batch));
  steps_per_tick_ =
      std::max<long>(1, static_cast<long>(std::llround(o_.kimg_per_tick * 1000.0 / o_.batch)));
  ema_nimg_base_ = (o_.ema_kimg < 0 ? o_.batch * 10.0 / 32.0 : o_.ema_kimg) * 1000.0;
  std::vector<double> draw;  // empty: uniform
  const long balance_end = BalanceEndStep(o_);
  if (o_.balance_hair_colour > 0 && balance_end != 0) {
    std::string summary;
    draw = HairColourBalanceDraw(dataset_, o_.image_res, o_.balance_hair_colour,
                                 o_.balance_bandwidth, o_.loader_threads, &summary);
    if (balance_end > 0) summary += "; uniform from step " + std::to_string(balance_end);
    Log(summary);
  }
  loader_ = std::make_unique<BatchLoader>(
      dataset_, o_.image_res, o_.batch, static_cast<uint64_t>(o_.seed), st_.step, o_.loader_threads,
      o_.prefetch_batches, slice_begin_, local_batch_,
      static_cast<size_t>(o_.data_cache_mb * 1048576.0), std::move(draw), balance_end);
  if (resume_) summary_.last_snapshot = latest_;
  OpenLogs();
}

Trainer::~Trainer() = default;

void Trainer::AnnounceProcess() {
  if (env_.world_size > 1) {
    // One line per process, before the others fall silent: who trains which slice.
    const int local = o_.batch / env_.world_size;
    LogInfo("rank %d of %d (local rank %d, host %s): images [%d, %d) of every batch of %d",
            env_.rank, env_.world_size, env_.local_rank, io::HostName().c_str(), env_.rank * local,
            (env_.rank + 1) * local, o_.batch);
  }
  if (!main_rank_) SetQuiet(true);
  LogHeading("train");
}

// Data parallel on GPUs: process r of a node uses its own device (LOCAL_RANK) unless told one.
torch::Device Trainer::ResolveDevice() const {
  torch::Device device = ParseTorchDevice(o_.device);
  if (device.is_cuda() && !device.has_index()) {
    device = torch::Device(
        torch::kCUDA, static_cast<c10::DeviceIndex>(env_.world_size > 1 ? env_.local_rank : 0));
    if (device.index() >= static_cast<int>(torch::cuda::device_count())) {
      throw OptionError("device", "cuda for LOCAL_RANK " + std::to_string(env_.local_rank) +
                                      " but only " + std::to_string(torch::cuda::device_count()) +
                                      " CUDA device(s) are visible");
    }
  }
  return device;
}

GeneratorAssets Trainer::CheckInputs() {
  out_ = fs::path(o_.out);
  if (main_rank_) RemoveStaleTemps(out_);  // a killed snapshot's temporary file
  latest_ = FindLatestSnapshot(o_.out);
  if (!latest_.empty() && !o_.resume) {
    throw InputError(o_.out, "already holds a training run (" +
                                 fs::path(latest_).filename().string() +
                                 "); pass --resume to continue it or choose another --out");
  }
  resume_ = o_.resume && !latest_.empty();
  if (o_.resume && !resume_) {
    LogInfo("--resume: %s holds no network-snapshot-*.pt yet, starting a fresh run",
            o_.out.c_str());
  }
  dataset_ = io::ReadDataset(o_.data);
  if (dataset_.entries.empty()) throw InputError(o_.data, "dataset has no images");
  CheckDatasetFiles(dataset_);
  if (main_rank_) RequireWritableDir(out_, "out");
  if (!dataset_.has_masks || !dataset_.has_segs) {
    throw InputError(o_.data, "dataset lacks masks/ or segs/: training needs both (L_mask, L_seg)");
  }
  if (dataset_.resolution < o_.image_res || dataset_.resolution % o_.image_res != 0) {
    throw InputError(o_.data, "dataset resolution " + std::to_string(dataset_.resolution) +
                                  " is not a multiple of image_res " +
                                  std::to_string(o_.image_res));
  }
  return LoadGeneratorAssets(o_.templates, o_.pca, o_.texture_res);
}

void Trainer::OpenRunFolder() {
  if (main_rank_) {
    fs::create_directories(out_);
    log_file_.open(out_ / "log.txt", std::ios::app);
    WriteJsonAtomic(out_ / "training_options.json", Json(o_));
    Json record = o_;
    record["world_size"] = env_.world_size;
    io::WriteRunRecord(out_, "train", record);
  }
  if (dp_->active()) {
    Log("data parallel: " + std::to_string(env_.world_size) + " processes, " +
        std::to_string(local_batch_) + " images each per step");
  }
}

void Trainer::BuildNetworks(const GeneratorAssets& assets) {
  torch::manual_seed(static_cast<uint64_t>(o_.seed));
  g_ = Generator(GeneratorConfigFromOptions(o_), assets);
  g_ema_ = Generator(g_->config(), assets);
  CopyWeights(*g_ema_, *g_);
  d_ = Discriminator(o_.image_res, 4, kCameraLabelDim, o_.d_channel_base, o_.d_channel_max,
                     o_.d_cmap_dim, o_.mbstd_group, o_.d_mapping_layers);
  g_->to(device_);
  g_ema_->to(device_);
  d_->to(device_);
  g_ema_->eval();
  g_trackers_ = Trackers(*g_);
  d_trackers_ = Trackers(*d_);
  g_opt_ = std::make_unique<torch::optim::Adam>(
      g_->parameters(),
      torch::optim::AdamOptions(o_.g_lr).betas({o_.adam_beta1, o_.adam_beta2}).eps(1e-8));
  const double c = LazyR1Scale(o_);
  d_opt_ = std::make_unique<torch::optim::Adam>(
      d_->parameters(), torch::optim::AdamOptions(o_.d_lr * c)
                            .betas({std::pow(o_.adam_beta1, c), std::pow(o_.adam_beta2, c)})
                            .eps(1e-8));
  if (resume_) {
    st_ = LoadSnapshot(latest_, Nets());
    // The snapshot was read onto the CPU: back to the training device.
    g_->to(device_);
    g_ema_->to(device_);
    d_->to(device_);
    MoveAdamState(*g_opt_, device_);
    MoveAdamState(*d_opt_, device_);
    Log("resumed from " + latest_ + " at step " + std::to_string(st_.step));
  }
  auto all = FloatingTensors(*g_), ema = FloatingTensors(*g_ema_), disc = FloatingTensors(*d_);
  all.insert(all.end(), ema.begin(), ema.end());
  all.insert(all.end(), disc.begin(), disc.end());
  dp_->Broadcast(all);  // every process starts from rank 0's weights
  Log("Gaussians: face " + std::to_string(g_->config().face_texels) + ", hair " +
      std::to_string(g_->config().hair_texels) + "; initial scales " +
      std::to_string(g_->config().face_scale_init_mm) + " / " +
      std::to_string(g_->config().hair_scale_init_mm) + " mm; " +
      std::to_string(dataset_.entries.size()) + " training images");
}

// stats.jsonl and metric-fidelity.jsonl, cut back to the resumed snapshot.
void Trainer::OpenLogs() {
  if (!main_rank_) return;
  const double kept_kimg = resume_ ? st_.nimg / 1000.0 : -1.0;
  TruncateJsonl(out_ / "stats.jsonl", kept_kimg);
  TruncateJsonl(out_ / "metric-fidelity.jsonl", kept_kimg);
  stats_file_.open(out_ / "stats.jsonl", std::ios::app);
  metrics_file_.open(out_ / "metric-fidelity.jsonl", std::ios::app);
}

TrainSummary Trainer::Run() {
  Progress progress("train steps", total_steps_ - st_.step);
  const long first_step = st_.step;
  tick_timer_.Restart();
  run_timer_.Restart();
  while (st_.step < total_steps_) {
    const Step s = NextStep();
    const torch::Tensor fake_d_in = GeneratorStep(s);
    if (o_.adversarial) DiscriminatorStep(s, fake_d_in);
    dp_->AverageTensors(g_trackers_);
    dp_->AverageTensors(d_trackers_);
    UpdateEma();
    ++tick_steps_;
    progress.Step();
    const bool done = st_.step >= total_steps_;
    Tick(s, done);
    StopIfRequested(done);
  }
  progress.Finish();
  summary_.steps = st_.step;
  summary_.kimg = st_.nimg / 1000.0;
  summary_.seconds = timer_.Seconds();
  summary_.sec_per_step = st_.step > first_step
                              ? run_timer_.Seconds() / static_cast<double>(st_.step - first_step)
                              : 0.0;
  if (summary_.last_snapshot.empty()) summary_.last_snapshot = latest_;
  Log("done: " + std::to_string(st_.step) + " steps, " + std::to_string(summary_.kimg) +
      " kimg in " + FormatDuration(summary_.seconds));
  return summary_;
}

// The batch of this step and the step's random draws. Draws are made for the global batch and
// sliced, so that any number of processes sees the draws of one process.
Trainer::Step Trainer::NextStep() {
  Step s;
  s.batch = loader_->Next();
  const TrainBatch& b = s.batch;
  if (st_.step == 0 && main_rank_) WriteRealsGrid(b, out_ / "reals.png");
  SeedStep(o_.seed, st_.step);
  const int64_t bs = o_.batch;  // the global batch; this process holds local_batch_ of it
  const double kimg = st_.nimg / 1000.0;
  s.z = b.z.to(device_);
  s.labels = b.labels.to(device_);
  s.real_rgb = b.rgb.to(device_);
  s.real_mask = b.mask.to(device_);
  s.real_seg = b.seg.to(device_);
  std::tie(s.wfc, s.k) = SplitCameraLabels(s.labels);
  // Generator pose conditioning: the mapping sees another sample's camera with probability p.
  const double ramp = o_.gpc_ramp_kimg > 0 ? std::max(0.0, 1.0 - kimg / o_.gpc_ramp_kimg) : 0.0;
  s.swap_p = o_.gpc_prob + (1.0 - o_.gpc_prob) * ramp;
  auto swap = (torch::rand({bs, 1}).narrow(0, slice_begin_, local_batch_) < s.swap_p).to(device_);
  s.c_cond = torch::where(swap, b.rolled_labels.to(device_), s.labels);
  s.control.drop_face =
      (torch::rand({bs}).narrow(0, slice_begin_, local_batch_) < o_.face_drop_prob).to(device_);
  s.control.noise_offset = slice_begin_;
  s.control.noise_batch = bs;
  s.lr_factor = LearningRateFactor(o_, kimg);
  s.blur_sigma = o_.blur_fade_kimg > 0
                     ? o_.blur_init_sigma * std::max(0.0, 1.0 - kimg / o_.blur_fade_kimg)
                     : 0.0;
  return s;
}

// One Adam step of G on its objective (paper eq. 7); returns the fakes' discriminator input.
torch::Tensor Trainer::GeneratorStep(const Step& s) {
  g_->train();
  SetRequiresGrad(*d_, false);
  auto gen = g_->forward(s.z, s.c_cond, 1.0, s.control);
  auto r = RenderGenerated(g_, gen, s.wfc, s.k, o_.image_res, o_.lambda_seg_mesh > 0);
  std::map<std::string, torch::Tensor> terms =
      GeneratorTerms(gen, r, s.real_rgb, s.real_mask, s.real_seg, o_);
  torch::Tensor fake_d_in = DInput(r.rgb, r.mask);
  if (o_.adversarial) {
    auto logits = d_->forward(GaussianBlur(fake_d_in, s.blur_sigma), s.labels);
    terms["adv"] = F::softplus(-logits).mean();
  }
  const std::map<std::string, double> weights = GeneratorTermWeights(o_);
  torch::Tensor g_loss = torch::zeros({}, s.real_rgb.options());
  for (auto& [name, value] : terms) {
    g_loss = g_loss + weights.at(name) * value;
    sums_["G/" + name] += value.item<double>();
  }
  if (TestFaultAt(kTestFaultNanLossAtStep, st_.step)) g_loss = g_loss * std::nan("");  // tests only
  const double g_total = g_loss.item<double>();
  if (!std::isfinite(g_total)) Diverged("the G loss");
  sums_["G/total"] += g_total;
  NoteGaussians(gen);
  g_opt_->zero_grad();
  g_loss.backward();
  dp_->AverageGradients(g_->parameters());
  SetAdamLearningRate(*g_opt_, o_.g_lr * s.lr_factor);
  g_opt_->step();
  SetRequiresGrad(*d_, true);
  return fake_d_in;
}

// What the textures make of the Gaussians: median largest axis (mm) and mean opacity. Hair scales
// far below the texel spacing show up in renders as a lattice of dots.
void Trainer::NoteGaussians(const GeneratorOutput& gen) {
  torch::NoGradGuard no_grad;
  auto note = [&](const std::string& part, const GaussianBatch& gaussians) {
    sums_["gauss/" + part + "_scale_mm"] +=
        (gaussians.scales.amax(-1) / kWorldUnitsPerMm).median().item<double>();
    sums_["gauss/" + part + "_opacity"] += gaussians.opacities.mean().item<double>();
  };
  note("face", gen.face);
  note("hair", gen.hair);
}

// One Adam step of D: this step's fakes (detached) against the batch's teacher images as reals.
void Trainer::DiscriminatorStep(const Step& s, const torch::Tensor& fake_d_in) {
  d_opt_->zero_grad();
  auto fake_logits = d_->forward(GaussianBlur(fake_d_in.detach(), s.blur_sigma), s.labels);
  const bool do_r1 = o_.r1_gamma > 0 && st_.step % o_.r1_interval == 0;
  auto real_in = DInput(s.real_rgb, s.real_mask).detach().requires_grad_(do_r1);
  auto real_logits = d_->forward(GaussianBlur(real_in, s.blur_sigma), s.labels);
  auto d_loss = F::softplus(fake_logits).mean() + F::softplus(-real_logits).mean();
  sums_["D/loss"] += d_loss.item<double>();
  sums_["D/real"] += real_logits.mean().item<double>();
  sums_["D/fake"] += fake_logits.mean().item<double>();
  if (do_r1) d_loss = d_loss + R1Penalty(real_logits, real_in);
  if (!std::isfinite(d_loss.item<double>())) Diverged("the D loss");
  d_loss.backward();
  dp_->AverageGradients(d_->parameters());
  SetAdamLearningRate(*d_opt_, o_.d_lr * LazyR1Scale(o_) * s.lr_factor);
  d_opt_->step();
}

// Lazy R1 on the reals: gamma / 2 |grad D|^2, weighted by the interval it stands for.
torch::Tensor Trainer::R1Penalty(const torch::Tensor& real_logits, const torch::Tensor& real_in) {
  auto grad = torch::autograd::grad({real_logits.sum()}, {real_in}, {}, true, true)[0];
  auto r1 = grad.square().sum({1, 2, 3}).mean();
  sums_["D/r1"] += r1.item<double>();
  sums_["D/r1_count"] += 1.0;
  return r1 * (o_.r1_gamma / 2.0) * o_.r1_interval;
}

void Trainer::UpdateEma() {
  const int64_t bs = o_.batch;
  st_.nimg += bs;
  ++st_.step;
  double ema_nimg = ema_nimg_base_;
  if (o_.ema_rampup > 0) ema_nimg = std::min(ema_nimg, st_.nimg * o_.ema_rampup);
  EmaUpdate(*g_ema_, *g_, std::pow(0.5, bs / std::max(ema_nimg, 1e-8)));
}

// Ticks fall on multiples of steps_per_tick, so a run resumed from a snapshot written between
// ticks (after a stop signal) keeps the unbroken run's ticks and snapshots.
void Trainer::Tick(const Step& s, bool done) {
  if (st_.step % steps_per_tick_ != 0 && !done) return;
  ++st_.tick;
  const double secs = tick_timer_.Seconds();
  const Json line = StatsLine(s, secs);
  if (main_rank_) {
    stats_file_ << line.dump() << std::endl;
    if (!stats_file_) throw Error("cannot write " + (out_ / "stats.jsonl").string());
  }
  summary_.final_stats = line;
  char text[256];
  std::snprintf(text, sizeof(text),
                "tick %d kimg %.2f  G %.4f rgb %.4f mask %.4f seg %.4f mesh %.4f  D %.4f  "
                "%.3f s/step  %.0f MB  scale face %.2f hair %.2f mm",
                st_.tick, st_.nimg / 1000.0, line.value("G/total", 0.0), line.value("G/rgb", 0.0),
                line.value("G/mask", 0.0), line.value("G/seg", 0.0), line.value("G/seg_mesh", 0.0),
                line.value("D/loss", 0.0), secs / tick_steps_, PeakRssMb(),
                line.value("gauss/face_scale_mm", 0.0), line.value("gauss/hair_scale_mm", 0.0));
  Log(text);
  sums_.clear();
  tick_steps_ = 0;
  if ((st_.tick % o_.snapshot_ticks == 0 || done) && main_rank_) Snapshot();
  tick_timer_.Restart();
}

// The tick's stats.jsonl line: loss means over the tick (of the global batch), speed, memory.
Json Trainer::StatsLine(const Step& s, double secs) {
  if (dp_->active()) {
    std::vector<torch::Tensor> values;
    for (auto& [name, sum] : sums_) values.push_back(torch::full({1}, sum, torch::kDouble));
    dp_->AverageTensors(values);
    size_t i = 0;
    for (auto& [name, sum] : sums_) sum = values[i++].item<double>();
  }
  const int64_t bs = o_.batch;
  Json line;
  line["tick"] = st_.tick;
  line["step"] = st_.step;
  line["kimg"] = st_.nimg / 1000.0;
  for (auto& [name, sum] : sums_) {
    if (name == "D/r1" || name == "D/r1_count") continue;
    line[name] = sum / tick_steps_;
  }
  if (sums_.count("D/r1_count")) line["D/r1"] = sums_["D/r1"] / sums_["D/r1_count"];
  line["sec_per_tick"] = secs;
  line["sec_per_step"] = secs / tick_steps_;
  line["sec_per_kimg"] = secs / (tick_steps_ * bs / 1000.0);
  line["img_per_sec"] = tick_steps_ * bs / std::max(secs, 1e-9);
  line["peak_rss_mb"] = PeakRssMb();
  line["data_cache_mb"] = loader_->CachedBytes() / 1048576.0;
  line["data_cached_entries"] = loader_->CachedEntries();
  line["blur_sigma"] = s.blur_sigma;
  line["gpc_swap_prob"] = s.swap_p;
  line["lr_factor"] = s.lr_factor;
  line["timestamp"] = io::NowUtcIso8601();
  return line;
}

// Grids, the caller's evaluation and the snapshot file (rank 0).
void Trainer::Snapshot() {
  if (!AllFinite(*g_) || !AllFinite(*g_ema_) || !AllFinite(*d_)) Diverged("a weight");
  WriteFakesGrid(g_ema_, o_, RunFile("fakes", ".png"), device_);
  if (evaluate_) {
    Json m = evaluate_(g_ema_, device_);
    if (!m.is_null()) {
      m["kimg"] = st_.nimg / 1000.0;
      m["step"] = st_.step;
      metrics_file_ << m.dump() << std::endl;
      if (!metrics_file_) throw Error("cannot write " + (out_ / "metric-fidelity.jsonl").string());
      summary_.final_metrics = m;
      Log("fidelity " + m.dump());
    }
  }
  const fs::path snap = RunFile("network-snapshot-", ".pt");
  SaveSnapshot(snap, Nets(), st_, Json(o_));
  summary_.last_snapshot = snap.string();
  saved_step_ = st_.step;
}

// A stop request (a scheduler's preemption or time-limit warning, Ctrl-C): every process stops
// after the same step, rank 0 saves it, and the run exits for a --resume.
void Trainer::StopIfRequested(bool done) {
  if (done || !AnyProcessStopping(*dp_)) return;
  const fs::path snap = RunFile("network-snapshot-", ".pt");
  if (main_rank_ && saved_step_ != st_.step) SaveSnapshot(snap, Nets(), st_, Json(o_));
  dp_->Barrier();  // no process exits (and makes srun end the others) before the snapshot is in
  const std::string what = std::string(StopSignalName(StopSignal())) + " at step " +
                           std::to_string(st_.step) + " of " + std::to_string(total_steps_) +
                           ": saved " + snap.string() + "; rerun with --resume to continue";
  Log("stopped by " + what);
  throw StoppedError(what);
}

void Trainer::Log(const std::string& line) {
  if (!main_rank_) return;
  LogInfo("%s", line.c_str());
  log_file_ << line << std::endl;
}

fs::path Trainer::RunFile(const char* stem, const char* ext) const {
  char name[64];
  std::snprintf(name, sizeof(name), "%s%06ld%s", stem, st_.nimg / 1000, ext);
  return out_ / name;
}

// A run whose losses or weights stop being finite ends here, before it writes anything of the
// broken state: the last snapshot on disk stays the newest.
void Trainer::Diverged(const std::string& what) const {
  const std::string& last = summary_.last_snapshot;
  throw Error("training diverged at step " + std::to_string(st_.step) + ": " + what +
              " is not finite; nothing of this state was written, the newest snapshot is " +
              (last.empty() ? std::string("none") : last) +
              " (lower --g-lr / --d-lr, then --resume)");
}

}  // namespace gh::model
