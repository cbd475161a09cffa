#include "app/stages.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>

#include "app/distribution_metrics.h"
#include "app/head_renderer.h"
#include "app/viewer.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "base/runrecord.h"
#include "base/torch_device.h"
#include "eval/features.h"
#include "eval/metrics.h"
#include "geom/mesh_raster.h"
#include "model/train.h"
#include "teacher/teacher.h"

namespace gh {

namespace {

constexpr const char* kMetricNames[] = {"fid", "fid_swap", "fidelity", "id"};
// Fewest pixels a face or hair region needs for its mean colour to count in the fidelity metric.
constexpr long kMinRegionPixels = 16;

std::vector<std::string> SplitList(const std::string& text) {
  std::vector<std::string> items;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" "));
    item.erase(item.find_last_not_of(" ") + 1);
    if (!item.empty()) items.push_back(item);
  }
  return items;
}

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

// --- Evaluation
// -----------------------------------------------------------------------------------

void AppendMetric(const fs::path& run_dir, const std::string& name, const Json& line) {
  const fs::path path = run_dir / ("metric-" + name + ".jsonl");
  std::ofstream out(path, std::ios::app);
  if (!out) throw Error("cannot append to " + path.string());
  out << line.dump() << "\n";
  out.close();
  if (!out) throw Error("cannot append to " + path.string() + " (disk full?)");
  LogInfo("%s", line.dump().c_str());
}

void RunMetrics(const RenderOptions& o, HeadRenderer& renderer) {
  const fs::path run_dir = fs::path(renderer.snapshot()).parent_path();
  const auto names = SplitList(o.metrics);
  auto wants = [&](const char* n) {
    return std::find(names.begin(), names.end(), n) != names.end();
  };
  Json base = Json::object();
  base["snapshot"] = fs::path(renderer.snapshot()).filename().string();
  base["timestamp"] = NowUtcIso8601();
  if (wants("fid") || wants("fid_swap")) {
    LogHeading("Distribution metrics");
    Json line = base;
    line.update(ComputeDistributionMetrics(o, renderer, wants("fid"), wants("fid_swap")));
    AppendMetric(run_dir, line.at("metric").get<std::string>(), line);
  }
  if (wants("fidelity")) {
    LogHeading("Fidelity to the teacher (held-out seeds)");
    Timer timer;
    const auto seeds = ParseSeedList(o.eval_seeds, "eval_seeds");
    PoseSamplerOptions poses;
    std::mt19937_64 rng(777);
    double psnr = 0, ssim = 0, iou = 0, miou = 0;
    int n = 0;
    // Where the error is: squared RGB error summed per teacher label (background, face, hair).
    double region_se[3] = {0, 0, 0};
    // Silhouette errors: pixels the student covers and the teacher does not (spill) and the
    // reverse (miss), as shares of the image, and the student's mask centroid minus the teacher's.
    double spill = 0, miss = 0, shift_x = 0, shift_y = 0, spill_hair = 0;
    // The same spill for the label render of the meshes the Gaussians sit on (face template and
    // the hair mesh M(theta)): is a fat silhouette the mesh's or the Gaussians' around it?
    double mesh_spill = 0, mesh_spill_hair = 0;
    long region_px[3] = {0, 0, 0};
    std::vector<Image> grid;  // per held-out seed (first 8): teacher, student, |error| x 2
    // Does the student draw what the latent decides? Per view, the mean colour of the face and
    // hair regions (each image's own segmentation) and the hair's share of the image.
    std::vector<std::vector<double>> colour_teacher[3], colour_student[3];
    std::vector<double> hair_area_teacher, hair_area_student;
    Progress progress("fidelity", static_cast<long>(seeds.size()));
    for (uint32_t seed : seeds) {
      std::vector<Camera> cams;
      for (int k = 0; k < o.eval_cameras; ++k) {
        const Pose p = SamplePose(poses, rng);
        cams.push_back(OrbitCamera(p.yaw_deg, p.pitch_deg));
      }
      ProceduralTeacher teacher(LatentFromSeed(seed));
      for (const Camera& cam : cams) {
        // Conditioned on the true camera, as the reconstruction losses are in training.
        torch::NoGradGuard no_grad;
        auto [w_hair, w_face] = renderer.generator()->Map(model::LatentsFromSeeds({seed}),
                                                          CameraLabelsTensor({cam}), 1.0);
        auto out = renderer.Synthesize(w_hair, w_face, 1.0);
        const HeadView v = renderer.RenderViews(out, 0, {cam}, o.metric_res, false)[0];
        const torch::Tensor mesh_labels =
            model::RenderHeadMeshLabels(renderer.generator(), out.hair_vertices.to(torch::kCPU),
                                        WorldFromCamTensor({cam}), KNormTensor({cam}),
                                        o.metric_res)[0]
                .contiguous();
        const TeacherRender t = teacher.Render(cam, o.metric_res, o.metric_res);
        LabelImage mask(o.metric_res, o.metric_res);
        for (size_t i = 0; i < mask.data.size(); ++i) mask.data[i] = v.seg.data[i] > 0 ? 255 : 0;
        psnr += Psnr(v.rgb, t.rgb);
        const RegionError region = SquaredErrorByLabel(v.rgb, t.rgb, t.seg, 3);
        for (int k = 0; k < 3; ++k)
          region_se[k] += region.squared_error[k], region_px[k] += region.pixels[k];
        if (grid.size() < 8 * 3 && &cam == &cams.front()) {
          Image err = v.rgb;
          for (size_t i = 0; i < err.data.size(); ++i)
            err.data[i] = std::min(1.0f, 2.0f * std::abs(v.rgb.data[i] - t.rgb.data[i]));
          grid.push_back(t.rgb);
          grid.push_back(v.rgb);
          grid.push_back(err);
        }
        for (int label : {1, 2}) {
          const RegionColour ct = MeanColourOfLabel(t.rgb, t.seg, label);
          const RegionColour cs = MeanColourOfLabel(v.rgb, v.seg, label);
          if (ct.pixels >= kMinRegionPixels && cs.pixels >= kMinRegionPixels) {
            colour_teacher[label].push_back(ct.mean);
            colour_student[label].push_back(cs.mean);
          }
          if (label == 2) {
            hair_area_teacher.push_back(static_cast<double>(ct.pixels) / t.seg.data.size());
            hair_area_student.push_back(static_cast<double>(cs.pixels) / v.seg.data.size());
          }
        }
        ssim += Ssim(v.rgb, t.rgb);
        iou += MaskIou(mask, t.mask);
        LabelImage mesh_seg(o.metric_res, o.metric_res);
        const float* mesh_label = mesh_labels.data_ptr<float>();
        for (size_t i = 0; i < mesh_seg.data.size(); ++i)
          mesh_seg.data[i] = static_cast<uint8_t>(std::lround(mesh_label[i]));
        const SilhouetteError gauss_sil = CompareSilhouettes(v.seg, t.mask);
        const SilhouetteError mesh_sil = CompareSilhouettes(mesh_seg, t.mask);
        spill += gauss_sil.spill, spill_hair += gauss_sil.spill_hair, miss += gauss_sil.miss;
        shift_x += gauss_sil.shift_x_px, shift_y += gauss_sil.shift_y_px;
        mesh_spill += mesh_sil.spill, mesh_spill_hair += mesh_sil.spill_hair;
        double m = 0;
        int classes = 0;
        for (int label : {1, 2}) {
          const double l = LabelIou(v.seg, t.seg, label);
          if (!std::isnan(l)) m += l, ++classes;
        }
        miou += classes ? m / classes : 1.0;
        ++n;
      }
      progress.Step();
    }
    progress.Finish();
    Json line = base;
    line["metric"] = "fidelity";
    line["results"] = {{"psnr", psnr / n},
                       {"ssim", ssim / n},
                       {"mask_iou", iou / n},
                       {"seg_miou_face_hair", miou / n}};
    // Share of the squared error and PSNR within each region of the teacher's segmentation.
    const double total_se = region_se[0] + region_se[1] + region_se[2];
    const char* region_names[3] = {"background", "face", "hair"};
    for (int k = 0; k < 3; ++k) {
      line["results"][std::string("error_share_") + region_names[k]] =
          total_se > 0 ? region_se[k] / total_se : 0.0;
      const double mse = region_px[k] ? region_se[k] / (3.0 * region_px[k]) : 0.0;
      line["results"][std::string("psnr_") + region_names[k]] =
          mse > 0 ? 10.0 * std::log10(1.0 / mse) : 0.0;
      line["results"][std::string("pixel_share_") + region_names[k]] =
          static_cast<double>(region_px[k]) / (region_px[0] + region_px[1] + region_px[2]);
    }
    // Colour error of each region's mean against the spread of the teacher's means (the error of
    // always drawing the average colour), and the correlation of the hair's brightness and area.
    auto distance = [](const std::vector<double>& a, const std::vector<double>& b) {
      double d = 0;
      for (size_t k = 0; k < a.size(); ++k) d += (a[k] - b[k]) * (a[k] - b[k]);
      return std::sqrt(d);
    };
    auto luma = [](const std::vector<double>& c) {
      return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    };
    for (int label : {1, 2}) {
      const auto& ct = colour_teacher[label];
      const auto& cs = colour_student[label];
      const std::string name = label == 1 ? "face" : "hair";
      if (ct.empty()) continue;
      std::vector<double> average(ct[0].size(), 0.0);
      for (const auto& c : ct)
        for (size_t k = 0; k < c.size(); ++k) average[k] += c[k] / ct.size();
      double error = 0, spread = 0;
      std::vector<double> luma_t, luma_s;
      for (size_t i = 0; i < ct.size(); ++i) {
        error += distance(cs[i], ct[i]) / ct.size();
        spread += distance(average, ct[i]) / ct.size();
        luma_t.push_back(luma(ct[i]));
        luma_s.push_back(luma(cs[i]));
      }
      line["results"][name + "_colour_error"] = error;
      line["results"][name + "_colour_spread"] = spread;
      const double r = Correlation(luma_t, luma_s);
      line["results"][name + "_luma_corr"] = std::isnan(r) ? Json(nullptr) : Json(r);
    }
    const double area_r = Correlation(hair_area_teacher, hair_area_student);
    line["results"]["hair_area_corr"] = std::isnan(area_r) ? Json(nullptr) : Json(area_r);
    const fs::path grid_path = fs::path(o.out) / "fidelity_grid.png";
    WriteImage(grid_path.string(), MakeGrid(grid, 6, 2, 1.0f));
    LogInfo("fidelity grid (teacher | student | 2 |error|, first camera of each seed): %s",
            grid_path.string().c_str());
    line["results"]["mask_spill_share"] = spill / n;
    line["results"]["mask_spill_hair_share"] = spill_hair / n;  // spill the student calls hair
    line["results"]["mask_miss_share"] = miss / n;
    line["results"]["mesh_spill_share"] = mesh_spill / n;
    line["results"]["mesh_spill_hair_share"] = mesh_spill_hair / n;
    line["results"]["mask_shift_x_px"] = shift_x / n;
    line["results"]["mask_shift_y_px"] = shift_y / n;
    line["num_views"] = n;
    line["resolution"] = o.metric_res;
    line["total_time"] = timer.Seconds();
    AppendMetric(run_dir, "fidelity", line);
  }
  if (wants("id")) {
    LogHeading("Multi-view identity consistency");
    Json line = base;
    line["metric"] = "id_consistency";
    if (o.id_net.empty()) {
      LogWarn(
          "no --id-net given: multi-view identity consistency needs a face-recognition "
          "TorchScript network (e.g. ArcFace); not computed");
      line["results"] = {{"id_consistency", nullptr}};
      line["skipped"] = "no --id-net given";
    } else {
      IdentityNetwork net(o.id_net, o.device);
      const auto seeds = ParseSeedList(o.eval_seeds, "eval_seeds");
      double total = 0;
      int pairs = 0;
      for (uint32_t seed : seeds) {
        auto [w_hair, w_face] = renderer.MapSeeds({seed}, o.trunc);
        auto out = renderer.Synthesize(w_hair, w_face, o.cfg);
        // Frontal reference against views within the face-visible range (as the paper's protocol).
        std::vector<Camera> cams;
        for (double yaw : {0.0, -30.0, 30.0, -60.0, 60.0}) cams.push_back(OrbitCamera(yaw, 0));
        std::vector<Image> images;
        for (const auto& v : renderer.RenderViews(out, 0, cams, o.metric_res, false))
          images.push_back(v.rgb);
        const auto e = net.Embed(images);
        const int d = net.Dim();
        for (size_t k = 1; k < images.size(); ++k) {
          double dot = 0;
          for (int j = 0; j < d; ++j) dot += e[j] * e[k * d + j];
          total += dot;
          ++pairs;
        }
      }
      line["results"] = {{"id_consistency", total / std::max(pairs, 1)}};
      line["num_pairs"] = pairs;
    }
    AppendMetric(run_dir, "id", line);
  }
}

}  // namespace

void RenderOptions::Check() const {
  CheckCommon(network, trunc, res, threads, device);
  GH_CHECK_OPTION(turntable >= 0 && turntable <= 3600, "turntable", "must lie in [0, 3600] frames");
  GH_CHECK_OPTION(std::abs(pitch) < 89.0, "pitch", "must lie in (-89, 89) degrees");
  GH_CHECK_OPTION(cfg >= -1.0 && cfg <= 3.0, "cfg", "must lie in [-1, 3]");
  ParseSeedList(seeds, "seeds");
  ParseNumberList(yaws, "yaws");
  for (const auto& m : SplitList(metrics)) {
    const bool known =
        std::find(std::begin(kMetricNames), std::end(kMetricNames), m) != std::end(kMetricNames);
    GH_CHECK_OPTION(known, "metrics",
                    "has an unknown metric '" + m + "' (fid, fid_swap, fidelity, id)");
  }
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
  if (!o.metrics.empty()) RunMetrics(o, renderer);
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
