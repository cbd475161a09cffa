#include "eval/run_metrics.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "base/runrecord.h"
#include "eval/distribution_metrics.h"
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

std::vector<std::string> SplitMetricList(const std::string& text) {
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

void AppendMetric(const fs::path& run_dir, const std::string& name, const Json& line) {
  const fs::path path = run_dir / ("metric-" + name + ".jsonl");
  std::ofstream out(path, std::ios::app);
  if (!out) throw Error("cannot append to " + path.string());
  out << line.dump() << "\n";
  out.close();
  if (!out) throw Error("cannot append to " + path.string() + " (disk full?)");
  LogInfo("%s", line.dump().c_str());
}

}  // namespace

void CheckMetricList(const std::string& metrics) {
  for (const auto& m : SplitMetricList(metrics)) {
    const bool known =
        std::find(std::begin(kMetricNames), std::end(kMetricNames), m) != std::end(kMetricNames);
    GH_CHECK_OPTION(known, "metrics",
                    "has an unknown metric '" + m + "' (fid, fid_swap, fidelity, id)");
  }
}

void RunMetrics(const MetricsOptions& o, HeadRenderer& renderer) {
  const fs::path run_dir = fs::path(renderer.snapshot()).parent_path();
  const auto names = SplitMetricList(o.metrics);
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

}  // namespace gh
