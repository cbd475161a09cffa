#pragma once
// Inputs of the viewer's browser tests: a tiny trained generator, the built `render` and `swap`
// tools run with --viewer on it, and copies of their output that are wrong on purpose (controls
// the image checks must reject, and broken .ply files the page must report).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "base/fileio.h"
#include "base/image.h"
#include "model/fixture.h"
#include "model/train.h"
#include "splat/ply.h"
#include "stages/train.h"
#include "test_util.h"

namespace gh::test {

using Json = nlohmann::json;

constexpr int kViewRes = 256;      // our renders and the square the tests cut from the canvas
constexpr int kCanvasWidth = 320;  // the canvas is wider than high: the field of view is vertical
constexpr int kPanelWidth = 240;   // viewer/src/style.css
// three.js OrbitControls turn by 2 pi per canvas height dragged: 1/8 of it is 45 degrees of yaw
// (a drag to the left moves the camera toward +x, our positive yaw).
constexpr int kOrbitDragPx = kViewRes / 8;

// A tiny generator trained for three steps (as tests/app/app_test.cpp) on the test inputs, but with
// a hair template that covers the scalp only, as real ones do (the test one reaches over the face:
// its translucent Gaussians would blend into every face pixel), and 32^2 textures so the head has
// about two thousand Gaussians. Returns the run folder.
inline fs::path TrainTinyGenerator(const fs::path& root) {
  SetQuiet(true);
  const TriMesh face = TestFaceTemplate();
  const TriMesh hair = Ellipsoid({0.0, 0.03, -0.02}, {0.215, 0.29, 0.265}, 24, 8, 0.4);
  WriteTestTemplates(root / "templates", face, hair);
  geom::WriteHairPca((root / "pca").string(), TestHairPca(hair));
  stages::TeacherOptions t;
  t.out = (root / "data").string();
  t.subjects = 2;
  t.views = 2;
  t.res = 32;
  t.preview = false;
  stages::Teacher::Run(t);
  model::TrainOptions o = TinyTrainOptions(root, (root / "run").string());
  o.texture_res = 32;
  o.scale_cap_mm = 30.0;  // the quick profile's, for 32^2 textures
  o.scale_max_mm = 15.0;
  o.total_kimg = 0.006;
  o.kimg_per_tick = 0.002;
  o.snapshot_ticks = 100;
  stages::Train::Run(o);
  return root / "run";
}

inline std::string RunTool(const std::string& tool, const std::string& args, int* rc) {
  std::string log;
  *rc = RunCommand(std::string(GH_TOOLS_DIR) + "/" + tool + " " + args, &log);
  return log;
}

// Copies a render output folder and rewrites the first head of its viewer/heads.json through
// `edit` (which may also rewrite that head's .ply files, given their paths).
template <typename Edit>
fs::path MakeVariant(const fs::path& render_dir, const fs::path& out, Edit edit) {
  fs::remove_all(out);
  fs::copy(render_dir, out, fs::copy_options::recursive);
  Json manifest = ReadJson(out / "viewer" / "heads.json");
  manifest["heads"] = Json::array({manifest["heads"][0]});
  edit(manifest, out / "viewer");
  WriteJsonAtomic(out / "viewer" / "heads.json", manifest);
  return out;
}

// Rewrites every part of the head through f(GaussianCloud&).
template <typename F>
void EditPlys(const Json& head, const fs::path& page_dir, F f) {
  for (const char* part : {"all", "face", "hair"}) {
    const std::string path = (page_dir / head[part].get<std::string>()).string();
    splat::GaussianCloud cloud = splat::ReadGaussianPly(path);
    f(cloud);
    splat::WriteGaussianPly(path, cloud);
  }
}

// --- Image measures (8-bit PNGs read as [0, 1] floats; the first three channels) -------------

inline double Psnr(const Image& a, const Image& b) {
  double se = 0;
  long n = 0;
  for (int y = 0; y < std::min(a.height, b.height); ++y)
    for (int x = 0; x < std::min(a.width, b.width); ++x)
      for (int c = 0; c < 3; ++c, ++n) {
        const double d = a.at(y, x, c) - b.at(y, x, c);
        se += d * d;
      }
  const double mse = se / std::max<long>(n, 1);
  return mse > 0 ? 10.0 * std::log10(1.0 / mse) : 99.0;
}

// Pixels that are not the white background: some channel darker than 1 - 0.06.
inline long ForegroundArea(const Image& image) {
  long n = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) {
      const float darkest = std::min({image.at(y, x, 0), image.at(y, x, 1), image.at(y, x, 2)});
      n += darkest < 0.94f;
    }
  return n;
}

inline long CountAbove(const Image& alpha, float threshold) {
  long n = 0;
  for (float v : alpha.data) n += v > threshold;
  return n;
}

// True where some pixel within `radius` (a square window) carries `label` in `seg`.
inline std::vector<bool> NearLabel(const LabelImage& seg, uint8_t label, int radius) {
  std::vector<bool> near(seg.data.size(), false);
  for (int y = 0; y < seg.height; ++y)
    for (int x = 0; x < seg.width; ++x) {
      if (seg.at(y, x) != label) continue;
      for (int v = std::max(0, y - radius); v <= std::min(seg.height - 1, y + radius); ++v)
        for (int u = std::max(0, x - radius); u <= std::min(seg.width - 1, x + radius); ++u)
          near[static_cast<size_t>(v) * seg.width + u] = true;
    }
  return near;
}

// Mean |RGB difference| over the pixels where mask(y, x) holds; NaN when there are none.
template <typename Mask>
double MeanDiff(const Image& a, const Image& b, Mask mask, long* count = nullptr) {
  double sum = 0;
  long n = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      if (!mask(y, x)) continue;
      for (int c = 0; c < 3; ++c) sum += std::abs(a.at(y, x, c) - b.at(y, x, c)) / 3.0;
      ++n;
    }
  if (count) *count = n;
  return n ? sum / n : std::nan("");
}

}  // namespace gh::test
