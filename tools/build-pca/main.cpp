// build-pca: PCA blend shapes of all fitted hair meshes (the model's differentiable M(theta)).
#include "geom/build_pca.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{"Build the hair PCA from a folder of fitted meshes."};
  std::vector<std::unique_ptr<gh::tool::StageBase>> stages;
  auto* stage = gh::tool::AddStage<gh::BuildPcaOptions>(
      &app, stages, [](const gh::BuildPcaOptions& o) { gh::RunBuildPca(o); });
  gh::BuildPcaOptions& o = stage->options;
  app.add_option("--fits", o.fits, "folder of fitted meshes (*.ply)");
  app.add_option("--out", o.out, "output folder (pca.json, .npy arrays, PNGs)");
  app.add_option("--template,--template-mesh", o.template_mesh,
                 "hair template (topology reference and UVs); default: the first fit");
  app.add_option("--components", o.components, "components K (padded past N - 1)")
      ->capture_default_str();
  app.add_option("--preview-size", o.preview_size, "pixels per cell of shape_modes.png")
      ->capture_default_str();
  app.add_option("--preview-components", o.preview_components, "components shown")
      ->capture_default_str();
  return gh::tool::Main(app, stages, argc, argv);
}
