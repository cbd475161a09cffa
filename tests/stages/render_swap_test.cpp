// render and swap on a tiny trained generator: outputs, exports and swaps.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "app_fixture.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "cuda_skip.h"
#include "model/fixture.h"
#include "model/head_renderer.h"
#include "model/train.h"
#include "splat/ply.h"
#include "splat/render.h"
#include "stages/render.h"
#include "stages/swap.h"
#include "stages/train.h"
#include "test_util.h"

namespace gh {
namespace {

namespace fs = std::filesystem;
using AppTest = test::AppFixture;

TEST_F(AppTest, RenderWritesEveryOutputWithTheRightSizesAndRanges) {
  ASSERT_FALSE(snapshot_->empty());
  test::TempDir dir;
  stages::RenderOptions o = Render(dir.path());
  o.ply = true;
  o.mesh = true;
  o.turntable = 3;
  stages::Render::Run(o);
  for (const char* seed : {"seed0003", "seed0005"}) {
    const fs::path s = dir.path() / seed;
    for (const char* yaw : {"yaw+000", "yaw+180"}) {
      const std::string p = (s / yaw).string();
      const Image rgb = ReadImage(p + "_rgb.png");
      EXPECT_EQ(rgb.width, 40);
      EXPECT_EQ(rgb.height, 40);
      EXPECT_EQ(rgb.channels, 3);
      const LabelImage labels = ReadLabelImage(p + "_labels.png");
      const Image alpha = ReadImage(p + "_alpha.png");
      const Image depth = ReadImage(p + "_depth.exr");
      int foreground = 0;
      for (size_t i = 0; i < labels.data.size(); ++i) {
        EXPECT_LE(labels.data[i], 2);
        // Labels and depth are set exactly where alpha passes one half.
        const bool fg = labels.data[i] > 0;
        foreground += fg;
        EXPECT_EQ(fg, depth.data[i] > 0);
        if (fg) {
          EXPECT_GT(alpha.data[i], 0.49f);
          // The head lies within the unit cube around the origin, 2.7 from the camera.
          EXPECT_GT(depth.data[i], 2.7f - 0.9f);
          EXPECT_LT(depth.data[i], 2.7f + 0.9f);
        }
      }
      EXPECT_GT(foreground, 40);  // a head covers part of the image
      EXPECT_TRUE(fs::exists(p + "_normals.png"));
      EXPECT_TRUE(fs::exists(p + "_seg.png"));
    }
    for (const char* f : {"gaussians_all.ply", "gaussians_hair.ply", "gaussians_face.ply",
                          "hair_mesh.obj", "face_mesh.obj", "turntable/frame_0002.png"}) {
      EXPECT_TRUE(fs::exists(s / f)) << f;
    }
    const splat::GaussianCloud all = splat::ReadGaussianPly((s / "gaussians_all.ply").string());
    const splat::GaussianCloud hair = splat::ReadGaussianPly((s / "gaussians_hair.ply").string());
    const splat::GaussianCloud face = splat::ReadGaussianPly((s / "gaussians_face.ply").string());
    EXPECT_EQ(all.size(), hair.size() + face.size());
    const TriMesh hair_mesh = ReadMesh((s / "hair_mesh.obj").string());
    EXPECT_EQ(TopologyHash(hair_mesh), TopologyHash(test::TestHairTemplate()));
    // The exported meshes keep the templates' UV layouts, corner by corner.
    for (const auto& [file, tmpl] :
         {std::pair<std::string, TriMesh>{"hair_mesh.obj", test::TestHairTemplate()},
          {"face_mesh.obj", test::TestFaceTemplate()}}) {
      const TriMesh exported = ReadMesh((s / file).string());
      ASSERT_TRUE(tmpl.HasUvs());
      ASSERT_TRUE(exported.HasUvs()) << file;
      ASSERT_EQ(exported.NumFaces(), tmpl.NumFaces()) << file;
      double worst = 0.0;
      for (int f = 0; f < tmpl.NumFaces(); ++f) {
        for (int k = 0; k < 3; ++k) {
          worst = std::max(
              worst, (exported.uvs.row(exported.face_uvs(f, k)) - tmpl.uvs.row(tmpl.face_uvs(f, k)))
                         .cwiseAbs()
                         .maxCoeff());
        }
      }
      EXPECT_LT(worst, 1e-6) << file;
    }
  }
  const Image sheet = ReadImage((dir.path() / "contact_sheet.png").string());
  EXPECT_GT(sheet.width, 2 * 40);
  EXPECT_TRUE(fs::exists(dir.path() / "render.run.json"));
}

TEST_F(AppTest, ExportedPlyRendersBackToTheSameImage) {
  test::TempDir dir;
  stages::RenderOptions o = Render(dir.path(), "3", "30");
  o.ply = true;
  stages::Render::Run(o);
  const splat::GaussianCloud cloud =
      splat::ReadGaussianPly((dir.path() / "seed0003/gaussians_all.ply").string());
  const int64_t n = static_cast<int64_t>(cloud.size());
  auto t = [&](const std::vector<float>& v, std::vector<int64_t> shape) {
    return torch::from_blob(const_cast<float*>(v.data()), shape, torch::kFloat32).clone();
  };
  const Camera cam = OrbitCamera(30, 0);
  torch::Tensor w2c = torch::empty({1, 4, 4}), k = torch::empty({1, 3, 3});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) w2c[0][r][c] = cam.world_from_cam(r, c);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) k[0][r][c] = cam.k_norm(r, c);
  splat::RasterSettings settings;
  settings.width = settings.height = 40;
  auto r = splat::RenderGaussians(t(cloud.means, {1, n, 3}), t(cloud.quats, {1, n, 4}),
                                  t(cloud.scales, {1, n, 3}), t(cloud.opacities, {1, n}),
                                  t(cloud.rgb, {1, n, 3}), w2c, k, torch::ones({1, 3}), settings);
  const Image rendered = ReadImage((dir.path() / "seed0003/yaw+030_rgb.png").string());
  torch::Tensor back = r.features[0].clamp(0, 1);
  double max_err = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x)
      for (int c = 0; c < 3; ++c)
        max_err = std::max(max_err, std::abs(back[y][x][c].item<double>() - rendered.at(y, x, c)));
  EXPECT_LT(max_err, 2.0 / 255.0);  // 8-bit rounding of the PNG and float rounding of the .ply
}

TEST_F(AppTest, SwapWithTheSameSeedEqualsRenderAndCfgChangesOnlyTheHair) {
  test::TempDir dir;
  stages::RenderOptions r = Render(dir / "render");
  r.seeds = "4";
  r.yaws = "0";
  stages::Render::Run(r);
  stages::SwapOptions s;
  s.network = r.network;
  s.face_seed = 4;
  s.hair_seed = 4;
  s.cfg = "1";
  s.yaws = "0";
  s.res = 40;
  s.threads = 1;
  s.out = (dir / "swap").string();
  stages::Swap::Run(s);
  const Image a = ReadImage((dir / "render/seed0004/yaw+000_rgb.png").string());
  const Image b = ReadImage((dir / "swap/face0004_hair0004/swap_cfg1.00_yaw+000_rgb.png").string());
  EXPECT_EQ(a.data, b.data);

  // omega = 0 and omega = 1: the face Gaussians are the same, the hair ones are not.
  model::HeadRenderer renderer(r.network, "cpu", 1);
  auto [w_hair, w_face] = renderer.MapSeeds({7}, 0.7);
  auto out0 = renderer.Synthesize(w_hair, w_face, 0.0);
  auto out1 = renderer.Synthesize(w_hair, w_face, 1.0);
  const splat::GaussianCloud f0 = renderer.ExportGaussians(out0, 0, "face");
  const splat::GaussianCloud f1 = renderer.ExportGaussians(out1, 0, "face");
  EXPECT_EQ(f0.means, f1.means);
  EXPECT_EQ(f0.rgb, f1.rgb);
  const splat::GaussianCloud h0 = renderer.ExportGaussians(out0, 0, "hair");
  const splat::GaussianCloud h1 = renderer.ExportGaussians(out1, 0, "hair");
  double diff = 0;
  for (size_t i = 0; i < h0.rgb.size(); ++i) diff += std::abs(h0.rgb[i] - h1.rgb[i]);
  for (size_t i = 0; i < h0.means.size(); ++i) diff += std::abs(h0.means[i] - h1.means[i]);
  EXPECT_GT(diff, 0.0);

  // A swap takes the hair geometry of the hair seed: the hair mesh follows w_hair.
  auto [w_hair_b, w_face_b] = renderer.MapSeeds({8}, 0.7);
  (void)w_face_b;
  auto swapped = renderer.Synthesize(w_hair_b, w_face, 1.0);
  auto source_b = renderer.Synthesize(w_hair_b, renderer.MapSeeds({8}, 0.7).second, 1.0);
  EXPECT_TRUE(torch::equal(swapped.hair_vertices, source_b.hair_vertices));
  EXPECT_TRUE(torch::equal(swapped.face.means, out1.face.means));
}

TEST_F(AppTest, SwapBatchInterpolationAndCfgOutputs) {
  test::TempDir dir;
  std::ofstream(dir / "pairs.txt") << "# face hair\n1 2\n2 1\n";
  stages::SwapOptions s;
  s.network = *snapshot_;
  s.pairs = (dir / "pairs.txt").string();
  s.cfg = "0,1";
  s.yaws = "0,90";
  s.res = 32;
  s.threads = 1;
  s.interpolate = "hair";
  s.steps = 3;
  s.ply = true;
  s.out = (dir / "out").string();
  s.Check();
  stages::Swap::Run(s);
  for (const char* pair : {"face0001_hair0002", "face0002_hair0001"}) {
    const fs::path p = dir / "out" / pair;
    EXPECT_TRUE(fs::exists(p / "swap_cfg0.00_yaw+090_rgb.png")) << pair;
    EXPECT_TRUE(fs::exists(p / "swap_cfg1.00_gaussians_hair.ply")) << pair;
    const Image strip = ReadImage((p / "lerp_hair.png").string());
    EXPECT_EQ(strip.width, 3 * 32 + 4 * 2);
    // Grid: 4 rows (face source, hair source, two CFG factors) of two views.
    const Image grid = ReadImage((p / "swap_grid.png").string());
    EXPECT_EQ(grid.height, 4 * 32 + 5 * 2);
  }
  std::ofstream(dir / "bad.txt") << "1 x\n";
  s.pairs = (dir / "bad.txt").string();
  EXPECT_THROW(stages::Swap::Run(s), InputError);
}

}  // namespace
}  // namespace gh
