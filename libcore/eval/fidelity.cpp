#include "eval/fidelity.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <random>
#include <string>

#include "base/fileio.h"
#include "base/log.h"
#include "base/rng.h"
#include "eval/metrics.h"
#include "geom/mesh_raster.h"
#include "model/generator.h"
#include "model/losses.h"

namespace gh::eval {

namespace {

// Seeds of the baseline's teacher subjects (far from the held-out and training seeds).
constexpr uint32_t kBaselineSeed = 2000000u;
// Seed of the held-out cameras' draw.
constexpr uint64_t kCameraSeed = 777;

// Mean IoU of the face and hair labels (those present in either image; 1 when neither is).
double FaceHairMiou(const LabelImage& a, const LabelImage& b) {
  double m = 0;
  int classes = 0;
  for (int label : {1, 2}) {
    const double l = LabelIou(a, b, label);
    if (!std::isnan(l)) m += l, ++classes;
  }
  return classes ? m / classes : 1.0;
}

// 255 where a student's render covers a pixel (labels > 0).
LabelImage CoverMask(const LabelImage& seg) {
  LabelImage mask(seg.width, seg.height);
  for (size_t i = 0; i < mask.data.size(); ++i) mask.data[i] = seg.data[i] > 0 ? 255 : 0;
  return mask;
}

double Distance(const std::vector<double>& a, const std::vector<double>& b) {
  double d = 0;
  for (size_t k = 0; k < a.size(); ++k) d += (a[k] - b[k]) * (a[k] - b[k]);
  return std::sqrt(d);
}

double Luma(const std::vector<double>& c) { return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]; }

Json CorrelationOrNull(const std::vector<double>& a, const std::vector<double>& b) {
  const double r = Correlation(a, b);
  return std::isnan(r) ? Json(nullptr) : Json(r);
}

// The per-view mean of teacher renders: RGB mean, mask where the mean coverage exceeds one half,
// the majority label.
teacher::TeacherRender MeanRender(const std::vector<teacher::TeacherRender>& renders) {
  const teacher::TeacherRender& first = renders.front();
  const size_t pixels = first.seg.data.size();
  teacher::TeacherRender mean{Image(first.rgb.width, first.rgb.height, 3, 0.0f),
                              LabelImage(first.seg.width, first.seg.height),
                              LabelImage(first.seg.width, first.seg.height)};
  std::vector<double> rgb(pixels * 3, 0.0), cover(pixels, 0.0);
  std::vector<int> votes(pixels * 3, 0);
  for (const teacher::TeacherRender& r : renders) {
    for (size_t i = 0; i < rgb.size(); ++i) rgb[i] += r.rgb.data[i];
    for (size_t i = 0; i < pixels; ++i) {
      cover[i] += r.mask.data[i] / 255.0;
      ++votes[i * 3 + std::min<int>(r.seg.data[i], 2)];
    }
  }
  const double n = static_cast<double>(renders.size());
  for (size_t i = 0; i < rgb.size(); ++i) mean.rgb.data[i] = static_cast<float>(rgb[i] / n);
  for (size_t i = 0; i < pixels; ++i) {
    mean.mask.data[i] = cover[i] / n > 0.5 ? 255 : 0;
    const int* v = &votes[i * 3];
    mean.seg.data[i] = static_cast<uint8_t>(std::max_element(v, v + 3) - v);
  }
  return mean;
}

// The label render of the meshes under the Gaussians of item 0 of `out`, per camera.
std::vector<LabelImage> MeshLabels(model::HeadRenderer& renderer, const model::GeneratorOutput& out,
                                   const std::vector<Camera>& cameras, int res) {
  std::vector<LabelImage> images;
  for (const Camera& cam : cameras) {
    const torch::Tensor labels =
        model::RenderHeadMeshLabels(renderer.generator(), out.hair_vertices.to(torch::kCPU),
                                    geom::WorldFromCamTensor({cam}), geom::KNormTensor({cam}),
                                    res)[0]
            .contiguous();
    LabelImage seg(res, res);
    const float* l = labels.data_ptr<float>();
    for (size_t i = 0; i < seg.data.size(); ++i)
      seg.data[i] = static_cast<uint8_t>(std::lround(l[i]));
    images.push_back(seg);
  }
  return images;
}

// Teacher | student | 2 |error| of one view.
void AddGridRow(const model::HeadView& v, const teacher::TeacherRender& t,
                std::vector<Image>* grid) {
  Image err = v.rgb;
  for (size_t i = 0; i < err.data.size(); ++i)
    err.data[i] = std::min(1.0f, 2.0f * std::abs(v.rgb.data[i] - t.rgb.data[i]));
  grid->push_back(t.rgb);
  grid->push_back(v.rgb);
  grid->push_back(err);
}

}  // namespace

Json FidelityAccumulator::Add(const model::HeadView& v, const LabelImage& mesh_labels,
                              const teacher::TeacherRender& t) {
  Json view = Json::object();
  const double psnr = Psnr(v.rgb, t.rgb);
  psnr_ += psnr;
  view["psnr"] = psnr;
  const RegionError region = SquaredErrorByLabel(v.rgb, t.rgb, t.seg, 3);
  for (int k = 0; k < 3; ++k)
    region_se_[k] += region.squared_error[k], region_px_[k] += region.pixels[k];
  for (int label : {1, 2}) {
    const RegionColour ct = MeanColourOfLabel(t.rgb, t.seg, label);
    const RegionColour cs = MeanColourOfLabel(v.rgb, v.seg, label);
    Json colour = nullptr;
    if (ct.pixels >= model::kMinColourRegionPixels && cs.pixels >= model::kMinColourRegionPixels) {
      colour_teacher_[label].push_back(ct.mean);
      colour_student_[label].push_back(cs.mean);
      colour = {{"teacher_rgb", ct.mean},
                {"student_rgb", cs.mean},
                {"colour_error", Distance(cs.mean, ct.mean)}};
    }
    view[label == 1 ? "face" : "hair"] = colour;
    if (label == 2) {
      hair_area_teacher_.push_back(static_cast<double>(ct.pixels) / t.seg.data.size());
      hair_area_student_.push_back(static_cast<double>(cs.pixels) / v.seg.data.size());
      view["hair_area_teacher"] = hair_area_teacher_.back();
      view["hair_area_student"] = hair_area_student_.back();
    }
  }
  const double ssim = Ssim(v.rgb, t.rgb), iou = MaskIou(CoverMask(v.seg), t.mask);
  ssim_ += ssim;
  iou_ += iou;
  view["ssim"] = ssim;
  view["mask_iou"] = iou;
  const SilhouetteError sil = CompareSilhouettes(v.seg, t.mask);
  spill_ += sil.spill, spill_hair_ += sil.spill_hair, miss_ += sil.miss;
  shift_x_ += sil.shift_x_px, shift_y_ += sil.shift_y_px;
  if (!mesh_labels.data.empty()) {
    const SilhouetteError mesh = CompareSilhouettes(mesh_labels, t.mask);
    mesh_spill_ += mesh.spill, mesh_spill_hair_ += mesh.spill_hair;
    ++mesh_views_;
  }
  const double miou = FaceHairMiou(v.seg, t.seg);
  miou_ += miou;
  view["seg_miou_face_hair"] = miou;
  ++views_;
  return view;
}

void FidelityAccumulator::AddBaseline(const teacher::TeacherRender& b,
                                      const teacher::TeacherRender& t) {
  base_psnr_ += Psnr(b.rgb, t.rgb);
  base_iou_ += MaskIou(b.mask, t.mask);
  base_miou_ += FaceHairMiou(b.seg, t.seg);
  ++baseline_views_;
}

void FidelityAccumulator::AddSwap(const model::HeadView& v, const model::HeadView& swapped) {
  const int channels = v.rgb.channels;
  for (size_t i = 0; i < v.seg.data.size(); ++i) {
    double diff = 0;
    for (int c = 0; c < channels; ++c)
      diff += std::abs(swapped.rgb.data[i * channels + c] - v.rgb.data[i * channels + c]);
    diff /= channels;
    const uint8_t a = v.seg.data[i], b = swapped.seg.data[i];
    if (a == 2 || b == 2) swap_hair_sum_ += diff, swap_hair_px_ += 1;
    if (a == 1 && b == 1) swap_face_sum_ += diff, swap_face_px_ += 1;
  }
  ++swap_views_;
}

Json FidelityAccumulator::Results() const {
  const double n = std::max(views_, 1);
  Json r = {{"psnr", psnr_ / n},
            {"ssim", ssim_ / n},
            {"mask_iou", iou_ / n},
            {"seg_miou_face_hair", miou_ / n}};
  // Share of the squared error and PSNR within each region of the teacher's segmentation.
  const double total_se = region_se_[0] + region_se_[1] + region_se_[2];
  const long total_px = region_px_[0] + region_px_[1] + region_px_[2];
  const char* region_names[3] = {"background", "face", "hair"};
  for (int k = 0; k < 3; ++k) {
    const std::string name = region_names[k];
    r["error_share_" + name] = total_se > 0 ? region_se_[k] / total_se : 0.0;
    const double mse = region_px_[k] ? region_se_[k] / (3.0 * region_px_[k]) : 0.0;
    r["psnr_" + name] = mse > 0 ? 10.0 * std::log10(1.0 / mse) : 0.0;
    r["pixel_share_" + name] = static_cast<double>(region_px_[k]) / total_px;
  }
  // Colour error of each region's mean against the spread of the teacher's means (the error of
  // always drawing the average colour), and the correlation of the hair's brightness and area.
  for (int label : {1, 2}) {
    const auto& ct = colour_teacher_[label];
    const auto& cs = colour_student_[label];
    const std::string name = label == 1 ? "face" : "hair";
    if (ct.empty()) continue;
    std::vector<double> average(ct[0].size(), 0.0);
    for (const auto& c : ct)
      for (size_t k = 0; k < c.size(); ++k) average[k] += c[k] / ct.size();
    double error = 0, spread = 0;
    std::vector<double> luma_t, luma_s;
    for (size_t i = 0; i < ct.size(); ++i) {
      error += Distance(cs[i], ct[i]) / ct.size();
      spread += Distance(average, ct[i]) / ct.size();
      luma_t.push_back(Luma(ct[i]));
      luma_s.push_back(Luma(cs[i]));
    }
    r[name + "_colour_error"] = error;
    r[name + "_colour_spread"] = spread;
    r[name + "_luma_corr"] = CorrelationOrNull(luma_t, luma_s);
  }
  r["hair_area_corr"] = CorrelationOrNull(hair_area_teacher_, hair_area_student_);
  r["mask_spill_share"] = spill_ / n;
  r["mask_spill_hair_share"] = spill_hair_ / n;  // spill the student calls hair
  r["mask_miss_share"] = miss_ / n;
  if (mesh_views_ > 0) {
    r["mesh_spill_share"] = mesh_spill_ / mesh_views_;
    r["mesh_spill_hair_share"] = mesh_spill_hair_ / mesh_views_;
  }
  r["mask_shift_x_px"] = shift_x_ / n;
  r["mask_shift_y_px"] = shift_y_ / n;
  if (baseline_views_ > 0) {
    r["psnr_baseline"] = base_psnr_ / baseline_views_;
    r["mask_iou_baseline"] = base_iou_ / baseline_views_;
    r["seg_miou_face_hair_baseline"] = base_miou_ / baseline_views_;
  }
  if (swap_views_ > 0) {
    r["swap_hair_change"] = swap_hair_sum_ / std::max(swap_hair_px_, 1.0);
    r["swap_face_change"] = swap_face_sum_ / std::max(swap_face_px_, 1.0);
  }
  return r;
}

FidelityEvaluation::FidelityEvaluation(const FidelitySet& set) : set_(set) {
  std::mt19937_64 rng(kCameraSeed);
  const PoseSamplerOptions poses;
  const int res = set_.resolution;
  for (size_t i = 0; i < set_.seeds.size(); ++i) {
    std::vector<Pose> drawn;
    for (int k = 0; k < set_.cameras; ++k) drawn.push_back(SamplePose(poses, rng));
    poses_.push_back(drawn);
    const teacher::ProceduralTeacher teacher(LatentFromSeed(set_.seeds[i]));
    std::vector<teacher::TeacherRender> renders;
    for (const Camera& cam : CamerasOf(i)) renders.push_back(teacher.Render(cam, res, res));
    teacher_.push_back(std::move(renders));
  }
  if (set_.baseline_subjects <= 0) return;
  // Baseline: the mean teacher image of other subjects at each view (the best a model that
  // ignores z can do in L2), its mask and its majority label.
  std::vector<std::unique_ptr<teacher::ProceduralTeacher>> others;
  for (int i = 0; i < set_.baseline_subjects; ++i) {
    others.push_back(std::make_unique<teacher::ProceduralTeacher>(
        LatentFromSeed(kBaselineSeed + static_cast<uint32_t>(i))));
  }
  for (size_t i = 0; i < set_.seeds.size(); ++i) {
    std::vector<teacher::TeacherRender> means;
    for (const Camera& cam : CamerasOf(i)) {
      std::vector<teacher::TeacherRender> renders;
      for (const auto& t : others) renders.push_back(t->Render(cam, res, res));
      means.push_back(MeanRender(renders));
    }
    baseline_.push_back(std::move(means));
  }
}

std::vector<Camera> FidelityEvaluation::CamerasOf(size_t subject) const {
  std::vector<Camera> cams;
  for (const Pose& p : poses_[subject]) cams.push_back(OrbitCamera(p.yaw_deg, p.pitch_deg));
  return cams;
}

Json FidelityEvaluation::Evaluate(model::HeadRenderer& renderer, std::vector<Image>* grid,
                                  std::vector<Json>* per_view) const {
  torch::NoGradGuard no_grad;
  const int res = set_.resolution;
  const int64_t subjects = static_cast<int64_t>(set_.seeds.size());
  auto [w_hair, w_face] = renderer.MapSeeds(set_.seeds, 1.0);
  FidelityAccumulator acc;
  Progress progress("fidelity", subjects);
  for (int64_t i = 0; i < subjects; ++i) {
    const std::vector<Camera> cams = CamerasOf(i);
    const torch::Tensor wf = w_face.narrow(0, i, 1);
    const auto out = renderer.Synthesize(w_hair.narrow(0, i, 1), wf, 1.0);
    const auto views = renderer.RenderViews(out, 0, cams, res, false);
    const auto mesh = MeshLabels(renderer, out, cams, res);
    std::vector<model::HeadView> swapped;
    if (subjects >= 2) {  // subject i with subject i-1's hair
      const auto swap_out =
          renderer.Synthesize(w_hair.narrow(0, (i + subjects - 1) % subjects, 1), wf, 1.0);
      swapped = renderer.RenderViews(swap_out, 0, cams, res, false);
    }
    for (size_t c = 0; c < cams.size(); ++c) {
      Json view = acc.Add(views[c], mesh[c], teacher_[i][c]);
      if (per_view) {
        view["seed"] = set_.seeds[i];
        view["camera"] = c;
        view["yaw_deg"] = poses_[i][c].yaw_deg;
        view["pitch_deg"] = poses_[i][c].pitch_deg;
        per_view->push_back(std::move(view));
      }
      if (!baseline_.empty()) acc.AddBaseline(baseline_[i][c], teacher_[i][c]);
      if (!swapped.empty()) acc.AddSwap(views[c], swapped[c]);
    }
    if (grid && i < 8 && !cams.empty()) AddGridRow(views[0], teacher_[i][0], grid);
    progress.Step();
  }
  progress.Finish();
  return acc.Results();
}

}  // namespace gh::eval
