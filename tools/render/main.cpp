// render: multi-view and 360-degree renders of generated heads, segmentation, depth, hair-mesh
// normals, .ply / OBJ exports, and evaluation metrics (FID, fidelity, identity consistency).
#include "app/stages.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  using gh::RenderOptions;
  CLI::App app{"Render heads of a trained 3DGH generator, export them, evaluate it", "render"};
  std::vector<std::unique_ptr<gh::tool::StageBase>> stages;
  auto* s = gh::tool::AddStage<RenderOptions>(&app, stages, gh::RunRender);
  RenderOptions& o = s->options;
  app.add_option("--network", o.network, "snapshot .pt, or a run folder (its newest snapshot)");
  app.add_option("--seeds", o.seeds, "seeds, e.g. 0-99,120")->capture_default_str();
  app.add_option("--out", o.out, "output folder")->capture_default_str();
  app.add_option("--trunc", o.trunc, "truncation psi (1 = none)")->capture_default_str();
  app.add_option("--yaws", o.yaws, "view yaws in degrees, 0 = frontal")->capture_default_str();
  app.add_option("--turntable", o.turntable, "frames of a 360-degree turntable (0 = none)");
  app.add_option("--pitch", o.pitch, "camera pitch in degrees")->capture_default_str();
  app.add_option("--res", o.res, "pixels per side")->capture_default_str();
  app.add_option("--cfg", o.cfg, "CFG factor omega of the hair branch")->capture_default_str();
  app.add_flag("--ply,!--no-ply", o.ply, "write 3DGS .ply files (all, hair, face)");
  app.add_flag("--mesh,!--no-mesh", o.mesh, "write the hair and face meshes (OBJ)");
  app.add_flag("--viewer", o.viewer,
               "write viewer/index.html, a 3D viewer of the .ply files (implies --ply)");
  app.add_flag("--normals,!--no-normals", o.normals, "render hair-mesh normal maps");
  app.add_option("--device", o.device, "cpu, cuda or cuda:N (CUDA builds)")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads (0 = all)")->capture_default_str();
  app.add_option("--metrics", o.metrics, "comma list of fid, fid_swap, fidelity, id");
  app.add_option("--data", o.data, "teacher data set for FID reals (default: render the teacher)");
  app.add_option("--num-samples", o.num_samples, "images per distribution")->capture_default_str();
  app.add_option("--feature-net", o.feature_net, "TorchScript feature network (Inception for FID)");
  app.add_option("--id-net", o.id_net, "TorchScript face-recognition network (identity metric)");
  app.add_option("--eval-seeds", o.eval_seeds, "held-out seeds of the fidelity metric")
      ->capture_default_str();
  app.add_option("--eval-cameras", o.eval_cameras, "cameras per held-out seed")
      ->capture_default_str();
  app.add_option("--metric-res", o.metric_res, "pixels per side for metrics")
      ->capture_default_str();
  return gh::tool::Main(app, stages, argc, argv);
}
