// Training on the GPU: a short reconstruction run follows the CPU run's loss curve, and a
// snapshot written on one device loads and renders the same on the other. Skipped, with the
// reason, without a CUDA build or device.
#include <gtest/gtest.h>

#include <fstream>

#include "cuda_skip.h"
#include "fixture.h"
#include "model/train.h"
#include "test_util.h"

namespace gh::model {
namespace {

TrainOptions ShortRun(const fs::path& inputs, const fs::path& out, const std::string& device) {
  TrainOptions o = test::TinyTrainOptions(inputs, out.string());
  o.device = device;
  o.adversarial = false;  // reconstruction only: deterministic apart from float rounding
  o.threads = 2;
  o.batch = 2;
  o.total_kimg = 0.04;     // 20 steps
  o.kimg_per_tick = 0.01;  // 4 stats lines
  o.snapshot_ticks = 1000;
  o.face_drop_prob = 0.0;
  return o;
}

TEST(CudaTrain, LossCurveFollowsTheCpuRun) {
  GH_REQUIRE_CUDA();
  test::TempDir dir;
  test::WriteTestInputs(dir.path() / "in", 1, 2, 32);
  Train(ShortRun(dir.path() / "in", dir / "cpu", "cpu"));
  Train(ShortRun(dir.path() / "in", dir / "gpu", "cuda"));
  const auto cpu = test::ReadStats(dir / "cpu" / "stats.jsonl");
  const auto gpu = test::ReadStats(dir / "gpu" / "stats.jsonl");
  ASSERT_EQ(cpu.size(), gpu.size());
  ASSERT_GE(cpu.size(), 3u);
  // Same seed, same data order and latents (drawn on the CPU); what differs is float rounding
  // (summation orders, the GPU's exp) and the synthesis layers' noise inputs, drawn by each
  // device's own generator (their strengths start at 0). First tick within 1%, later ones 10%.
  for (size_t i = 0; i < cpu.size(); ++i) {
    for (const char* key : {"G/rgb", "G/mask", "G/seg"}) {
      const double a = cpu[i][key], b = gpu[i][key];
      EXPECT_NEAR(b, a, (i == 0 ? 0.01 : 0.1) * std::abs(a)) << key << " tick " << i;
    }
  }
  // And the GPU run learns too.
  EXPECT_LT(double(gpu.back()["G/rgb"]), double(gpu.front()["G/rgb"]));
}

TEST(CudaTrain, SnapshotWrittenOnOneDeviceRendersOnTheOther) {
  GH_REQUIRE_CUDA();
  test::TempDir dir;
  test::WriteTestInputs(dir.path() / "in", 1, 2, 32);
  for (const std::string written_on : {"cpu", "cuda"}) {
    TrainOptions o = ShortRun(dir.path() / "in", dir / ("run_" + written_on), written_on);
    o.total_kimg = 0.004;  // 2 steps, one snapshot at the end
    const TrainSummary s = Train(o);
    ASSERT_FALSE(s.last_snapshot.empty());
    Generator on_cpu = LoadGenerator(s.last_snapshot, torch::kCPU);
    Generator on_gpu = LoadGenerator(s.last_snapshot, torch::kCUDA);
    // Every parameter loads bit for bit onto either device.
    const auto pc = on_cpu->named_parameters(), pg = on_gpu->named_parameters();
    ASSERT_EQ(pc.size(), pg.size());
    for (const auto& p : pc) {
      EXPECT_TRUE(pg[p.key()].device().is_cuda());
      EXPECT_TRUE(torch::equal(p.value(), pg[p.key()].cpu())) << written_on << " " << p.key();
    }
  }
}

}  // namespace
}  // namespace gh::model
