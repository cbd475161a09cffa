#include "model/train.h"

#include <omp.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/rng.h"
#include "base/runrecord.h"
#include "base/stop_signal.h"
#include "base/test_fault.h"
#include "base/torch_device.h"
#include "geom/pca.h"
#include "model/data.h"
#include "model/distributed.h"
#include "model/losses.h"
#include "model/run_files.h"
#include "model/snapshot_io.h"
#include "teacher/dataset.h"
#include "teacher/teacher.h"

namespace gh::model {

namespace F = torch::nn::functional;
using torch::indexing::Slice;

constexpr const char* kSnapshotFormat = "3dgh.snapshot";
constexpr int kSnapshotVersion = 1;

// The fields of TrainOptions in two halves (nlohmann's PASTE takes at most 63 arguments); to_json
// and from_json both read these lists, so a new field is added in one place.
#define GH_TRAIN_OPTION_FIELDS_A                                                                   \
  data, templates, pca, out, profile, deviations, resume, device, threads, seed, w_dim,            \
      mapping_layers, mapping_lr_mult, texture_res, g_channel_base, g_channel_max, use_noise,      \
      texture_bias, attention_tokens, attention_heads, face_offset_clamp_mm, hair_offset_clamp_mm, \
      scale_cap_mm, scale_init_mm, scale_init_normal_ratio, image_res, d_channel_base,             \
      d_channel_max, d_cmap_dim, d_mapping_layers, mbstd_group, batch, total_kimg, g_lr
#define GH_TRAIN_OPTION_FIELDS_B                                                                 \
  d_lr, adam_beta1, adam_beta2, r1_gamma, r1_interval, ema_kimg, ema_rampup, blur_init_sigma,    \
      blur_fade_kimg, gpc_prob, gpc_ramp_kimg, face_drop_prob, adversarial, lambda_adv,          \
      lambda_rgb, lambda_mask, lambda_seg, lambda_seg_mesh, lambda_pos, lambda_scale, lambda_uv, \
      scale_min_mm, scale_max_mm, kimg_per_tick, snapshot_ticks, grid_seeds, grid_yaws,          \
      eval_seeds, eval_cameras, baseline_subjects, loader_threads, prefetch_batches, data_cache_mb

void to_json(Json& nlohmann_json_j, const TrainOptions& nlohmann_json_t) {
  NLOHMANN_JSON_EXPAND(NLOHMANN_JSON_PASTE(NLOHMANN_JSON_TO, GH_TRAIN_OPTION_FIELDS_A))
  NLOHMANN_JSON_EXPAND(NLOHMANN_JSON_PASTE(NLOHMANN_JSON_TO, GH_TRAIN_OPTION_FIELDS_B))
}

void from_json(const Json& nlohmann_json_j, TrainOptions& nlohmann_json_t) {
  const TrainOptions nlohmann_json_default_obj;
  NLOHMANN_JSON_EXPAND(
      NLOHMANN_JSON_PASTE(NLOHMANN_JSON_FROM_WITH_DEFAULT, GH_TRAIN_OPTION_FIELDS_A))
  NLOHMANN_JSON_EXPAND(
      NLOHMANN_JSON_PASTE(NLOHMANN_JSON_FROM_WITH_DEFAULT, GH_TRAIN_OPTION_FIELDS_B))
}

void TrainOptions::Check() const {
  const Json all = *this;
  for (const auto& [key, value] : all.items()) {  // no option may be inf or nan
    GH_CHECK_OPTION(!value.is_number_float() || std::isfinite(value.get<double>()), key,
                    "must be a finite number");
  }
  GH_CHECK_OPTION(!data.empty(), "data", "is required (a dataset folder from make-dataset)");
  GH_CHECK_OPTION(!templates.empty(), "templates", "is required (make-dataset templates)");
  GH_CHECK_OPTION(!pca.empty(), "pca", "is required (build-pca output folder)");
  GH_CHECK_OPTION(!out.empty(), "out", "is required (the run folder)");
  GH_CHECK_OPTION(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0, "device",
                  "must be cpu, cuda or cuda:N");
  GH_CHECK_OPTION(threads >= 1, "threads", "must be at least 1");
  GH_CHECK_OPTION(seed >= 0, "seed", "must be non-negative");
  GH_CHECK_OPTION(w_dim >= 8, "w_dim", "must be at least 8");
  GH_CHECK_OPTION(mapping_layers >= 1, "mapping_layers", "must be at least 1");
  GH_CHECK_OPTION(mapping_lr_mult > 0.0 && mapping_lr_mult <= 10.0, "mapping_lr_mult",
                  "must be in (0, 10]");
  auto pow2 = [](int v) { return v >= 4 && (v & (v - 1)) == 0; };
  GH_CHECK_OPTION(pow2(texture_res), "texture_res", "must be a power of two >= 4");
  GH_CHECK_OPTION(pow2(image_res) && image_res >= 8, "image_res", "must be a power of two >= 8");
  GH_CHECK_OPTION(g_channel_base >= 4 && g_channel_max >= 1, "g_channel_base",
                  "and g_channel_max must be positive");
  GH_CHECK_OPTION(d_channel_base >= 4 && d_channel_max >= 1, "d_channel_base",
                  "and d_channel_max must be positive");
  GH_CHECK_OPTION(attention_tokens >= 1 && w_dim % attention_tokens == 0, "attention_tokens",
                  "must divide w_dim");
  GH_CHECK_OPTION(attention_heads >= 1, "attention_heads", "must be at least 1");
  for (int res = 4; res <= texture_res; res *= 2) {
    GH_CHECK_OPTION(std::min(g_channel_base / res, g_channel_max) % attention_heads == 0,
                    "attention_heads", "must divide the synthesis channels at every resolution");
  }
  GH_CHECK_OPTION(face_offset_clamp_mm > 0 && hair_offset_clamp_mm > 0, "face_offset_clamp_mm",
                  "and hair_offset_clamp_mm must be positive");
  GH_CHECK_OPTION(scale_cap_mm > 0, "scale_cap_mm", "must be positive");
  GH_CHECK_OPTION(scale_init_mm >= 0 && scale_init_mm < scale_cap_mm, "scale_init_mm",
                  "must lie in [0, scale_cap_mm)");
  GH_CHECK_OPTION(scale_init_normal_ratio > 0 && scale_init_normal_ratio <= 1,
                  "scale_init_normal_ratio", "must lie in (0, 1]");
  GH_CHECK_OPTION(d_cmap_dim >= 1 && d_mapping_layers >= 1, "d_cmap_dim",
                  "and d_mapping_layers must be positive");
  GH_CHECK_OPTION(mbstd_group >= 1, "mbstd_group", "must be at least 1");
  GH_CHECK_OPTION(batch >= 1, "batch", "must be at least 1");
  // Finite and in a sane range: inf or 1e30 would run no step, or train on NaN losses.
  GH_CHECK_OPTION(total_kimg > 0 && total_kimg <= 1e6, "total_kimg", "must lie in (0, 1e6]");
  GH_CHECK_OPTION(g_lr > 0 && g_lr <= 1 && d_lr > 0 && d_lr <= 1, "g_lr",
                  "and d_lr must lie in (0, 1]");
  GH_CHECK_OPTION(std::isfinite(ema_kimg) && ema_kimg <= 1e6, "ema_kimg", "must be finite");
  GH_CHECK_OPTION(std::isfinite(mapping_lr_mult) && mapping_lr_mult > 0 && mapping_lr_mult <= 1e3,
                  "mapping_lr_mult", "must lie in (0, 1000]");
  GH_CHECK_OPTION(adam_beta1 >= 0 && adam_beta1 < 1 && adam_beta2 > 0 && adam_beta2 < 1,
                  "adam_beta1", "and adam_beta2 must lie in [0, 1)");
  GH_CHECK_OPTION(r1_gamma >= 0 && r1_gamma <= 1e6, "r1_gamma", "must lie in [0, 1e6]");
  GH_CHECK_OPTION(r1_interval >= 1, "r1_interval", "must be at least 1");
  GH_CHECK_OPTION(ema_rampup >= 0 && std::isfinite(ema_rampup), "ema_rampup",
                  "must be finite and non-negative");
  GH_CHECK_OPTION(blur_init_sigma >= 0 && blur_init_sigma <= 1e3 && blur_fade_kimg >= 0 &&
                      std::isfinite(blur_fade_kimg),
                  "blur_init_sigma", "and blur_fade_kimg must be finite and non-negative");
  GH_CHECK_OPTION(gpc_prob >= 0 && gpc_prob <= 1, "gpc_prob", "must lie in [0, 1]");
  GH_CHECK_OPTION(gpc_ramp_kimg >= 0 && std::isfinite(gpc_ramp_kimg), "gpc_ramp_kimg",
                  "must be finite and non-negative");
  GH_CHECK_OPTION(face_drop_prob >= 0 && face_drop_prob < 1, "face_drop_prob",
                  "must lie in [0, 1)");
  for (double l : {lambda_adv, lambda_rgb, lambda_mask, lambda_seg, lambda_seg_mesh, lambda_pos,
                   lambda_scale, lambda_uv}) {
    GH_CHECK_OPTION(l >= 0 && l <= 1e6, "lambda_*", "loss weights must lie in [0, 1e6]");
  }
  GH_CHECK_OPTION(scale_min_mm > 0 && scale_max_mm > scale_min_mm && scale_max_mm <= 1e4,
                  "scale_max_mm", "must exceed scale_min_mm > 0 (and be at most 1e4)");
  GH_CHECK_OPTION(kimg_per_tick > 0 && kimg_per_tick <= 1e6, "kimg_per_tick",
                  "must lie in (0, 1e6]");
  GH_CHECK_OPTION(snapshot_ticks >= 1, "snapshot_ticks", "must be at least 1");
  GH_CHECK_OPTION(grid_yaws >= 1, "grid_yaws", "must be at least 1");
  GH_CHECK_OPTION(eval_cameras >= 0 && baseline_subjects >= 1, "eval_cameras",
                  "must be >= 0 and baseline_subjects >= 1");
  GH_CHECK_OPTION(loader_threads >= 1 && prefetch_batches >= 1, "loader_threads",
                  "and prefetch_batches must be at least 1");
  GH_CHECK_OPTION(std::isfinite(data_cache_mb) && data_cache_mb >= 0, "data_cache_mb",
                  "must be a finite number of MB >= 0");
  ParseSeedList(grid_seeds, "grid_seeds");
  if (!eval_seeds.empty()) ParseSeedList(eval_seeds, "eval_seeds");
}

GeneratorConfig GeneratorConfigFromOptions(const TrainOptions& o) {
  GeneratorConfig c;
  c.w_dim = o.w_dim;
  c.mapping_layers = o.mapping_layers;
  c.mapping_lr_mult = o.mapping_lr_mult;
  c.texture_res = o.texture_res;
  c.channel_base = o.g_channel_base;
  c.channel_max = o.g_channel_max;
  c.use_noise = o.use_noise;
  c.texture_bias = o.texture_bias;
  c.attention_tokens = o.attention_tokens;
  c.attention_heads = o.attention_heads;
  c.face_offset_clamp_mm = o.face_offset_clamp_mm;
  c.hair_offset_clamp_mm = o.hair_offset_clamp_mm;
  c.scale_cap_mm = o.scale_cap_mm;
  c.scale_init_mm = o.scale_init_mm;
  c.scale_init_normal_ratio = o.scale_init_normal_ratio;
  return c;
}

GeneratorAssets LoadGeneratorAssets(const std::string& templates_dir, const std::string& pca_dir,
                                    int texture_res) {
  RequireDir(templates_dir, "templates folder");
  ReadManifest(fs::path(templates_dir) / "manifest.json", "3dgh.templates", 1, 1);
  const TriMesh face = ReadMesh((fs::path(templates_dir) / "face.obj").string());
  const TriMesh hair = ReadMesh((fs::path(templates_dir) / "hair.obj").string());
  RequireDir(pca_dir, "hair PCA folder");
  const HairBasis basis = HairBasisFromPca(ReadHairPca(pca_dir));
  return BuildGeneratorAssets(face, hair, basis, texture_res, templates_dir + " with " + pca_dir);
}

torch::Tensor LatentsFromSeeds(const std::vector<uint32_t>& seeds) {
  auto z = torch::empty({static_cast<int64_t>(seeds.size()), kLatentDim}, torch::kFloat);
  for (size_t i = 0; i < seeds.size(); ++i) {
    const auto v = LatentFromSeed(seeds[i]);
    for (int k = 0; k < kLatentDim; ++k) z[i][k] = static_cast<float>(v[k]);
  }
  return z;
}

namespace {

torch::Tensor LabelTensor(const Camera& camera) {
  const CameraLabel label = ToLabel(camera);
  return torch::from_blob(const_cast<float*>(label.data()), {25}, torch::kFloat).clone();
}

// Random-number streams of step s: a pure function of (seed, s).
void SeedStep(int seed, long step) {
  torch::manual_seed(static_cast<uint64_t>(seed) * 0x9E3779B97F4A7C15ull +
                     static_cast<uint64_t>(step) * 0x2545F4914F6CDD1Dull + 1);
}

void SetRequiresGrad(torch::nn::Module& m, bool on) {
  for (auto& p : m.parameters()) p.set_requires_grad(on);
}

void CopyWeights(torch::nn::Module& dst, const torch::nn::Module& src) {
  torch::NoGradGuard no_grad;
  auto src_params = src.named_parameters();
  for (auto& p : dst.named_parameters()) p.value().copy_(src_params[p.key()]);
  auto src_buffers = src.named_buffers();
  for (auto& b : dst.named_buffers()) b.value().copy_(src_buffers[b.key()]);
}

void EmaUpdate(torch::nn::Module& ema, const torch::nn::Module& g, double beta) {
  torch::NoGradGuard no_grad;
  auto g_params = g.named_parameters();
  for (auto& p : ema.named_parameters()) p.value().lerp_(g_params[p.key()], 1.0 - beta);
  auto g_buffers = g.named_buffers();
  for (auto& b : ema.named_buffers()) b.value().copy_(g_buffers[b.key()]);
}

// Images in [-1, 1] for the discriminator: RGB and mask (PanoHead's dual discrimination).
torch::Tensor DInput(const torch::Tensor& rgb, const torch::Tensor& mask) {
  return torch::cat({rgb * 2.0 - 1.0, mask * 2.0 - 1.0}, 1);
}

Image ToImage(const torch::Tensor& chw) {
  auto hwc =
      chw.detach().to(torch::kCPU, torch::kFloat).clamp(0.0, 1.0).permute({1, 2, 0}).contiguous();
  Image img(static_cast<int>(hwc.size(1)), static_cast<int>(hwc.size(0)),
            static_cast<int>(hwc.size(2)));
  std::memcpy(img.data.data(), hwc.data_ptr<float>(), img.data.size() * sizeof(float));
  if (img.channels == 1) {
    Image rgb(img.width, img.height, 3);
    for (size_t i = 0; i < img.data.size(); ++i) {
      for (int c = 0; c < 3; ++c) rgb.data[i * 3 + c] = img.data[i];
    }
    return rgb;
  }
  return img;
}

Image SegToImage(const torch::Tensor& labels_hw) {
  auto l = labels_hw.detach().to(torch::kCPU, torch::kByte).contiguous();
  LabelImage seg(static_cast<int>(l.size(1)), static_cast<int>(l.size(0)));
  std::memcpy(seg.data.data(), l.data_ptr<uint8_t>(), seg.data.size());
  return ColorizeSegmentation(seg);
}

// Held-out subjects and cameras rendered by the teacher, with the per-camera mean baseline.
struct EvalSet {
  torch::Tensor z;                              // [S,512]
  torch::Tensor labels;                         // [C,25]
  torch::Tensor rgb, mask, seg;                 // [S*C,...] targets, subject-major
  torch::Tensor base_rgb, base_mask, base_seg;  // [C,...] per-camera mean of other subjects
  int subjects = 0, cameras = 0;
};

EvalSet MakeEvalSet(const TrainOptions& o) {
  EvalSet e;
  const auto seeds = ParseSeedList(o.eval_seeds, "eval_seeds");
  e.subjects = static_cast<int>(seeds.size());
  e.cameras = o.eval_cameras;
  const int r = o.image_res;
  std::mt19937_64 pose_rng(987654321);  // held-out cameras: a fixed draw of the pose sampler
  std::vector<Camera> cameras;
  std::vector<torch::Tensor> labels;
  for (int c = 0; c < e.cameras; ++c) {
    const Pose pose = SamplePose(PoseSamplerOptions{}, pose_rng);
    cameras.push_back(OrbitCamera(pose.yaw_deg, pose.pitch_deg));
    labels.push_back(LabelTensor(cameras.back()));
  }
  e.labels = torch::stack(labels);
  auto render = [&](uint32_t seed, std::vector<torch::Tensor>* rgb,
                    std::vector<torch::Tensor>* mask, std::vector<torch::Tensor>* seg) {
    const ProceduralTeacher teacher(LatentFromSeed(seed));
    for (const Camera& cam : cameras) {
      const TeacherRender t = teacher.Render(cam, r, r);
      rgb->push_back(
          torch::from_blob(const_cast<float*>(t.rgb.data.data()), {r, r, 3}, torch::kFloat)
              .permute({2, 0, 1})
              .clone());
      mask->push_back(
          torch::from_blob(const_cast<uint8_t*>(t.mask.data.data()), {1, r, r}, torch::kUInt8)
              .to(torch::kFloat) /
          255.0);
      seg->push_back(
          torch::from_blob(const_cast<uint8_t*>(t.seg.data.data()), {r, r}, torch::kUInt8)
              .to(torch::kLong));
    }
  };
  std::vector<torch::Tensor> rgb, mask, seg;
  e.z = LatentsFromSeeds(seeds);
  for (uint32_t s : seeds) render(s, &rgb, &mask, &seg);
  e.rgb = torch::stack(rgb);
  e.mask = torch::stack(mask);
  e.seg = torch::stack(seg);
  // Baseline: the mean teacher image of other subjects at each camera (the best a model that
  // ignores z can do in L2), its mask and its majority label.
  std::vector<torch::Tensor> brgb, bmask, bseg;
  for (int i = 0; i < o.baseline_subjects; ++i) {
    render(2000000u + static_cast<uint32_t>(i), &brgb, &bmask, &bseg);
  }
  auto stack_cam = [&](std::vector<torch::Tensor>& v) {
    auto t = torch::stack(v);
    std::vector<int64_t> shape = {o.baseline_subjects, e.cameras};
    for (int64_t d = 1; d < t.dim(); ++d) shape.push_back(t.size(d));
    return t.view(shape);
  };
  e.base_rgb = stack_cam(brgb).mean(0);
  e.base_mask = stack_cam(bmask).mean(0);
  e.base_seg = F::one_hot(stack_cam(bseg), 3).to(torch::kFloat).mean(0).argmax(-1);
  return e;
}

// Renders the EMA generator for every (subject, camera) pair of the eval set.
RenderedBatch RenderEval(Generator& g, const torch::Tensor& w_hair, const torch::Tensor& w_face,
                         const EvalSet& e, int res, torch::Device device) {
  const int64_t n = static_cast<int64_t>(e.subjects) * e.cameras;
  auto wh = w_hair.repeat_interleave(e.cameras, 0);
  auto wf = w_face.repeat_interleave(e.cameras, 0);
  auto labels = e.labels.repeat({e.subjects, 1}).to(device);
  auto [wfc, k] = SplitCameraLabels(labels);
  SynthesisControl control;
  control.noise_mode = NoiseMode::kConst;
  std::vector<RenderedBatch> parts;
  const int64_t chunk = 16;
  RenderedBatch all;
  std::vector<torch::Tensor> rgb, mask, seg;
  for (int64_t s = 0; s < n; s += chunk) {
    const int64_t m = std::min(chunk, n - s);
    auto out = g->Synthesize(wh.narrow(0, s, m), wf.narrow(0, s, m), control);
    auto r = RenderGenerated(g, out, wfc.narrow(0, s, m), k.narrow(0, s, m), res, false);
    rgb.push_back(r.rgb.cpu());
    mask.push_back(r.mask.cpu());
    seg.push_back(r.seg.cpu());
  }
  all.rgb = torch::cat(rgb);
  all.mask = torch::cat(mask);
  all.seg = torch::cat(seg);
  return all;
}

Json EvaluateFidelity(Generator& g, const EvalSet& e, const TrainOptions& o, torch::Device device) {
  torch::NoGradGuard no_grad;
  g->eval();
  auto front = LabelTensor(OrbitCamera(0.0, 0.0)).unsqueeze(0).expand({e.subjects, 25}).to(device);
  auto [w_hair, w_face] = g->Map(e.z.to(device), front);
  auto r = RenderEval(g, w_hair, w_face, e, o.image_res, device);
  auto gen_seg = r.seg.argmax(1);
  auto base_rgb = e.base_rgb.repeat({e.subjects, 1, 1, 1});
  auto base_mask = e.base_mask.repeat({e.subjects, 1, 1, 1});
  auto base_seg = e.base_seg.repeat({e.subjects, 1, 1});
  Json m;
  m["psnr"] = Psnr(r.rgb, e.rgb).mean().item<double>();
  m["psnr_baseline"] = Psnr(base_rgb, e.rgb).mean().item<double>();
  m["mask_iou"] = MaskIou(r.mask > 0.5, e.mask > 0.5).mean().item<double>();
  m["mask_iou_baseline"] = MaskIou(base_mask > 0.5, e.mask > 0.5).mean().item<double>();
  m["seg_miou"] = SegMiou(gen_seg, e.seg).mean().item<double>();
  m["seg_miou_baseline"] = SegMiou(base_seg, e.seg).mean().item<double>();
  // Hair swap: w_hair of the next subject, w_face kept. Mean |RGB change| inside the hair (of
  // either render) and inside the face (of both renders).
  if (e.subjects >= 2) {
    auto swapped = RenderEval(g, w_hair.roll(1, 0), w_face, e, o.image_res, device);
    auto swap_seg = swapped.seg.argmax(1);
    auto diff = (swapped.rgb - r.rgb).abs().mean(1);  // [N,H,W]
    auto hair = ((gen_seg == 2) | (swap_seg == 2)).to(torch::kFloat);
    auto face = ((gen_seg == 1) & (swap_seg == 1)).to(torch::kFloat);
    m["swap_hair_change"] = ((diff * hair).sum() / hair.sum().clamp_min(1.0)).item<double>();
    m["swap_face_change"] = ((diff * face).sum() / face.sum().clamp_min(1.0)).item<double>();
  }
  m["eval_subjects"] = e.subjects;
  m["eval_cameras"] = e.cameras;
  return m;
}

void WriteFakesGrid(Generator& g, const TrainOptions& o, const fs::path& path,
                    torch::Device device) {
  torch::NoGradGuard no_grad;
  g->eval();
  const auto seeds = ParseSeedList(o.grid_seeds, "grid_seeds");
  auto z = LatentsFromSeeds(seeds).to(device);
  const int64_t s = z.size(0);
  auto front = LabelTensor(OrbitCamera(0.0, 0.0)).unsqueeze(0).expand({s, 25}).to(device);
  auto [w_hair, w_face] = g->Map(z, front);
  SynthesisControl control;
  control.noise_mode = NoiseMode::kConst;
  auto out = g->Synthesize(w_hair, w_face, control);
  std::vector<Image> cells;
  std::vector<std::vector<Image>> rgb_rows(s), seg_rows(s);
  for (int y = 0; y < o.grid_yaws; ++y) {
    const double yaw = o.grid_yaws == 1 ? 0.0 : 180.0 * y / (o.grid_yaws - 1);
    auto label = LabelTensor(OrbitCamera(yaw, 0.0)).unsqueeze(0).expand({s, 25}).to(device);
    auto [wfc, k] = SplitCameraLabels(label);
    auto r = RenderGenerated(g, out, wfc, k, o.image_res, false);
    auto seg = r.seg.argmax(1);
    for (int64_t i = 0; i < s; ++i) {
      rgb_rows[i].push_back(ToImage(r.rgb[i]));
      seg_rows[i].push_back(SegToImage(seg[i]));
    }
  }
  for (int64_t i = 0; i < s; ++i) {
    for (auto& c : rgb_rows[i]) cells.push_back(c);
    for (auto& c : seg_rows[i]) cells.push_back(c);
  }
  WriteImage(path.string(), MakeGrid(cells, o.grid_yaws));
}

void WriteRealsGrid(const TrainBatch& b, const fs::path& path) {
  std::vector<Image> cells;
  for (int64_t i = 0; i < b.rgb.size(0); ++i) cells.push_back(ToImage(b.rgb[i]));
  for (int64_t i = 0; i < b.rgb.size(0); ++i) cells.push_back(ToImage(b.mask[i]));
  for (int64_t i = 0; i < b.rgb.size(0); ++i) cells.push_back(SegToImage(b.seg[i]));
  WriteImage(path.string(), MakeGrid(cells, static_cast<int>(b.rgb.size(0))));
}

struct TrainState {
  long step = 0;
  long nimg = 0;
  int tick = 0;
};

void SaveSnapshot(const fs::path& path, Generator& g, Generator& g_ema, Discriminator& d,
                  torch::optim::Adam& g_opt, torch::optim::Adam& d_opt, const TrainState& st,
                  const TrainOptions& o) {
  torch::serialize::OutputArchive archive;
  archive.write("format", torch::IValue(std::string(kSnapshotFormat)));
  archive.write("version", torch::IValue(static_cast<int64_t>(kSnapshotVersion)));
  archive.write("generator_config", torch::IValue(Json(g->config()).dump()));
  archive.write("options", torch::IValue(Json(o).dump()));
  archive.write("step", torch::IValue(static_cast<int64_t>(st.step)));
  archive.write("nimg", torch::IValue(static_cast<int64_t>(st.nimg)));
  archive.write("tick", torch::IValue(static_cast<int64_t>(st.tick)));
  torch::serialize::OutputArchive ga, ea, da, goa, doa;
  g->save(ga);
  g_ema->save(ea);
  d->save(da);
  WriteAdamState(goa, g_opt);
  WriteAdamState(doa, d_opt);
  archive.write("G", ga);
  archive.write("G_ema", ea);
  archive.write("D", da);
  archive.write("G_opt", goa);
  archive.write("D_opt", doa);
  WriteArchiveAtomic(path.string(), archive);
}

// Adam's moment estimates to `device` (a loaded optimizer keeps them where they were read).
void MoveAdamState(torch::optim::Adam& opt, const torch::Device& device) {
  for (auto& entry : opt.state()) {
    auto& state = static_cast<torch::optim::AdamParamState&>(*entry.second);
    state.exp_avg(state.exp_avg().to(device));
    state.exp_avg_sq(state.exp_avg_sq().to(device));
    if (state.max_exp_avg_sq().defined()) state.max_exp_avg_sq(state.max_exp_avg_sq().to(device));
  }
}

torch::serialize::InputArchive OpenSnapshot(const std::string& path) {
  torch::serialize::InputArchive archive = OpenCheckedArchive(path);
  c10::IValue format;
  if (!archive.try_read("format", format) || !format.isString() ||
      format.toStringRef() != kSnapshotFormat) {
    throw InputError(path, "not a 3dgh snapshot (format field missing or different)");
  }
  return archive;
}

GeneratorConfig ReadGeneratorConfig(torch::serialize::InputArchive& archive,
                                    const std::string& path) {
  c10::IValue text;
  if (!archive.try_read("generator_config", text) || !text.isString())
    throw InputError(path, "snapshot has no generator_config");
  GeneratorConfig config;
  try {
    config = Json::parse(text.toStringRef()).get<GeneratorConfig>();
  } catch (const std::exception& e) {
    throw InputError(path, std::string("bad generator_config (") + e.what() + ")");
  }
  ValidateGeneratorConfig(config, path);
  return config;
}

int64_t ReadInt(torch::serialize::InputArchive& archive, const char* key) {
  c10::IValue v;
  if (!archive.try_read(key, v) || !v.isInt()) throw Error(std::string("no integer '") + key + "'");
  return v.toInt();
}

void ResumeFrom(const std::string& latest, Generator& g, Generator& g_ema, Discriminator& d,
                torch::optim::Adam& g_opt, torch::optim::Adam& d_opt, TrainState* st) {
  auto archive = OpenSnapshot(latest);
  const GeneratorConfig stored = ReadGeneratorConfig(archive, latest);
  if (Json(stored) != Json(g->config())) {
    throw InputError(latest, "snapshot architecture or assets differ from these options");
  }
  try {
    torch::serialize::InputArchive ga, ea, da, goa, doa;
    archive.read("G", ga);
    archive.read("G_ema", ea);
    archive.read("D", da);
    archive.read("G_opt", goa);
    archive.read("D_opt", doa);
    g->load(ga);
    g_ema->load(ea);
    d->load(da);
    if (!ReadAdamState(goa, g_opt, latest)) g_opt.load(goa);  // older LibTorch-format state
    if (!ReadAdamState(doa, d_opt, latest)) d_opt.load(doa);
    st->step = ReadInt(archive, "step");
    st->nimg = ReadInt(archive, "nimg");
    st->tick = static_cast<int>(ReadInt(archive, "tick"));
  } catch (const c10::Error& e) {
    throw InputError(latest, "corrupt snapshot (" + OneLine(e) + ")");
  } catch (const InputError&) {
    throw;
  } catch (const Error& e) {
    throw InputError(latest, std::string("corrupt snapshot (") + e.what() + ")");
  }
  ValidateLoadedGenerator(*g_ema, latest);
  if (!AllFinite(*g) || !AllFinite(*d) || st->step < 0 || st->nimg < 0) {
    throw InputError(latest, "corrupt snapshot: NaN or infinite weights, or a negative step");
  }
}

// A run whose losses or weights stop being finite ends here, before it writes anything of the
// broken state: the last snapshot on disk stays the newest.
[[noreturn]] void Diverged(long step, const std::string& what, const std::string& last_snapshot) {
  throw Error("training diverged at step " + std::to_string(step) + ": " + what +
              " is not finite; nothing of this state was written, the newest snapshot is " +
              (last_snapshot.empty() ? std::string("none") : last_snapshot) +
              " (lower --g-lr / --d-lr, then --resume)");
}

}  // namespace

std::map<std::string, torch::Tensor> GeneratorTerms(
    const GeneratorOutput& gen, const RenderedBatch& r, const torch::Tensor& real_rgb,
    const torch::Tensor& real_mask, const torch::Tensor& real_seg, const TrainOptions& o) {
  std::map<std::string, torch::Tensor> terms;
  terms["rgb"] = (r.rgb - real_rgb).abs().mean();
  terms["mask"] = (r.mask - real_mask).abs().mean();
  terms["seg"] = SegCrossEntropy(r.seg, real_seg);
  if (r.mesh_labels.defined()) {
    terms["seg_mesh"] = (r.mesh_labels - real_seg.to(torch::kFloat)).abs().mean();
  }
  terms["pos"] = 0.5 * (OffsetNormMm(gen.face.offsets) + OffsetNormMm(gen.hair.offsets));
  terms["scale"] = 0.5 * (ScaleRangePenalty(gen.face.scales, o.scale_min_mm, o.scale_max_mm) +
                          ScaleRangePenalty(gen.hair.scales, o.scale_min_mm, o.scale_max_mm));
  terms["uv"] = UvTotalVariation(r.uv, r.mask, r.seg);
  return terms;
}

std::map<std::string, double> GeneratorTermWeights(const TrainOptions& o) {
  return {{"adv", o.lambda_adv},           {"rgb", o.lambda_rgb},
          {"mask", o.lambda_mask},         {"seg", o.lambda_seg},
          {"seg_mesh", o.lambda_seg_mesh}, {"pos", o.lambda_pos},
          {"scale", o.lambda_scale},       {"uv", o.lambda_uv}};
}

HairBasis HairBasisFromPca(const HairPca& pca) {
  torch::NoGradGuard no_grad;
  const HairPcaModel model(pca);
  const int k = model.NumComponents();
  auto zero = torch::zeros({1, k});
  HairBasis basis;
  basis.mean = model.Vertices(zero)[0].to(torch::kFloat).contiguous();
  // The model is linear in theta: unit coefficient vectors give the blend shapes sigma X_k.
  basis.basis =
      (model.Vertices(torch::eye(k)).to(torch::kFloat) - basis.mean.unsqueeze(0)).contiguous();
  // theta_n has variance lambda_n, so f_geom outputs theta in units of its standard deviation
  // (padding components with no data get scale 0 and stay unused).
  basis.theta_scale = model.Variances().to(torch::kFloat).clamp_min(0.0).sqrt();
  basis.faces = model.Faces().to(torch::kLong);
  return basis;
}

std::string FindTrainProfile(const std::string& name) {
  GH_CHECK_OPTION(!name.empty(), "profile", "is empty");
  if (fs::is_regular_file(name)) return name;
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("GH_CONFIG_DIR")) dirs.push_back(env);
  auto add_ancestors = [&](fs::path p) {
    for (; !p.empty(); p = p.parent_path()) {
      dirs.push_back(p / "configs");
      dirs.push_back(p / "share" / "3dgh" / "configs");
      if (p == p.parent_path()) break;
    }
  };
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) add_ancestors(exe.parent_path());
  add_ancestors(fs::current_path());
  for (const auto& d : dirs) {
    const fs::path candidate = d / "train" / (name + ".json");
    if (fs::is_regular_file(candidate)) return candidate.string();
  }
  throw OptionError("profile", "'" + name + "' not found: no train/" + name +
                                   ".json under $GH_CONFIG_DIR or a configs/ folder above the "
                                   "executable or the working directory (quick, cpu, paper ship "
                                   "in configs/train/)");
}

std::string FindLatestSnapshot(const std::string& dir) {
  if (!fs::is_directory(dir)) return "";
  const std::regex pattern(R"(network-snapshot-(\d+)\.pt)");
  std::string best;
  long best_kimg = -1;
  for (const auto& entry : fs::directory_iterator(dir)) {
    std::smatch match;
    const std::string name = entry.path().filename().string();
    if (std::regex_match(name, match, pattern)) {
      const long kimg = std::stol(match[1]);
      if (kimg > best_kimg) {
        best_kimg = kimg;
        best = entry.path().string();
      }
    }
  }
  return best;
}

namespace {

// Whether any process got a stop signal (one allreduce of a flag per step when data parallel).
bool AnyProcessStopping(DataParallel& dp) {
  if (!dp.active()) return StopSignal() != 0;
  std::vector<torch::Tensor> flag = {torch::full({1}, StopSignal() != 0 ? 1.0 : 0.0)};
  dp.AverageTensors(flag);
  return flag[0].item<double>() > 0.0;
}

}  // namespace

Generator LoadGenerator(const std::string& snapshot_path, const torch::Device& device) {
  auto archive = OpenSnapshot(snapshot_path);
  Generator g(ReadGeneratorConfig(archive, snapshot_path));
  try {
    torch::serialize::InputArchive sub;
    archive.read("G_ema", sub);
    g->load(sub);
  } catch (const c10::Error& e) {
    throw InputError(snapshot_path, "corrupt snapshot (" + OneLine(e) + ")");
  }
  ValidateLoadedGenerator(*g, snapshot_path);
  g->to(device);
  g->eval();
  return g;
}

TrainSummary RunTrain(const TrainOptions& o) {
  return RunTrain(o, DistributedEnvFromEnvironment());
}

TrainSummary RunTrain(const TrainOptions& o, const DistributedEnv& env) {
  o.Check();
  GH_CHECK_OPTION(
      o.batch % env.world_size == 0, "batch",
      "must be a multiple of the number of processes (" + std::to_string(env.world_size) + ")");
  Timer timer;
  // Only rank 0 talks and writes files; the other processes train their share silently.
  const bool main_rank = env.rank == 0;
  const StopSignalScope stop_signals;  // SIGTERM / SIGUSR1 / Ctrl-C: snapshot and stop
  if (env.world_size > 1) {
    // One line per process, before the others fall silent: who trains which slice.
    const int local = o.batch / env.world_size;
    LogInfo("rank %d of %d (local rank %d, host %s): images [%d, %d) of every batch of %d",
            env.rank, env.world_size, env.local_rank, HostName().c_str(), env.rank * local,
            (env.rank + 1) * local, o.batch);
  }
  if (!main_rank) SetQuiet(true);
  LogHeading("train");
  // Data parallel on GPUs: process r of a node uses its own device (LOCAL_RANK) unless told one.
  torch::Device device = ParseTorchDevice(o.device);
  if (device.is_cuda() && !device.has_index()) {
    device = torch::Device(torch::kCUDA,
                           static_cast<c10::DeviceIndex>(env.world_size > 1 ? env.local_rank : 0));
    if (device.index() >= static_cast<int>(torch::cuda::device_count())) {
      throw OptionError("device", "cuda for LOCAL_RANK " + std::to_string(env.local_rank) +
                                      " but only " + std::to_string(torch::cuda::device_count()) +
                                      " CUDA device(s) are visible");
    }
  }
  torch::set_num_threads(o.threads);
  omp_set_num_threads(o.threads);

  const fs::path out(o.out);
  if (main_rank) RemoveStaleTemps(out);  // a killed snapshot's temporary file
  const std::string latest = FindLatestSnapshot(o.out);
  if (!latest.empty() && !o.resume) {
    throw InputError(o.out, "already holds a training run (" +
                                fs::path(latest).filename().string() +
                                "); pass --resume to continue it or choose another --out");
  }
  const bool resume = o.resume && !latest.empty();
  if (o.resume && !resume) {
    LogInfo("--resume: %s holds no network-snapshot-*.pt yet, starting a fresh run", o.out.c_str());
  }
  const Dataset dataset = ReadDataset(o.data);
  if (dataset.entries.empty()) throw InputError(o.data, "dataset has no images");
  CheckDatasetFiles(dataset);
  if (main_rank) RequireWritableDir(out, "out");
  if (!dataset.has_masks || !dataset.has_segs) {
    throw InputError(o.data, "dataset lacks masks/ or segs/: training needs both (L_mask, L_seg)");
  }
  if (dataset.resolution < o.image_res || dataset.resolution % o.image_res != 0) {
    throw InputError(o.data, "dataset resolution " + std::to_string(dataset.resolution) +
                                 " is not a multiple of image_res " + std::to_string(o.image_res));
  }
  const GeneratorAssets assets = LoadGeneratorAssets(o.templates, o.pca, o.texture_res);
  // Every process has checked its inputs; now they meet (rank 0 waits for all of them).
  DataParallel dp(env, device);
  const int local_batch = o.batch / env.world_size;
  const int slice_begin = env.rank * local_batch;
  std::ofstream log_file;
  if (main_rank) {
    fs::create_directories(out);
    log_file.open(out / "log.txt", std::ios::app);
    WriteJsonAtomic(out / "training_options.json", Json(o));
    Json record = o;
    record["world_size"] = env.world_size;
    WriteRunRecord(out, "train", record);
  }
  auto log = [&](const std::string& line) {
    if (!main_rank) return;
    LogInfo("%s", line.c_str());
    log_file << line << std::endl;
  };
  if (dp.active()) {
    log("data parallel: " + std::to_string(env.world_size) + " processes, " +
        std::to_string(local_batch) + " images each per step");
  }

  torch::manual_seed(static_cast<uint64_t>(o.seed));
  Generator g(GeneratorConfigFromOptions(o), assets);
  Generator g_ema(g->config(), assets);
  CopyWeights(*g_ema, *g);
  Discriminator d(o.image_res, 4, kCameraLabelDim, o.d_channel_base, o.d_channel_max, o.d_cmap_dim,
                  o.mbstd_group, o.d_mapping_layers);
  g->to(device);
  g_ema->to(device);
  d->to(device);
  g_ema->eval();
  // Every process starts from rank 0's weights (they agree already when seeded alike).
  auto floating = [](torch::nn::Module& m) {
    std::vector<torch::Tensor> v;
    for (auto& p : m.parameters()) v.push_back(p);
    for (auto& b : m.buffers()) {
      if (b.is_floating_point()) v.push_back(b);
    }
    return v;
  };
  // Buffers that training changes: the mappings' w_avg trackers. Each is a lerp of its batch's
  // mean w, so the mean over processes of the per-process trackers is the global batch's tracker.
  auto trackers = [](torch::nn::Module& m) {
    std::vector<torch::Tensor> v;
    for (auto& b : m.named_buffers()) {
      if (b.key().find("w_avg") != std::string::npos) v.push_back(b.value());
    }
    return v;
  };
  std::vector<torch::Tensor> g_trackers = trackers(*g), d_trackers = trackers(*d);
  torch::optim::Adam g_opt(
      g->parameters(),
      torch::optim::AdamOptions(o.g_lr).betas({o.adam_beta1, o.adam_beta2}).eps(1e-8));
  // Lazy R1: the regulariser runs every r1_interval steps, so D's Adam is rescaled (StyleGAN2).
  const double c = static_cast<double>(o.r1_interval) / (o.r1_interval + 1);
  torch::optim::Adam d_opt(d->parameters(),
                           torch::optim::AdamOptions(o.d_lr * c)
                               .betas({std::pow(o.adam_beta1, c), std::pow(o.adam_beta2, c)})
                               .eps(1e-8));
  TrainState st;
  if (resume) {
    ResumeFrom(latest, g, g_ema, d, g_opt, d_opt, &st);
    // The snapshot was read onto the CPU (OpenSnapshot): back to the training device.
    g->to(device);
    g_ema->to(device);
    d->to(device);
    MoveAdamState(g_opt, device);
    MoveAdamState(d_opt, device);
    log("resumed from " + latest + " at step " + std::to_string(st.step));
  }
  {
    auto all = floating(*g), ema = floating(*g_ema), disc = floating(*d);
    all.insert(all.end(), ema.begin(), ema.end());
    all.insert(all.end(), disc.begin(), disc.end());
    dp.Broadcast(all);
  }
  log("Gaussians: face " + std::to_string(g->config().face_texels) + ", hair " +
      std::to_string(g->config().hair_texels) + "; initial scales " +
      std::to_string(g->config().face_scale_init_mm) + " / " +
      std::to_string(g->config().hair_scale_init_mm) + " mm; " +
      std::to_string(dataset.entries.size()) + " training images");

  const long total_steps = static_cast<long>(std::ceil(o.total_kimg * 1000.0 / o.batch));
  const long steps_per_tick =
      std::max<long>(1, static_cast<long>(std::llround(o.kimg_per_tick * 1000.0 / o.batch)));
  const double ema_nimg_base = (o.ema_kimg < 0 ? o.batch * 10.0 / 32.0 : o.ema_kimg) * 1000.0;

  EvalSet eval;
  const bool do_eval = main_rank && !o.eval_seeds.empty() && o.eval_cameras > 0;
  if (do_eval && st.step < total_steps) {
    Timer t;
    eval = MakeEvalSet(o);
    log("fidelity set: " + std::to_string(eval.subjects) + " held-out subjects x " +
        std::to_string(eval.cameras) + " cameras (" + FormatDuration(t.Seconds()) + ")");
  }

  BatchLoader loader(dataset, o.image_res, o.batch, static_cast<uint64_t>(o.seed), st.step,
                     o.loader_threads, o.prefetch_batches, slice_begin, local_batch,
                     static_cast<size_t>(o.data_cache_mb * 1048576.0));
  std::map<std::string, double> sums;
  long tick_steps = 0;
  Timer tick_timer, run_timer;
  TrainSummary summary;
  if (resume) summary.last_snapshot = latest;
  Progress progress("train steps", total_steps - st.step);
  const long first_step = st.step;
  long saved_step = -1;  // step of the snapshot written last by this run
  std::ofstream stats_file, metrics_file;
  if (main_rank) {
    const double kept_kimg = resume ? st.nimg / 1000.0 : -1.0;
    TruncateJsonl(out / "stats.jsonl", kept_kimg);
    TruncateJsonl(out / "metric-fidelity.jsonl", kept_kimg);
    stats_file.open(out / "stats.jsonl", std::ios::app);
    metrics_file.open(out / "metric-fidelity.jsonl", std::ios::app);
  }
  auto snapshot_name = [&](const char* stem, const char* ext) {
    char name[64];
    std::snprintf(name, sizeof(name), "%s%06ld%s", stem, st.nimg / 1000, ext);
    return out / name;
  };

  while (st.step < total_steps) {
    TrainBatch b = loader.Next();
    if (st.step == 0 && main_rank) WriteRealsGrid(b, out / "reals.png");
    SeedStep(o.seed, st.step);
    const int64_t bs = o.batch;  // the global batch; this process holds local_batch of it
    const double kimg = st.nimg / 1000.0;
    auto z = b.z.to(device), labels = b.labels.to(device);
    auto real_rgb = b.rgb.to(device), real_mask = b.mask.to(device), real_seg = b.seg.to(device);
    auto [wfc, k] = SplitCameraLabels(labels);
    // Generator pose conditioning: the mapping sees another sample's camera with probability p.
    const double ramp = o.gpc_ramp_kimg > 0 ? std::max(0.0, 1.0 - kimg / o.gpc_ramp_kimg) : 0.0;
    const double swap_p = o.gpc_prob + (1.0 - o.gpc_prob) * ramp;
    // Random draws are made for the global batch and sliced, so that any number of processes
    // sees the draws of one process.
    auto swap = (torch::rand({bs, 1}).narrow(0, slice_begin, local_batch) < swap_p).to(device);
    auto c_cond = torch::where(swap, b.rolled_labels.to(device), labels);
    SynthesisControl control;
    control.drop_face =
        (torch::rand({bs}).narrow(0, slice_begin, local_batch) < o.face_drop_prob).to(device);
    control.noise_offset = slice_begin;
    control.noise_batch = bs;
    const double blur_sigma = o.blur_fade_kimg > 0
                                  ? o.blur_init_sigma * std::max(0.0, 1.0 - kimg / o.blur_fade_kimg)
                                  : 0.0;

    // ---- G step ----
    g->train();
    SetRequiresGrad(*d, false);
    auto gen = g->forward(z, c_cond, 1.0, control);
    const bool need_mesh = o.lambda_seg_mesh > 0;
    auto r = RenderGenerated(g, gen, wfc, k, o.image_res, need_mesh);
    std::map<std::string, torch::Tensor> terms =
        GeneratorTerms(gen, r, real_rgb, real_mask, real_seg, o);
    torch::Tensor fake_d_in = DInput(r.rgb, r.mask);
    if (o.adversarial) {
      auto logits = d->forward(GaussianBlur(fake_d_in, blur_sigma), labels);
      terms["adv"] = F::softplus(-logits).mean();
    }
    const std::map<std::string, double> weights = GeneratorTermWeights(o);
    torch::Tensor g_loss = torch::zeros({}, real_rgb.options());
    for (auto& [name, value] : terms) {
      g_loss = g_loss + weights.at(name) * value;
      sums["G/" + name] += value.item<double>();
    }
    if (TestFaultAt(kTestFaultNanLossAtStep, st.step)) g_loss = g_loss * std::nan("");  // tests
    const double g_total = g_loss.item<double>();
    if (!std::isfinite(g_total)) Diverged(st.step, "the G loss", summary.last_snapshot);
    sums["G/total"] += g_total;
    {
      // What the textures make of the Gaussians: median largest axis (mm) and mean opacity.
      // Hair scales far below the texel spacing show up in renders as a lattice of dots.
      torch::NoGradGuard no_grad;
      auto note = [&](const std::string& part, const GaussianBatch& gaussians) {
        sums["gauss/" + part + "_scale_mm"] +=
            (gaussians.scales.amax(-1) / kWorldUnitsPerMm).median().item<double>();
        sums["gauss/" + part + "_opacity"] += gaussians.opacities.mean().item<double>();
      };
      note("face", gen.face);
      note("hair", gen.hair);
    }
    g_opt.zero_grad();
    g_loss.backward();
    dp.AverageGradients(g->parameters());
    g_opt.step();
    SetRequiresGrad(*d, true);

    // ---- D step: this step's fakes (detached), the batch's teacher images as reals ----
    if (o.adversarial) {
      d_opt.zero_grad();
      auto fake_logits = d->forward(GaussianBlur(fake_d_in.detach(), blur_sigma), labels);
      const bool do_r1 = o.r1_gamma > 0 && st.step % o.r1_interval == 0;
      auto real_in = DInput(real_rgb, real_mask).detach().requires_grad_(do_r1);
      auto real_logits = d->forward(GaussianBlur(real_in, blur_sigma), labels);
      auto d_loss = F::softplus(fake_logits).mean() + F::softplus(-real_logits).mean();
      sums["D/loss"] += d_loss.item<double>();
      sums["D/real"] += real_logits.mean().item<double>();
      sums["D/fake"] += fake_logits.mean().item<double>();
      if (do_r1) {
        auto grad = torch::autograd::grad({real_logits.sum()}, {real_in}, {}, true, true)[0];
        auto r1 = grad.square().sum({1, 2, 3}).mean();
        d_loss = d_loss + r1 * (o.r1_gamma / 2.0) * o.r1_interval;
        sums["D/r1"] += r1.item<double>();
        sums["D/r1_count"] += 1.0;
      }
      if (!std::isfinite(d_loss.item<double>()))
        Diverged(st.step, "the D loss", summary.last_snapshot);
      d_loss.backward();
      dp.AverageGradients(d->parameters());
      d_opt.step();
    }

    dp.AverageTensors(g_trackers);
    dp.AverageTensors(d_trackers);

    // ---- EMA ----
    st.nimg += bs;
    ++st.step;
    double ema_nimg = ema_nimg_base;
    if (o.ema_rampup > 0) ema_nimg = std::min(ema_nimg, st.nimg * o.ema_rampup);
    EmaUpdate(*g_ema, *g, std::pow(0.5, bs / std::max(ema_nimg, 1e-8)));
    ++tick_steps;
    progress.Step();

    // ---- tick ----
    // Ticks fall on multiples of steps_per_tick, so a run resumed from a snapshot written between
    // ticks (after a stop signal) keeps the unbroken run's ticks and snapshots.
    const bool done = st.step >= total_steps;
    if (st.step % steps_per_tick == 0 || done) {
      ++st.tick;
      const double secs = tick_timer.Seconds();
      if (dp.active()) {  // loss statistics of the global batch
        std::vector<torch::Tensor> values;
        for (auto& [name, sum] : sums) values.push_back(torch::full({1}, sum, torch::kDouble));
        dp.AverageTensors(values);
        size_t i = 0;
        for (auto& [name, sum] : sums) sum = values[i++].item<double>();
      }
      Json line;
      line["tick"] = st.tick;
      line["step"] = st.step;
      line["kimg"] = st.nimg / 1000.0;
      for (auto& [name, sum] : sums) {
        if (name == "D/r1" || name == "D/r1_count") continue;
        line[name] = sum / tick_steps;
      }
      if (sums.count("D/r1_count")) line["D/r1"] = sums["D/r1"] / sums["D/r1_count"];
      line["sec_per_tick"] = secs;
      line["sec_per_step"] = secs / tick_steps;
      line["sec_per_kimg"] = secs / (tick_steps * bs / 1000.0);
      line["img_per_sec"] = tick_steps * bs / std::max(secs, 1e-9);
      line["peak_rss_mb"] = PeakRssMb();
      line["data_cache_mb"] = loader.CachedBytes() / 1048576.0;
      line["data_cached_entries"] = loader.CachedEntries();
      line["blur_sigma"] = blur_sigma;
      line["gpc_swap_prob"] = swap_p;
      line["timestamp"] = NowUtcIso8601();
      if (main_rank) {
        stats_file << line.dump() << std::endl;
        if (!stats_file) throw Error("cannot write " + (out / "stats.jsonl").string());
      }
      summary.final_stats = line;
      char text[256];
      std::snprintf(text, sizeof(text),
                    "tick %d kimg %.2f  G %.4f rgb %.4f mask %.4f seg %.4f mesh %.4f  D %.4f  "
                    "%.3f s/step  %.0f MB  scale face %.2f hair %.2f mm",
                    st.tick, st.nimg / 1000.0, line.value("G/total", 0.0), line.value("G/rgb", 0.0),
                    line.value("G/mask", 0.0), line.value("G/seg", 0.0),
                    line.value("G/seg_mesh", 0.0), line.value("D/loss", 0.0), secs / tick_steps,
                    PeakRssMb(), line.value("gauss/face_scale_mm", 0.0),
                    line.value("gauss/hair_scale_mm", 0.0));
      log(text);
      sums.clear();
      tick_steps = 0;
      if ((st.tick % o.snapshot_ticks == 0 || done) && main_rank) {
        if (!AllFinite(*g) || !AllFinite(*g_ema) || !AllFinite(*d))
          Diverged(st.step, "a weight", summary.last_snapshot);
        WriteFakesGrid(g_ema, o, snapshot_name("fakes", ".png"), device);
        if (do_eval) {
          Json m = EvaluateFidelity(g_ema, eval, o, device);
          m["kimg"] = st.nimg / 1000.0;
          m["step"] = st.step;
          metrics_file << m.dump() << std::endl;
          if (!metrics_file)
            throw Error("cannot write " + (out / "metric-fidelity.jsonl").string());
          summary.final_metrics = m;
          log("fidelity " + m.dump());
        }
        const fs::path snap = snapshot_name("network-snapshot-", ".pt");
        SaveSnapshot(snap, g, g_ema, d, g_opt, d_opt, st, o);
        summary.last_snapshot = snap.string();
        saved_step = st.step;
      }
      tick_timer.Restart();
    }

    // A stop request (a scheduler's preemption or time-limit warning, Ctrl-C): every process
    // stops after the same step, rank 0 saves it, and the run exits for a --resume.
    if (!done && AnyProcessStopping(dp)) {
      const fs::path snap = snapshot_name("network-snapshot-", ".pt");
      if (main_rank && saved_step != st.step) SaveSnapshot(snap, g, g_ema, d, g_opt, d_opt, st, o);
      dp.Barrier();  // no process exits (and makes srun end the others) before the snapshot is in
      const std::string what = std::string(StopSignalName(StopSignal())) + " at step " +
                               std::to_string(st.step) + " of " + std::to_string(total_steps) +
                               ": saved " + snap.string() + "; rerun with --resume to continue";
      log("stopped by " + what);
      throw StoppedError(what);
    }
  }
  progress.Finish();
  summary.steps = st.step;
  summary.kimg = st.nimg / 1000.0;
  summary.seconds = timer.Seconds();
  summary.sec_per_step =
      st.step > first_step ? run_timer.Seconds() / static_cast<double>(st.step - first_step) : 0.0;
  if (summary.last_snapshot.empty()) summary.last_snapshot = latest;
  log("done: " + std::to_string(st.step) + " steps, " + std::to_string(summary.kimg) + " kimg in " +
      FormatDuration(summary.seconds));
  return summary;
}

}  // namespace gh::model
