// swap: hairstyle transfer by swapping w_hair between seeds, the CFG factor, latent interpolation.
#include "app/stages.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  using gh::SwapOptions;
  CLI::App app{"Hairstyle transfer with a trained 3DGH generator", "swap"};
  std::vector<std::unique_ptr<gh::tool::StageBase>> stages;
  auto* s = gh::tool::AddStage<SwapOptions>(&app, stages, gh::RunSwap);
  SwapOptions& o = s->options;
  app.add_option("--network", o.network, "snapshot .pt, or a run folder (its newest snapshot)");
  app.add_option("--face-seed", o.face_seed, "seed whose face is kept")->capture_default_str();
  app.add_option("--hair-seed", o.hair_seed, "seed whose hair is used")->capture_default_str();
  app.add_option("--pairs", o.pairs, "file of 'face_seed hair_seed' lines (batch mode)");
  app.add_option("--cfg", o.cfg, "CFG factors omega, comma list")->capture_default_str();
  app.add_option("--out", o.out, "output folder")->capture_default_str();
  app.add_option("--trunc", o.trunc, "truncation psi")->capture_default_str();
  app.add_option("--yaws", o.yaws, "view yaws in degrees")->capture_default_str();
  app.add_option("--pitch", o.pitch, "camera pitch in degrees")->capture_default_str();
  app.add_option("--res", o.res, "pixels per side")->capture_default_str();
  app.add_option("--interpolate", o.interpolate, "hair or face: latent interpolation strip");
  app.add_option("--steps", o.steps, "images of the interpolation strip")->capture_default_str();
  app.add_flag("--ply,!--no-ply", o.ply, "write 3DGS .ply files of every swap");
  app.add_flag("--viewer", o.viewer,
               "write viewer/index.html, a 3D viewer of every head rendered (exports their .ply)");
  app.add_option("--device", o.device, "cpu, cuda or cuda:N (CUDA builds)")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads (0 = all)")->capture_default_str();
  return gh::tool::Main(app, stages, argc, argv);
}
