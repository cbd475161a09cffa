// render and swap on a tiny trained generator: outputs, exports, swaps and metrics.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "cuda_skip.h"
#include "io/formats.h"
#include "io/formats.h"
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

// The last line of a run folder's metric-<name>.jsonl, parsed.
Json LastMetricLine(const fs::path& jsonl) {
  const std::string text = ReadText(jsonl);
  return Json::parse(text.substr(text.rfind('\n', text.size() - 2) + 1));
}

// One tiny training run shared by every test of this file (a few steps: a real snapshot).
class AppTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() / ("gh_app_test_" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    test::WriteTestInputs(*root_, 2, 2, 32);
    model::TrainOptions o = test::TinyTrainOptions(*root_, (*root_ / "run").string());
    o.total_kimg = 0.006;  // three steps of batch 2
    o.kimg_per_tick = 0.002;
    o.snapshot_ticks = 100;
    stages::Train::Run(o);
    snapshot_ = new std::string(model::FindLatestSnapshot((*root_ / "run").string()));
  }
  static void TearDownTestSuite() {
    if (!std::getenv("GH_KEEP_TEST_DIRS")) fs::remove_all(*root_);
    delete root_;
    delete snapshot_;
  }
  static stages::RenderOptions Render(const fs::path& out, const std::string& seeds = "3,5",
                                      const std::string& yaws = "0,180") {
    stages::RenderOptions o;
    o.network = (*root_ / "run").string();
    o.seeds = seeds;
    o.yaws = yaws;
    o.res = 40;
    o.out = out.string();
    o.threads = 1;
    return o;
  }
  // Render options that compute `metrics` on one frontal view of seed 0, without normals.
  static stages::RenderOptions Metrics(const fs::path& out, const std::string& metrics, int res) {
    stages::RenderOptions o = Render(out, "0", "0");
    o.normals = false;
    o.metrics = metrics;
    o.metric_res = res;
    return o;
  }
  static fs::path* root_;
  static std::string* snapshot_;
};
fs::path* AppTest::root_ = nullptr;
std::string* AppTest::snapshot_ = nullptr;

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

TEST_F(AppTest, MetricsAreAppendedToTheRunFolder) {
  test::TempDir dir;
  stages::RenderOptions o = Metrics(dir.path(), "fid,fid_swap,fidelity,id", 32);
  o.num_samples = 12;
  o.eval_seeds = "100-101";
  o.eval_cameras = 2;
  o.data = (*root_ / "data").string();
  stages::Render::Run(o);
  const fs::path run = *root_ / "run";
  const std::string fd_text = ReadText(run / "metric-fd_builtin.jsonl");
  const Json fd = Json::parse(fd_text.substr(0, fd_text.find('\n')));
  EXPECT_EQ(fd["metric"], "fd_builtin");
  for (const char* key : {"fd_builtin_all", "fd_builtin_swap"}) {
    ASSERT_TRUE(fd["results"].contains(key)) << key;
    EXPECT_TRUE(std::isfinite(fd["results"][key].get<double>()));
    EXPECT_GT(fd["results"][key].get<double>(), 0.0);
  }
  EXPECT_EQ(fd["num_gen"], 4);  // the data set has 2 x 2 images
  const std::string fidelity_text = ReadText(run / "metric-fidelity.jsonl");
  const Json fidelity = Json::parse(fidelity_text.substr(0, fidelity_text.find('\n')))["results"];
  EXPECT_TRUE(fidelity.contains("ssim"));
  // The regions split the squared error: their shares add up to 1.
  double share = 0;
  for (const char* region : {"background", "face", "hair"}) {
    const double s = fidelity.at(std::string("error_share_") + region).get<double>();
    EXPECT_GE(s, 0.0);
    share += s;
    EXPECT_TRUE(std::isfinite(fidelity.at(std::string("psnr_") + region).get<double>()));
  }
  EXPECT_NEAR(share, 1.0, 1e-9);
  // Region colours: errors and spreads are distances between RGB means (at most sqrt(3)).
  for (const char* key :
       {"face_colour_error", "face_colour_spread", "hair_colour_error", "hair_colour_spread"}) {
    if (!fidelity.contains(key)) continue;  // no view had enough pixels of that region
    const double v = fidelity.at(key).get<double>();
    EXPECT_GE(v, 0.0) << key;
    EXPECT_LE(v, std::sqrt(3.0)) << key;
  }
  EXPECT_TRUE(fidelity.contains("hair_area_corr"));
  // Silhouette errors are shares of the image; the hair's spill is part of the spill.
  const double spill = fidelity.at("mask_spill_share").get<double>();
  EXPECT_GE(spill, 0.0);
  EXPECT_LE(fidelity.at("mask_spill_hair_share").get<double>(), spill + 1e-12);
  EXPECT_GE(fidelity.at("mask_spill_hair_share").get<double>(), 0.0);
  EXPECT_GE(fidelity.at("mask_miss_share").get<double>(), 0.0);
  EXPECT_LE(spill + fidelity.at("mask_miss_share").get<double>(), 1.0);
  EXPECT_TRUE(std::isfinite(fidelity.at("mask_shift_x_px").get<double>()));
  EXPECT_GE(fidelity.at("mesh_spill_share").get<double>(), 0.0);
  EXPECT_LE(fidelity.at("mesh_spill_hair_share").get<double>(),
            fidelity.at("mesh_spill_share").get<double>() + 1e-12);
  // Each view's figures, in subject and camera order; their means are the summary's.
  const Json views =
      io::ReadManifest(fs::path(o.out) / "fidelity_views.json", io::kFidelityViewsFormat);
  ASSERT_EQ(views.at("views").size(), 4u);
  EXPECT_EQ(views.at("eval_seeds"), "100-101");
  double psnr = 0, ssim = 0;
  for (size_t i = 0; i < 4; ++i) {
    const Json& v = views.at("views")[i];
    EXPECT_EQ(v.at("seed").get<uint32_t>(), 100u + i / 2);
    EXPECT_EQ(v.at("camera").get<int>(), static_cast<int>(i % 2));
    EXPECT_LE(std::abs(v.at("yaw_deg").get<double>()), 180.0);
    psnr += v.at("psnr").get<double>() / 4;
    ssim += v.at("ssim").get<double>() / 4;
  }
  EXPECT_NEAR(psnr, fidelity.at("psnr").get<double>(), 1e-9);
  EXPECT_NEAR(ssim, fidelity.at("ssim").get<double>(), 1e-9);
  // Teacher | student | error for each of the 2 held-out seeds: a 6 x 2 grid of 32 px cells.
  const Image grid = ReadImage((fs::path(o.out) / "fidelity_grid.png").string());
  EXPECT_EQ(grid.width, 6 * 32 + 7 * 2);
  EXPECT_EQ(grid.height, 32 + 2 * 2);
  const std::string id = ReadText(run / "metric-id.jsonl");
  EXPECT_NE(id.find("no --id-net given"), std::string::npos);
}

// The trainer's per-snapshot fidelity and `render --metrics fidelity` are one protocol: on the
// same snapshot, held-out seeds, cameras and resolution they give the same figures. Render reads
// the run's held-out set from the snapshot when none is given.
TEST_F(AppTest, TrainAndRenderMeasureFidelityAlike) {
  test::TempDir dir;
  model::TrainOptions t = test::TinyTrainOptions(*root_, (dir.path() / "run").string());
  t.total_kimg = 0.004;  // two steps of batch 2, one snapshot
  t.kimg_per_tick = 0.002;
  t.snapshot_ticks = 100;
  t.eval_seeds = "100-101";
  t.eval_cameras = 2;
  t.baseline_subjects = 2;
  const model::TrainSummary s = stages::Train::Run(t);
  ASSERT_EQ(s.final_metrics.at("metric"), "fidelity");
  EXPECT_EQ(s.final_metrics.at("num_views"), 4);
  const Json& trained = s.final_metrics.at("results");
  for (const char* key : {"psnr_baseline", "mask_iou_baseline", "seg_miou_face_hair_baseline",
                          "swap_hair_change", "swap_face_change"}) {
    EXPECT_TRUE(trained.contains(key)) << key;
  }
  stages::RenderOptions o = Metrics(dir.path() / "render", "fidelity", t.image_res);
  o.network = s.last_snapshot;
  ASSERT_EQ(o.eval_seeds, "");  // the defaults: the run's own set
  ASSERT_EQ(o.eval_cameras, 0);
  stages::Render::Run(o);
  const Json line = LastMetricLine(dir.path() / "run" / "metric-fidelity.jsonl");
  EXPECT_EQ(line.at("eval_seeds"), t.eval_seeds);
  EXPECT_EQ(line.at("eval_cameras"), t.eval_cameras);
  EXPECT_EQ(line.at("num_views"), 4);
  const Json& rendered = line.at("results");
  for (const char* key : {"psnr", "ssim", "mask_iou", "seg_miou_face_hair", "mask_spill_share",
                          "mesh_spill_share", "swap_hair_change", "swap_face_change"}) {
    EXPECT_EQ(rendered.at(key).get<double>(), trained.at(key).get<double>()) << key;
  }
  EXPECT_FALSE(rendered.contains("psnr_baseline"));  // render measures no baseline
  // Given options win, one at a time: one of the run's seeds, the run's cameras.
  o.eval_seeds = "101";
  stages::Render::Run(o);
  const Json given = LastMetricLine(dir.path() / "run" / "metric-fidelity.jsonl");
  EXPECT_EQ(given.at("eval_seeds"), "101");
  EXPECT_EQ(given.at("eval_cameras"), t.eval_cameras);
  EXPECT_EQ(given.at("num_views"), 2);
}

// A run that scored no held-out set while training: render falls back to 16 seeds x 4 cameras.
TEST_F(AppTest, FidelityOfARunWithoutAHeldOutSetUsesTheDefaultSet) {
  test::TempDir dir;
  stages::RenderOptions o = Metrics(dir.path(), "fidelity", 16);
  stages::Render::Run(o);  // the fixture's run: eval_seeds "" and eval_cameras 0
  const Json line = LastMetricLine(*root_ / "run" / "metric-fidelity.jsonl");
  EXPECT_EQ(line.at("eval_seeds"), "1000000-1000015");
  EXPECT_EQ(line.at("eval_cameras"), 4);
  EXPECT_EQ(line.at("num_views"), 64);
}

// A run's recorded held-out set is read once; a recorded list that does not parse is an
// InputError naming the snapshot, and a recorded set that parses is used as it is.
TEST_F(AppTest, FidelityReadsTheRunsRecordedHeldOutSet) {
  test::TempDir dir;
  model::Generator g = model::LoadGenerator(*snapshot_);
  const fs::path bad = dir / "bad" / "network-snapshot-000000.pt";
  const fs::path good = dir / "good" / "network-snapshot-000000.pt";
  fs::create_directories(bad.parent_path());
  fs::create_directories(good.parent_path());
  test::WriteBareSnapshot(bad, g, R"({"eval_seeds": "9-3", "eval_cameras": 1})");
  test::WriteBareSnapshot(good, g, R"({"eval_seeds": "5,9", "eval_cameras": 1})");
  stages::RenderOptions o = Metrics(dir / "out", "fidelity", 16);
  o.network = bad.string();
  try {
    stages::Render::Run(o);
    ADD_FAILURE() << "a bad recorded eval_seeds was used";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), bad.string());
    EXPECT_NE(std::string(e.what()).find("eval_seeds"), std::string::npos) << e.what();
  }
  o.network = good.string();
  stages::Render::Run(o);
  const Json line = LastMetricLine(good.parent_path() / "metric-fidelity.jsonl");
  EXPECT_EQ(line.at("eval_seeds"), "5,9");
  EXPECT_EQ(line.at("num_views"), 2);
}

// Starts a new peak (VmHWM) at the current resident memory; false where Linux does not offer it.
bool ResetPeakRss() {
  std::ofstream clear("/proc/self/clear_refs");
  clear << "5";
  clear.flush();
  return static_cast<bool>(clear);
}

// The distribution metrics stream their images: memory does not grow with the number of samples.
// Kept as images, 480 samples at 64 px would hold 3 x 480 x 49 KB = 70 MB (reals, fakes, swaps).
TEST_F(AppTest, DistributionMetricsMemoryDoesNotGrowWithTheSampleCount) {
  if (!ResetPeakRss()) GTEST_SKIP() << "no /proc/self/clear_refs: the peak cannot be measured";
  // A data set of 480 reals: the test data set's 4 images under 120 names each.
  test::TempDir dir;
  const fs::path data = *root_ / "data", many = dir / "many";
  fs::create_directories(many / "images");
  Json labels = Json::parse(ReadText(data / "dataset.json"));
  Json manifest = Json::parse(ReadText(data / "manifest.json"));
  const Json source_labels = labels["labels"], source_entries = manifest["entries"];
  labels["labels"] = Json::array();
  manifest["entries"] = Json::array();
  for (size_t k = 0; k < 480; ++k) {
    const size_t i = k % source_labels.size();
    const std::string name = "images/" + std::to_string(k) + ".png";
    fs::copy_file(data / source_labels[i][0].get<std::string>(), many / name);
    labels["labels"].push_back({name, source_labels[i][1]});
    Json entry = source_entries[i];
    entry["image"] = name;
    manifest["entries"].push_back(entry);
  }
  manifest["has_masks"] = false;
  manifest["has_segs"] = false;
  std::ofstream(many / "dataset.json") << labels.dump();
  std::ofstream(many / "manifest.json") << manifest.dump();
  fs::copy_file(data / "latents.npy", many / "latents.npy");

  auto peak_growth_mb = [&](int samples, Json* line) {
    stages::RenderOptions o = Metrics(dir / "out", "fid,fid_swap", 64);
    o.data = many.string();
    o.num_samples = samples;
    EXPECT_TRUE(ResetPeakRss());
    const double before = PeakRssMb();  // the resident memory now
    stages::Render::Run(o);
    *line = LastMetricLine(*root_ / "run" / "metric-fd_builtin.jsonl");
    return line->at("peak_rss_mb").get<double>() - before;
  };
  Json small, large;
  peak_growth_mb(48, &small);  // warms up the allocator and the thread pools
  const double growth_small = peak_growth_mb(48, &small);
  const double growth_large = peak_growth_mb(480, &large);
  EXPECT_EQ(large.at("num_gen").get<int>(), 480);
  EXPECT_TRUE(std::isfinite(large.at("results").at("fd_builtin_swap").get<double>()));
  EXPECT_LT(growth_large - growth_small, 12.0)
      << "peak memory grew by " << growth_small << " MB for 48 samples and " << growth_large
      << " MB for 480";
}

TEST_F(AppTest, BadSnapshotsAndSeedListsAreRefused) {
  stages::RenderOptions o = Render(fs::temp_directory_path());
  o.seeds = "3-1";
  try {
    o.Check();
    FAIL();
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "seeds");
  }
  o = Render(fs::temp_directory_path());
  o.metrics = "fid,kid";
  EXPECT_THROW(o.Check(), OptionError);
  o = Render(fs::temp_directory_path());
  o.network = "/nonexistent/snap.pt";
  try {
    stages::Render::Run(o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/snap.pt"), std::string::npos);
  }
  test::TempDir dir;
  std::ofstream(dir / "junk.pt") << "not a snapshot";
  o.network = (dir / "junk.pt").string();
  EXPECT_THROW(stages::Render::Run(o), Error);
  o.network = dir.path().string();  // a folder without snapshots
  EXPECT_THROW(stages::Render::Run(o), InputError);
  o = Render(fs::temp_directory_path());
  o.device = "cuda:x";
  EXPECT_THROW(stages::Render::Run(o), OptionError);
  if (!test::CudaSkipReason().empty()) {
    o.device = "cuda";
    EXPECT_THROW(stages::Render::Run(o), OptionError);  // no CUDA kernels or device: says so
  }
}

}  // namespace
}  // namespace gh
