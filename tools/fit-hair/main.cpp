// fit-hair: deforms the hair template to one subject's capture (per-face Jacobians + Poisson
// solve).
#include "geom/fit_hair.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  CLI::App app{"Fit the hair template to a subject's multi-view hair segmentation."};
  std::vector<std::unique_ptr<gh::tool::StageBase>> stages;
  auto* stage = gh::tool::AddStage<gh::FitHairOptions>(
      &app, stages, [](const gh::FitHairOptions& o) { gh::RunFitHair(o); });
  gh::FitHairOptions& o = stage->options;
  app.add_option("--capture", o.capture,
                 "subject capture folder (manifest.json, cameras.krt, seg/)");
  app.add_option("--template,--template-mesh", o.template_mesh, "hair template mesh (hair.obj)");
  app.add_option("--out", o.out, "fitted mesh (.ply); FIT.fit.json and FIT.overlay.png beside it");
  app.add_option("--iterations", o.iterations, "Adam steps")->capture_default_str();
  app.add_option("--render-size", o.render_size, "pixels, longest side of the compared images")
      ->capture_default_str();
  app.add_option("--max-views", o.max_views, "cameras used, 0 = all")->capture_default_str();
  app.add_option("--lr-jacobian", o.lr_jacobian, "Adam learning rate on J")->capture_default_str();
  app.add_option("--lr-translation", o.lr_translation, "Adam learning rate on t (world units)")
      ->capture_default_str();
  app.add_option("--identity-weight", o.identity_weight, "weight of mean((J - I)^2)")
      ->capture_default_str();
  app.add_option("--normal-weight", o.normal_weight, "weight of mean(|(J - I) n|^2)")
      ->capture_default_str();
  app.add_option("--flip-weight", o.flip_weight, "weight of the barrier against flipped faces")
      ->capture_default_str();
  app.add_option("--flip-margin", o.flip_margin,
                 "projected area ratio below which a face is pushed back (0 = flipped)")
      ->capture_default_str();
  app.add_option("--smooth-weight", o.smooth_weight, "weight of J differences across neighbours")
      ->capture_default_str();
  app.add_option("--threads", o.threads, "OpenMP threads (1 = one core)")->capture_default_str();
  app.add_option("--device", o.device, "cpu, cuda or cuda:N (label rendering)")
      ->capture_default_str();
  app.add_option("--overlay-views", o.overlay_views, "views in the overlay PNG")
      ->capture_default_str();
  app.add_option("--log-every", o.log_every, "iterations between progress lines")
      ->capture_default_str();
  return gh::tool::Main(app, stages, argc, argv);
}
