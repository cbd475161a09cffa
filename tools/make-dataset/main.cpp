// make-dataset: the data sets of 3dgh-cpp.
//   templates  the face and hair template meshes (RunTemplates)
//   capture    synthetic studio captures for fit-hair (procedural teacher)
//   teacher    the GAN's training set in the EG3D layout, optionally in shards
//   merge      joins teacher shards into one dataset
//   import     validates and converts renders made elsewhere (e.g. PanoHead with known seeds)
#include "teacher/stages.h"
#include "templates/templates_stage.h"
#include "tool_main.h"

namespace {

using gh::tool::AddStage;
using gh::tool::FlagFor;

template <typename T>
void Opt(CLI::App* app, const char* field, T& value, const std::string& help) {
  app->add_option(FlagFor(field), value, help)->capture_default_str();
}
void Flag(CLI::App* app, const char* field, bool& value, const std::string& help) {
  const std::string flag = FlagFor(field);
  app->add_flag(flag + ",!--no-" + flag.substr(2), value,
                help + " (--no-" + flag.substr(2) + " turns it off)")
      ->capture_default_str();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"make-dataset: templates, studio captures and the GAN's training set"};
  app.require_subcommand(1);
  std::vector<std::unique_ptr<gh::tool::StageBase>> stages;

  CLI::App* templates = app.add_subcommand("templates", "procedural face and hair template meshes");
  auto* st = AddStage<gh::TemplatesOptions>(templates, stages, gh::RunTemplates);
  Opt(templates, "out", st->options.out,
      "output folder: face.obj, hair.obj, manifest.json, preview.png");
  Opt(templates, "texture_res", st->options.texture_res,
      "texels per side used to report UV coverage");
  Opt(templates, "preview_res", st->options.preview_res, "pixels per side of each preview view");
  Flag(templates, "preview", st->options.preview, "write preview.png");

  CLI::App* capture =
      app.add_subcommand("capture", "synthetic multi-view studio captures for fit-hair");
  auto* sc = AddStage<gh::CaptureOptions>(capture, stages, gh::RunCapture);
  auto& c = sc->options;
  Opt(capture, "out", c.out, "output folder, one sub-folder per subject");
  Opt(capture, "subjects", c.subjects, "number of subjects (subject i uses seed + i)");
  Opt(capture, "cameras", c.cameras, "cameras in the dome (>= 16)");
  Opt(capture, "res", c.res, "pixels, width and height of each camera image");
  Opt(capture, "seed", c.seed, "seed of subject 0");
  Opt(capture, "distance", c.distance, "world units, camera distance from the head centre");
  Opt(capture, "head_mesh_res", c.head_mesh_res, "grid cells per side for head.obj");
  Flag(capture, "antialias", c.antialias, "supersample label edges");
  Flag(capture, "preview", c.preview, "write preview.png");
  Opt(capture, "shard", c.shard, "I/N: capture only shard I of N (contiguous subject ranges)");

  CLI::App* teacher = app.add_subcommand("teacher", "the GAN's training set (EG3D layout)");
  auto* sd = AddStage<gh::TeacherDatasetOptions>(teacher, stages, gh::RunTeacherDataset);
  auto& d = sd->options;
  Opt(teacher, "out", d.out, "output folder");
  Opt(teacher, "subjects", d.subjects, "subjects in the whole dataset (subject i uses seed + i)");
  Opt(teacher, "views", d.views, "camera poses per subject");
  Opt(teacher, "res", d.res, "pixels, image width and height");
  Opt(teacher, "seed", d.seed, "seed of subject 0");
  Opt(teacher, "shard", d.shard, "I/N: render only shard I of N (contiguous subject ranges)");
  Opt(teacher, "pitch_mean_deg", d.pitch_mean_deg, "degrees, mean camera pitch");
  Opt(teacher, "pitch_std_deg", d.pitch_std_deg, "degrees, std of the pitch distribution");
  Opt(teacher, "pitch_max_deg", d.pitch_max_deg, "degrees, |pitch| bound");
  Flag(teacher, "pitch_uniform", d.pitch_uniform, "uniform pitch in [-max, max]");
  Flag(teacher, "antialias", d.antialias, "supersample material and depth edges");
  Flag(teacher, "preview", d.preview, "write preview.png (yaw 0..180 and segmentations)");
  Opt(teacher, "preview_subjects", d.preview_subjects, "rows of the preview");

  CLI::App* merge = app.add_subcommand("merge", "join teacher shards into one dataset");
  auto* sm = AddStage<gh::MergeOptions>(merge, stages, gh::RunMerge);
  merge->add_option("--inputs", sm->options.inputs, "shard folders")->expected(1, -1);
  Opt(merge, "out", sm->options.out, "output folder (must not exist)");

  CLI::App* import = app.add_subcommand("import", "validate and convert renders made elsewhere");
  auto* si = AddStage<gh::ImportOptions>(import, stages, gh::RunImport);
  auto& im = si->options;
  Opt(import, "images", im.images, "folder the names in dataset.json are relative to");
  Opt(import, "labels", im.labels, "EG3D dataset.json with the camera labels");
  Opt(import, "masks", im.masks, "folder of masks (same names, 255 = head)");
  Opt(import, "segs", im.segs, "folder of 0/1/2 segmentations (same names)");
  Opt(import, "latents", im.latents, ".npy with N x 512 latents");
  Opt(import, "seeds", im.seeds, "seed list such as 0-99,120 (latents from numpy RandomState)");
  Opt(import, "out", im.out, "output folder (must not exist)");

  return gh::tool::Main(app, stages, argc, argv);
}
