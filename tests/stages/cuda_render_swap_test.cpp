// render on the GPU: a snapshot trained on either device renders the same heads on the CPU and on
// CUDA (RGB, alpha, labels, depth), and render/swap accept --device cuda. Skipped, with the
// reason, without a CUDA build or device.
#include <gtest/gtest.h>

#include <filesystem>

#include "base/camera.h"
#include "cuda_skip.h"
#include "model/fixture.h"
#include "model/head_renderer.h"
#include "model/train.h"
#include "stages/render.h"
#include "stages/swap.h"
#include "stages/train.h"
#include "test_util.h"

namespace gh {
namespace {

namespace fs = std::filesystem;

double MeanAbsDiff(const Image& a, const Image& b) {
  EXPECT_EQ(a.data.size(), b.data.size());
  double sum = 0;
  for (size_t i = 0; i < a.data.size(); ++i) sum += std::abs(a.data[i] - b.data[i]);
  return sum / std::max<size_t>(1, a.data.size());
}

TEST(CudaApp, SnapshotRendersTheSameOnBothDevices) {
  GH_REQUIRE_CUDA();
  test::TempDir dir;
  test::WriteTestInputs(dir.path() / "in", 2, 2, 32);
  for (const std::string trained_on : {"cpu", "cuda"}) {
    model::TrainOptions o =
        test::TinyTrainOptions(dir.path() / "in", (dir / ("run_" + trained_on)).string());
    o.device = trained_on;
    o.total_kimg = 0.006;  // three steps of batch 2
    o.kimg_per_tick = 0.002;
    o.snapshot_ticks = 100;
    stages::Train::Run(o);
    const std::string snapshot = model::FindLatestSnapshot(o.out);
    ASSERT_FALSE(snapshot.empty());
    model::HeadRenderer cpu(snapshot, "cpu", 2), gpu(snapshot, "cuda", 2);
    const std::vector<Camera> cameras = {OrbitCamera(0.0, 0.0), OrbitCamera(90.0, 10.0)};
    const auto [wh_c, wf_c] = cpu.MapSeeds({3, 5}, 0.7);
    const auto [wh_g, wf_g] = gpu.MapSeeds({3, 5}, 0.7);
    EXPECT_LT((wh_c - wh_g.cpu()).abs().max().item<double>(), 1e-4);
    const auto views_c = cpu.RenderViews(cpu.Synthesize(wh_c, wf_c, 1.0), 1, cameras, 48, true);
    const auto views_g = gpu.RenderViews(gpu.Synthesize(wh_g, wf_g, 1.0), 1, cameras, 48, true);
    ASSERT_EQ(views_c.size(), views_g.size());
    for (size_t v = 0; v < views_c.size(); ++v) {
      // float32 on both sides: the GPU's exp and summation order move values by ~1e-6; a
      // Gaussian at the 1/255 cut can flip a pixel by ~4e-3.
      EXPECT_LT(MeanAbsDiff(views_c[v].rgb, views_g[v].rgb), 1e-3) << trained_on << " view " << v;
      EXPECT_LT(MeanAbsDiff(views_c[v].alpha, views_g[v].alpha), 1e-3) << trained_on;
      EXPECT_LT(MeanAbsDiff(views_c[v].depth, views_g[v].depth), 1e-2) << trained_on;
      size_t same = 0;
      for (size_t i = 0; i < views_c[v].seg.data.size(); ++i) {
        same += views_c[v].seg.data[i] == views_g[v].seg.data[i];
      }
      EXPECT_GE(same, views_c[v].seg.data.size() * 99 / 100) << trained_on;
    }
  }
}

TEST(CudaApp, RenderToolOptionsAcceptCuda) {
  GH_REQUIRE_CUDA();
  test::TempDir dir;
  test::WriteTestInputs(dir.path() / "in", 1, 2, 32);
  model::TrainOptions t = test::TinyTrainOptions(dir.path() / "in", (dir / "run").string());
  t.device = "cuda:0";
  t.total_kimg = 0.004;
  t.kimg_per_tick = 0.002;
  stages::Train::Run(t);
  stages::RenderOptions o;
  o.network = (dir / "run").string();
  o.seeds = "3";
  o.yaws = "0";
  o.res = 40;
  o.out = (dir / "out").string();
  o.device = "cuda";
  stages::Render::Run(o);
  EXPECT_TRUE(fs::exists(dir / "out" / "seed0003" / "yaw+000_rgb.png"));
  o.device = "cuda:99";
  EXPECT_THROW(stages::Render::Run(o), OptionError);
}

}  // namespace
}  // namespace gh
