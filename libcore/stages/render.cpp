#include "stages/render.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "io/runrecord.h"
#include "io/viewer.h"
#include "model/head_renderer.h"
#include "splat/ply.h"

namespace gh::stages {
namespace {

std::string SeedDirName(uint32_t seed) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "seed%04u", seed);
  return buf;
}

// Writes every output of one view under `dir/prefix_*`.
void WriteView(const fs::path& dir, const std::string& prefix, const model::HeadView& v,
               bool normals) {
  WriteImage((dir / (prefix + "_rgb.png")).string(), v.rgb);
  WriteImage((dir / (prefix + "_alpha.png")).string(), v.alpha);
  WriteImage((dir / (prefix + "_seg.png")).string(), ColorizeSegmentation(v.seg));
  WriteLabelImage((dir / (prefix + "_labels.png")).string(), v.seg);
  WriteImage((dir / (prefix + "_depth.exr")).string(), v.depth);
  WriteImage((dir / (prefix + "_depth.png")).string(), model::DepthToImage(v.depth));
  if (normals) WriteImage((dir / (prefix + "_normals.png")).string(), v.hair_normals);
}

void WriteExports(const fs::path& dir, model::HeadRenderer& renderer,
                  const model::GeneratorOutput& out, int index, bool ply, bool mesh) {
  if (ply) {
    for (const char* part : {"all", "hair", "face"}) {
      splat::WriteGaussianPly((dir / (std::string("gaussians_") + part + ".ply")).string(),
                              renderer.ExportGaussians(out, index, part));
    }
  }
  if (mesh) {
    WriteMesh((dir / "hair_mesh.obj").string(), renderer.HairMesh(out, index));
    WriteMesh((dir / "face_mesh.obj").string(), renderer.FaceMesh());
  }
}

// A turntable becomes an MP4 when ffmpeg is installed; the frames stay either way.
void MaybeEncodeVideo(const fs::path& frames_dir, const fs::path& video) {
  if (std::system("command -v ffmpeg >/dev/null 2>&1") != 0) {
    LogInfo("ffmpeg not installed: turntable kept as frames in %s", frames_dir.c_str());
    return;
  }
  const std::string cmd = "ffmpeg -loglevel error -y -framerate 24 -i '" +
                          (frames_dir / "frame_%04d.png").string() +
                          "' -c:v libx264 -pix_fmt yuv420p '" + video.string() + "'";
  if (std::system(cmd.c_str()) != 0) LogWarn("ffmpeg failed; frames are in %s", frames_dir.c_str());
}

// `frames` views around the head, rendered 8 at a time, into dir/turntable/ (and an MP4).
void WriteTurntable(model::HeadRenderer& renderer, const model::GeneratorOutput& out,
                    const fs::path& dir, int frames, double pitch, int res) {
  const fs::path frames_dir = dir / "turntable";
  fs::create_directories(frames_dir);
  RemoveStaleTemps(frames_dir);  // a killed run's frames
  const int batch = 8;
  for (int start = 0; start < frames; start += batch) {
    std::vector<Camera> cams;
    for (int f = start; f < std::min(frames, start + batch); ++f) {
      cams.push_back(OrbitCamera(360.0 * f / frames, pitch));
    }
    const auto views = renderer.RenderViews(out, 0, cams, res, false);
    for (size_t k = 0; k < views.size(); ++k) {
      char name[32];
      std::snprintf(name, sizeof(name), "frame_%04d.png", static_cast<int>(start + k));
      WriteImage((frames_dir / name).string(), views[k].rgb);
    }
  }
  MaybeEncodeVideo(frames_dir, dir / "turntable.mp4");
}

}  // namespace

void RenderOptions::Check() const {
  CheckViewOptions(*this);
  GH_CHECK_OPTION(turntable >= 0 && turntable <= 3600, "turntable", "must lie in [0, 3600] frames");
  GH_CHECK_OPTION(cfg >= -1.0 && cfg <= 3.0, "cfg", "must lie in [-1, 3]");
  ParseSeedList(seeds, "seeds");
  model::ParseNumberList(yaws, "yaws");
  eval::MetricsOptionsOf(*this).Check();
}

void Render::Run(const RenderOptions& o) {
  Timer timer;
  LogHeading("render");
  const auto seeds = ParseSeedList(o.seeds, "seeds");
  const auto yaws = model::ParseNumberList(o.yaws, "yaws");
  model::HeadRenderer renderer(o.network, o.device, o.threads);
  LogInfo("snapshot %s", renderer.snapshot().c_str());
  const fs::path out_dir(o.out);
  RequireWritableDir(out_dir, "out");
  RemoveStaleTemps(out_dir);  // a killed run's temporaries
  io::WriteRunRecord(out_dir, "render", Json(o));
  std::vector<Camera> cams;
  for (double yaw : yaws) cams.push_back(OrbitCamera(yaw, o.pitch));
  std::vector<Image> sheet_cells;
  std::vector<io::ViewerHead> viewer_heads;
  Progress progress("heads", static_cast<long>(seeds.size()));
  for (uint32_t seed : seeds) {
    const fs::path dir = out_dir / SeedDirName(seed);
    fs::create_directories(dir);
    RemoveStaleTemps(dir);
    auto [w_hair, w_face] = renderer.MapSeeds({seed}, o.trunc);
    auto out = renderer.Synthesize(w_hair, w_face, o.cfg);
    const auto views = renderer.RenderViews(out, 0, cams, o.res, o.normals);
    std::vector<Image> rgb_row, seg_row, normal_row;
    for (size_t k = 0; k < views.size(); ++k) {
      WriteView(dir, YawName(yaws[k]), views[k], o.normals);
      rgb_row.push_back(views[k].rgb);
      seg_row.push_back(ColorizeSegmentation(views[k].seg));
      if (o.normals) normal_row.push_back(views[k].hair_normals);
    }
    sheet_cells.insert(sheet_cells.end(), rgb_row.begin(), rgb_row.end());
    sheet_cells.insert(sheet_cells.end(), seg_row.begin(), seg_row.end());
    sheet_cells.insert(sheet_cells.end(), normal_row.begin(), normal_row.end());
    WriteExports(dir, renderer, out, 0, o.ply || o.viewer, o.mesh);
    viewer_heads.push_back({"seed " + std::to_string(seed), seed, seed, o.cfg,
                            dir / "gaussians_all.ply", dir / "gaussians_face.ply",
                            dir / "gaussians_hair.ply"});
    if (o.turntable > 0) WriteTurntable(renderer, out, dir, o.turntable, o.pitch, o.res);
    progress.Step();
  }
  progress.Finish();
  // Contact sheet: per seed a row of RGB views, one of segmentation, one of hair-mesh normals.
  const int thumb = std::min(o.res, 192);
  for (auto& cell : sheet_cells) cell = ResizeBilinear(cell, thumb, thumb);
  WriteImage((out_dir / "contact_sheet.png").string(),
             MakeGrid(sheet_cells, static_cast<int>(yaws.size()), 2, 1.0f));
  if (o.viewer) {
    io::WriteViewer(out_dir, "render", renderer.snapshot(), OrbitCamera(0, o.pitch), viewer_heads);
  }
  if (!o.metrics.empty()) eval::RunMetrics(eval::MetricsOptionsOf(o), renderer);
  LogInfo("wrote %zu heads to %s (contact_sheet.png) in %s", seeds.size(), o.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh::stages
