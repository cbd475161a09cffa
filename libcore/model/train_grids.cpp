#include "model/train_grids.h"

#include <cstring>

#include "base/camera.h"
#include "base/image.h"
#include "base/rng.h"
#include "model/head_renderer.h"
#include "model/train.h"

namespace gh::model {

namespace {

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

}  // namespace

void WriteFakesGrid(Generator& g, const TrainOptions& o, const fs::path& path,
                    torch::Device device) {
  torch::NoGradGuard no_grad;
  g->eval();
  const auto seeds = ParseSeedList(o.grid_seeds, "grid_seeds");
  auto z = LatentsFromSeeds(seeds).to(device);
  const int64_t s = z.size(0);
  auto front = CameraLabelsTensor({OrbitCamera(0.0, 0.0)}).expand({s, 25}).to(device);
  auto [w_hair, w_face] = g->Map(z, front);
  SynthesisControl control;
  control.noise_mode = NoiseMode::kConst;
  auto out = g->Synthesize(w_hair, w_face, control);
  std::vector<Image> cells;
  std::vector<std::vector<Image>> rgb_rows(s), seg_rows(s);
  for (int y = 0; y < o.grid_yaws; ++y) {
    const double yaw = o.grid_yaws == 1 ? 0.0 : 180.0 * y / (o.grid_yaws - 1);
    auto label = CameraLabelsTensor({OrbitCamera(yaw, 0.0)}).expand({s, 25}).to(device);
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
}  // namespace gh::model
