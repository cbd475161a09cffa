#include "app/stages.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "app/viewer.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "base/runrecord.h"
#include "base/torch_device.h"
#include "eval/run_metrics.h"
#include "geom/mesh_raster.h"
#include "model/head_renderer.h"
#include "model/train.h"
#include "teacher/teacher.h"

namespace gh {

namespace {

std::string SeedDirName(uint32_t seed) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "seed%04u", seed);
  return buf;
}

std::string YawName(double yaw) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "yaw%+04d", static_cast<int>(std::lround(yaw)));
  return buf;
}

void CheckCommon(const std::string& network, double trunc, int res, int threads,
                 const std::string& device) {
  GH_CHECK_OPTION(!network.empty(), "network", "is required (a snapshot .pt or a run folder)");
  GH_CHECK_OPTION(trunc >= 0.0 && trunc <= 2.0, "trunc", "must lie in [0, 2]");
  GH_CHECK_OPTION(res >= 16 && res <= 4096, "res", "must lie in [16, 4096] pixels");
  GH_CHECK_OPTION(threads >= 0, "threads", "must be >= 0 (0 = all cores)");
  ParseTorchDevice(device);  // before any input is read: a bad or unavailable device is exit 2
}

// Writes every output of one view under `dir/prefix_*`.
void WriteView(const fs::path& dir, const std::string& prefix, const HeadView& v, bool normals) {
  WriteImage((dir / (prefix + "_rgb.png")).string(), v.rgb);
  WriteImage((dir / (prefix + "_alpha.png")).string(), v.alpha);
  WriteImage((dir / (prefix + "_seg.png")).string(), ColorizeSegmentation(v.seg));
  WriteLabelImage((dir / (prefix + "_labels.png")).string(), v.seg);
  WriteImage((dir / (prefix + "_depth.exr")).string(), v.depth);
  WriteImage((dir / (prefix + "_depth.png")).string(), DepthToImage(v.depth));
  if (normals) WriteImage((dir / (prefix + "_normals.png")).string(), v.hair_normals);
}

void WriteExports(const fs::path& dir, HeadRenderer& renderer, const model::GeneratorOutput& out,
                  int index, bool ply, bool mesh) {
  if (ply) {
    for (const char* part : {"all", "hair", "face"}) {
      WriteGaussianPly((dir / (std::string("gaussians_") + part + ".ply")).string(),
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

// What the metrics need of the render options.
MetricsOptions MetricsOptionsOf(const RenderOptions& o) {
  MetricsOptions m;
  m.metrics = o.metrics;
  m.out = o.out;
  m.device = o.device;
  m.trunc = o.trunc;
  m.cfg = o.cfg;
  m.data = o.data;
  m.num_samples = o.num_samples;
  m.feature_net = o.feature_net;
  m.id_net = o.id_net;
  m.eval_seeds = o.eval_seeds;
  m.eval_cameras = o.eval_cameras;
  m.metric_res = o.metric_res;
  return m;
}

}  // namespace

void RenderOptions::Check() const {
  CheckCommon(network, trunc, res, threads, device);
  GH_CHECK_OPTION(turntable >= 0 && turntable <= 3600, "turntable", "must lie in [0, 3600] frames");
  GH_CHECK_OPTION(std::abs(pitch) < 89.0, "pitch", "must lie in (-89, 89) degrees");
  GH_CHECK_OPTION(cfg >= -1.0 && cfg <= 3.0, "cfg", "must lie in [-1, 3]");
  ParseSeedList(seeds, "seeds");
  ParseNumberList(yaws, "yaws");
  CheckMetricList(metrics);
  GH_CHECK_OPTION(num_samples >= 2, "num_samples", "must be >= 2");
  GH_CHECK_OPTION(eval_cameras >= 1, "eval_cameras", "must be >= 1");
  GH_CHECK_OPTION(metric_res >= 16 && metric_res <= 1024, "metric_res", "must lie in [16, 1024]");
  ParseSeedList(eval_seeds, "eval_seeds");
  if (viewer) RequireViewerBundle();
}

void RunRender(const RenderOptions& o) {
  Timer timer;
  LogHeading("render");
  const auto seeds = ParseSeedList(o.seeds, "seeds");
  const auto yaws = ParseNumberList(o.yaws, "yaws");
  HeadRenderer renderer(o.network, o.device, o.threads);
  LogInfo("snapshot %s", renderer.snapshot().c_str());
  const fs::path out_dir(o.out);
  RequireWritableDir(out_dir, "out");
  WriteRunRecord(out_dir, "render", Json(o));
  std::vector<Camera> cams;
  for (double yaw : yaws) cams.push_back(OrbitCamera(yaw, o.pitch));
  std::vector<Image> sheet_cells;
  std::vector<ViewerHead> viewer_heads;
  Progress progress("heads", static_cast<long>(seeds.size()));
  for (uint32_t seed : seeds) {
    const fs::path dir = out_dir / SeedDirName(seed);
    fs::create_directories(dir);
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
    if (o.turntable > 0) {
      const fs::path frames = dir / "turntable";
      fs::create_directories(frames);
      const int batch = 8;
      for (int start = 0; start < o.turntable; start += batch) {
        std::vector<Camera> tcams;
        for (int f = start; f < std::min(o.turntable, start + batch); ++f) {
          tcams.push_back(OrbitCamera(360.0 * f / o.turntable, o.pitch));
        }
        const auto tviews = renderer.RenderViews(out, 0, tcams, o.res, false);
        for (size_t k = 0; k < tviews.size(); ++k) {
          char name[32];
          std::snprintf(name, sizeof(name), "frame_%04d.png", static_cast<int>(start + k));
          WriteImage((frames / name).string(), tviews[k].rgb);
        }
      }
      MaybeEncodeVideo(frames, dir / "turntable.mp4");
    }
    progress.Step();
  }
  progress.Finish();
  // Contact sheet: per seed a row of RGB views, one of segmentation, one of hair-mesh normals.
  const int thumb = std::min(o.res, 192);
  for (auto& cell : sheet_cells) cell = ResizeBilinear(cell, thumb, thumb);
  WriteImage((out_dir / "contact_sheet.png").string(),
             MakeGrid(sheet_cells, static_cast<int>(yaws.size()), 2, 1.0f));
  if (o.viewer)
    WriteViewer(out_dir, "render", renderer.snapshot(), OrbitCamera(0, o.pitch), viewer_heads);
  if (!o.metrics.empty()) RunMetrics(MetricsOptionsOf(o), renderer);
  LogInfo("wrote %zu heads to %s (contact_sheet.png) in %s", seeds.size(), o.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
}

void SwapOptions::Check() const {
  CheckCommon(network, trunc, res, threads, device);
  GH_CHECK_OPTION(face_seed >= 0, "face_seed", "must be >= 0");
  GH_CHECK_OPTION(hair_seed >= 0, "hair_seed", "must be >= 0");
  for (double w : ParseNumberList(cfg, "cfg")) {
    GH_CHECK_OPTION(w >= -1.0 && w <= 3.0, "cfg", "factors must lie in [-1, 3]");
  }
  ParseNumberList(yaws, "yaws");
  GH_CHECK_OPTION(std::abs(pitch) < 89.0, "pitch", "must lie in (-89, 89) degrees");
  GH_CHECK_OPTION(interpolate.empty() || interpolate == "hair" || interpolate == "face",
                  "interpolate", "must be hair or face");
  GH_CHECK_OPTION(steps >= 2 && steps <= 64, "steps", "must lie in [2, 64]");
  if (!pairs.empty()) RequireFile(pairs, "pairs file");
  if (viewer) RequireViewerBundle();
}

namespace {
std::vector<std::pair<uint32_t, uint32_t>> ReadPairs(const std::string& path) {
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  std::istringstream in(ReadText(path));
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    std::istringstream ls(line);
    long long a = -1, b = -1;
    std::string rest;
    if (!(ls >> a >> b) || (ls >> rest) || a < 0 || b < 0 || a > 4294967295LL || b > 4294967295LL) {
      throw InputError(path, "line " + std::to_string(line_no) +
                                 ": expected 'face_seed hair_seed' (two seeds), got '" + line +
                                 "'");
    }
    pairs.emplace_back(static_cast<uint32_t>(a), static_cast<uint32_t>(b));
  }
  if (pairs.empty()) throw InputError(path, "no pairs in file");
  return pairs;
}
}  // namespace

void RunSwap(const SwapOptions& o) {
  Timer timer;
  LogHeading("swap");
  HeadRenderer renderer(o.network, o.device, o.threads);
  const auto omegas = ParseNumberList(o.cfg, "cfg");
  const auto yaws = ParseNumberList(o.yaws, "yaws");
  std::vector<Camera> cams;
  for (double yaw : yaws) cams.push_back(OrbitCamera(yaw, o.pitch));
  const fs::path out_dir(o.out);
  RequireWritableDir(out_dir, "out");
  WriteRunRecord(out_dir, "swap", Json(o));
  const auto pairs = o.pairs.empty()
                         ? std::vector<std::pair<uint32_t, uint32_t>>{{o.face_seed, o.hair_seed}}
                         : ReadPairs(o.pairs);
  std::vector<ViewerHead> viewer_heads;
  Progress progress("pairs", static_cast<long>(pairs.size()));
  for (const auto& [face_seed, hair_seed] : pairs) {
    char name[64];
    std::snprintf(name, sizeof(name), "face%04u_hair%04u", face_seed, hair_seed);
    const fs::path dir = out_dir / name;
    fs::create_directories(dir);
    auto [wh_face, wf_face] = renderer.MapSeeds({face_seed}, o.trunc);
    auto [wh_hair, wf_hair] = renderer.MapSeeds({hair_seed}, o.trunc);
    (void)wf_hair;
    std::vector<Image> cells;
    // Row per subject: the face seed as generated, the hair seed as generated, then the swap per
    // omega.
    // With --viewer every row's Gaussians are exported: the page shows each head it lists.
    auto add_row = [&](const torch::Tensor& w_hair, const torch::Tensor& w_face, double omega,
                       const std::string& prefix, bool swap_row, uint32_t row_face,
                       uint32_t row_hair, const std::string& title) {
      auto out = renderer.Synthesize(w_hair, w_face, omega);
      if (o.viewer || (o.ply && swap_row)) {
        const std::string stem = prefix + "_gaussians_";
        for (const char* part : {"all", "hair", "face"}) {
          WriteGaussianPly((dir / (stem + part + ".ply")).string(),
                           renderer.ExportGaussians(out, 0, part));
        }
        viewer_heads.push_back({title, row_face, row_hair, omega, dir / (stem + "all.ply"),
                                dir / (stem + "face.ply"), dir / (stem + "hair.ply")});
      }
      const auto views = renderer.RenderViews(out, 0, cams, o.res, false);
      for (size_t k = 0; k < views.size(); ++k) {
        cells.push_back(views[k].rgb);
        WriteImage((dir / (prefix + "_" + YawName(yaws[k]) + "_rgb.png")).string(), views[k].rgb);
        WriteImage((dir / (prefix + "_" + YawName(yaws[k]) + "_seg.png")).string(),
                   ColorizeSegmentation(views[k].seg));
      }
      return out;
    };
    const std::string face_name = "seed " + std::to_string(face_seed);
    const std::string hair_name = "seed " + std::to_string(hair_seed);
    add_row(wh_face, wf_face, 1.0, "face_source", false, face_seed, face_seed,
            face_name + " (face source)");
    add_row(wh_hair, wf_hair, 1.0, "hair_source", false, hair_seed, hair_seed,
            hair_name + " (hair source)");
    for (double omega : omegas) {
      char prefix[32];
      std::snprintf(prefix, sizeof(prefix), "swap_cfg%.2f", omega);
      char title[96];
      std::snprintf(title, sizeof(title), "face %u + hair %u, omega %.2f", face_seed, hair_seed,
                    omega);
      add_row(wh_hair, wf_face, omega, prefix, true, face_seed, hair_seed, title);
    }
    WriteImage((dir / "swap_grid.png").string(),
               MakeGrid(cells, static_cast<int>(yaws.size()), 2, 1.0f));
    std::string rows = "face seed, hair seed";
    for (double omega : omegas) {
      char text[48];
      std::snprintf(text, sizeof(text), ", swap at omega %g", omega);
      rows += text;
    }
    LogInfo("%s: rows %s; columns yaw %s", (dir / "swap_grid.png").c_str(), rows.c_str(),
            o.yaws.c_str());
    if (!o.interpolate.empty()) {
      // Latent interpolation strip: lerp one latent from face_seed's to hair_seed's, keep the
      // other.
      std::vector<Image> strip;
      for (int s = 0; s < o.steps; ++s) {
        const double t = static_cast<double>(s) / (o.steps - 1);
        torch::Tensor w_hair = o.interpolate == "hair" ? torch::lerp(wh_face, wh_hair, t) : wh_face;
        torch::Tensor w_face = o.interpolate == "face" ? torch::lerp(wf_face, wf_hair, t) : wf_face;
        auto out = renderer.Synthesize(w_hair, w_face, omegas.back());
        for (const auto& v : renderer.RenderViews(out, 0, {cams.front()}, o.res, false))
          strip.push_back(v.rgb);
      }
      WriteImage((dir / ("lerp_" + o.interpolate + ".png")).string(),
                 MakeGrid(strip, o.steps, 2, 1.0f));
    }
    progress.Step();
  }
  progress.Finish();
  if (o.viewer) {
    // A seed met in several pairs was exported in each pair's folder: list it once.
    std::vector<ViewerHead> unique;
    for (const ViewerHead& h : viewer_heads) {
      const bool seen = std::any_of(unique.begin(), unique.end(), [&](const ViewerHead& u) {
        return u.face_seed == h.face_seed && u.hair_seed == h.hair_seed && u.omega == h.omega;
      });
      if (!seen) unique.push_back(h);
    }
    WriteViewer(out_dir, "swap", renderer.snapshot(), OrbitCamera(0, o.pitch), unique);
  }
  LogInfo("wrote %zu swaps to %s in %s", pairs.size(), o.out.c_str(),
          FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh
