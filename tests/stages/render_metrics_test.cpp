// render --metrics on a tiny trained generator: the metric files, the fidelity protocol, memory and
// bad inputs.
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
#include "io/formats.h"
#include "model/fixture.h"
#include "model/head_renderer.h"
#include "model/train.h"
#include "stages/render.h"
#include "stages/train.h"
#include "test_util.h"

namespace gh {
namespace {

namespace fs = std::filesystem;
using test::LastMetricLine;
using MetricsTest = test::AppFixture;

TEST_F(MetricsTest, MetricsAreAppendedToTheRunFolder) {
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
TEST_F(MetricsTest, TrainAndRenderMeasureFidelityAlike) {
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
TEST_F(MetricsTest, FidelityOfARunWithoutAHeldOutSetUsesTheDefaultSet) {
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
TEST_F(MetricsTest, FidelityReadsTheRunsRecordedHeldOutSet) {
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
TEST_F(MetricsTest, DistributionMetricsMemoryDoesNotGrowWithTheSampleCount) {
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

TEST_F(MetricsTest, BadSnapshotsAndSeedListsAreRefused) {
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
