// train: the 3DGH GAN on a teacher dataset (libcore/model/train.h).
//   train --data DIR --templates DIR --pca DIR --out RUN [--profile quick|cpu|paper] [--resume]
// A profile is a config file (configs/train/<name>.json); --config FILE is merged over it and
// flags given on the command line win over both.
#include "app/train.h"
#include "model/train.h"
#include "tool_main.h"

namespace {

using gh::model::TrainOptions;

// Stage whose options are merged from the profile, then the --config file, then the flags.
class TrainStage : public gh::tool::Stage<TrainOptions> {
 public:
  using Stage::Stage;
  std::string profile;

  void Finalise(const std::string& config_path) override {
    gh::Json current = options;
    for (const std::string& path :
         {profile.empty() ? std::string() : gh::model::FindTrainProfile(profile), config_path}) {
      if (path.empty()) continue;
      const gh::Json config = gh::ReadConfigFile(path);
      gh::Json filtered = gh::Json::object();
      for (auto it = config.begin(); it != config.end(); ++it) {
        const CLI::Option* opt = app->get_option_no_throw(gh::tool::FlagFor(it.key()));
        if (opt && opt->count() > 0) continue;  // the command line wins
        filtered[it.key()] = it.value();
      }
      gh::MergeConfig(current, filtered, path);
    }
    options = current.get<TrainOptions>();
    if (!profile.empty()) options.profile = profile;
    options.Check();
  }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Train the 3DGH generator (dual hair/face Gaussian branches) on a teacher dataset"};
  std::vector<std::unique_ptr<gh::tool::StageBase>> stages;
  auto stage =
      std::make_unique<TrainStage>(&app, [](const TrainOptions& o) { gh::model::RunTrain(o); });
  TrainStage* s = stage.get();
  stages.push_back(std::move(stage));
  TrainOptions& o = s->options;
  app.add_option("--data", o.data, "dataset folder (make-dataset teacher)");
  app.add_option("--templates", o.templates, "templates folder (make-dataset templates)");
  app.add_option("--pca", o.pca, "hair PCA folder (build-pca)");
  app.add_option("--out", o.out, "run folder");
  app.add_option("--profile", s->profile, "training profile: quick, cpu, paper or a config file");
  app.add_flag("--resume", o.resume, "continue from the newest snapshot in --out");
  app.add_option("--device", o.device, "cpu, cuda or cuda:N (CUDA builds)");
  app.add_option("--threads", o.threads, "CPU threads");
  app.add_option("--seed", o.seed, "random seed");
  app.add_option("--total-kimg", o.total_kimg, "thousands of images to train on");
  app.add_option("--batch", o.batch, "images per step");
  app.add_option("--image-res", o.image_res, "pixels per side of rendered images");
  app.add_option("--texture-res", o.texture_res, "texels per side of each Gaussian texture");
  app.add_option("--kimg-per-tick", o.kimg_per_tick, "kimg between stats lines");
  app.add_option("--snapshot-ticks", o.snapshot_ticks, "ticks between snapshots");
  app.add_option("--eval-seeds", o.eval_seeds, "held-out seeds of the fidelity metric");
  app.add_option("--eval-cameras", o.eval_cameras, "held-out cameras per subject");
  app.add_option("--grid-seeds", o.grid_seeds, "seeds of the fakes grids");
  app.add_option("--adversarial", o.adversarial, "train with the discriminator");
  app.add_option("--g-lr", o.g_lr, "generator Adam learning rate");
  app.add_option("--d-lr", o.d_lr, "discriminator Adam learning rate");
  app.add_option("--mapping-lr-mult", o.mapping_lr_mult, "learning-rate multiplier of the mapping");
  app.add_option("--scale-init-normal-ratio", o.scale_init_normal_ratio,
                 "initial Gaussian scale along the surface normal / tangent scale (1 isotropic)");
  app.add_option("--lambda-adv", o.lambda_adv, "weight of the adversarial loss");
  app.add_option("--r1-gamma", o.r1_gamma,
                 "R1 penalty weight on the discriminator (EG3D's --gamma)");
  app.add_option("--baseline-subjects", o.baseline_subjects,
                 "teacher subjects averaged per camera for the fidelity baseline");
  app.add_option("--loader-threads", o.loader_threads, "threads decoding training images");
  app.add_option("--data-cache-mb", o.data_cache_mb,
                 "MB of decoded training images kept in memory (0: decode every time)");
  return gh::tool::Main(app, stages, argc, argv);
}
