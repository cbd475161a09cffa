// End to end: Makefile.pipeline with the `tiny` profile on the built tools (SKIP_BUILD=1), every
// stage's outputs and figures checked, then the rerun behaviour (`make -n` does nothing after a
// finished run; touching an input redoes only what depends on it). The Slurm scripts are tested on
// a real cluster in tests/farm.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "test_util.h"

namespace fs = std::filesystem;
using Json = nlohmann::json;

namespace {

Json ReadJsonFile(const fs::path& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  return Json::parse(in);
}

// The last line of a .jsonl file, parsed.
Json LastJsonLine(const fs::path& path, int* lines = nullptr) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::string line, last;
  int n = 0;
  while (std::getline(in, line)) {
    if (!line.empty()) {
      last = line;
      ++n;
    }
  }
  if (lines) *lines = n;
  return last.empty() ? Json() : Json::parse(last);
}

std::string Make(const fs::path& out, const std::string& args) {
  return "make --no-print-directory -C '" GH_SOURCE_DIR
         "' -f Makefile.pipeline PROFILE=tiny OUT='" +
         out.string() + "' BUILD='" GH_BINARY_DIR "' SKIP_BUILD=1 " + args + " 2>&1";
}

void ExpectFile(const fs::path& path) {
  EXPECT_TRUE(fs::is_regular_file(path)) << "missing " << path;
  if (fs::is_regular_file(path)) {
    EXPECT_GT(fs::file_size(path), 0u) << path;
  }
}

TEST(PipelineTest, TinyProfileRunsEveryStageAndRerunsOnlyWhatIsStale) {
  if (gh::test::RunCommand("command -v make >/dev/null") != 0) GTEST_SKIP() << "make not found";
  gh::test::TempDir dir;
  const fs::path out = dir / "out";
  std::string log;
  ASSERT_EQ(gh::test::RunCommand(Make(out, ""), &log), 0) << log;
  EXPECT_NE(log.find("pipeline (tiny) finished. Look at:"), std::string::npos) << log;

  // 1. templates
  for (const char* f : {"face.obj", "hair.obj", "manifest.json", "preview.png"})
    ExpectFile(out / "templates" / f);
  // 2. captures: one folder per subject
  for (int s = 0; s < 3; ++s) {
    ExpectFile(out / "captures" / ("subject_00" + std::to_string(s)) / "manifest.json");
  }
  // 3. fits: each one improves the silhouette overlap and flips no face
  for (int s = 0; s < 3; ++s) {
    const std::string stem = "subject_00" + std::to_string(s);
    ExpectFile(out / "fits" / (stem + ".ply"));
    ExpectFile(out / "fits" / (stem + ".overlay.png"));
    const Json fit = ReadJsonFile(out / "fits" / (stem + ".fit.json"));
    EXPECT_EQ(fit.at("format"), "3dgh.hair_fit_report");
    EXPECT_GT(fit.at("mean_iou_after").get<double>(), fit.at("mean_iou_before").get<double>() + 0.1)
        << stem;
    EXPECT_EQ(fit.at("flipped_faces").get<int>(), 0) << stem;
  }
  // 4. PCA: 32 components over the 3 fits, 2 of them with variance
  const Json pca = ReadJsonFile(out / "pca" / "pca.json");
  EXPECT_EQ(pca.at("num_components").get<int>(), 32);
  EXPECT_EQ(pca.at("num_subjects").get<int>(), 3);
  EXPECT_EQ(pca.at("num_valid_components").get<int>(), 2);
  // 5. teacher: two shards merged into 12 subjects x 2 views
  const Json labels = ReadJsonFile(out / "dataset" / "dataset.json");
  EXPECT_EQ(labels.at("labels").size(), 24u);
  ExpectFile(out / "dataset" / "latents.npy");
  ExpectFile(out / "teacher-shards" / "shard_0" / "preview.png");
  // 6. train: stats per tick with finite losses, fidelity metrics, a snapshot, grids
  int ticks = 0;
  const Json stats = LastJsonLine(out / "run" / "stats.jsonl", &ticks);
  EXPECT_EQ(ticks, 3);  // 24 steps of 2 images at 0.016 kimg per tick
  EXPECT_DOUBLE_EQ(stats.at("kimg").get<double>(), 0.048);
  EXPECT_TRUE(std::isfinite(stats.at("G/total").get<double>()));
  EXPECT_TRUE(std::isfinite(stats.at("D/loss").get<double>()));
  ExpectFile(out / "run" / "network-snapshot-000000.pt");
  ExpectFile(out / "run" / "fakes000000.png");
  ExpectFile(out / "run" / "training_options.json");
  // 7. render, exports, swap
  ExpectFile(out / "render" / "contact_sheet.png");
  for (const char* f : {"yaw+000_rgb.png", "yaw+000_seg.png", "yaw+000_normals.png",
                        "yaw+000_depth.exr", "gaussians_all.ply", "gaussians_hair.ply",
                        "gaussians_face.ply", "hair_mesh.obj", "face_mesh.obj"}) {
    ExpectFile(out / "render" / "seed0000" / f);
  }
  for (int i = 0; i < 4; ++i) {
    ExpectFile(out / "render" / "seed0001" / "turntable" /
               ("frame_000" + std::to_string(i) + ".png"));
  }
  ExpectFile(out / "swap" / "face0000_hair0002" / "swap_grid.png");
  ExpectFile(out / "swap" / "face0000_hair0002" / "lerp_hair.png");
  // The viewer pages, when this build has the page bundle (it needs Node.js).
  if (fs::is_regular_file(fs::path(GH_BINARY_DIR) / "viewer" / "dist" / "index.html")) {
    for (const char* stage : {"render", "swap"}) {
      ExpectFile(out / stage / "viewer" / "index.html");
      ExpectFile(out / stage / "viewer" / "heads.json");
    }
    ExpectFile(out / "swap" / "face0000_hair0002" / "face_source_gaussians_all.ply");
    EXPECT_NE(log.find("python3 -m http.server"), std::string::npos);
  }
  // 8. evaluation: metrics appended to the run folder, in the built-in feature space
  const Json fd = LastJsonLine(out / "run" / "metric-fd_builtin.jsonl");
  for (const char* k :
       {"fd_builtin_all", "fd_builtin_front", "fd_builtin_back", "fd_builtin_swap"}) {
    ASSERT_TRUE(fd.at("results").contains(k)) << k;
    const double v = fd.at("results").at(k).get<double>();
    EXPECT_TRUE(std::isfinite(v) && v >= 0.0) << k << " = " << v;
  }
  const Json fidelity = LastJsonLine(out / "run" / "metric-fidelity.jsonl");
  EXPECT_EQ(fidelity.at("metric"), "fidelity");
  const double psnr = fidelity.at("results").at("psnr").get<double>();
  EXPECT_TRUE(psnr > 3.0 && psnr < 60.0) << psnr;
  // The evaluate stage (the last line) scored the tiny train profile's held-out set, 2 x 2.
  EXPECT_EQ(fidelity.at("eval_seeds"), "1000000-1000001");
  EXPECT_EQ(fidelity.at("eval_cameras"), 2);
  EXPECT_EQ(fidelity.at("num_views"), 4);

  // A finished run is up to date.
  ASSERT_EQ(gh::test::RunCommand(Make(out, "-n"), &log), 0) << log;
  EXPECT_NE(log.find("Nothing to be done"), std::string::npos) << log;
  EXPECT_EQ(log.find("tools/"), std::string::npos) << log;

  // A newer PCA redoes training and what follows it, not the fits or the teacher data.
  fs::last_write_time(out / "pca" / "pca.json", fs::file_time_type::clock::now());
  ASSERT_EQ(gh::test::RunCommand(Make(out, "-n"), &log), 0) << log;
  EXPECT_NE(log.find("tools/train"), std::string::npos) << log;
  EXPECT_NE(log.find("tools/render"), std::string::npos) << log;
  EXPECT_NE(log.find("tools/swap"), std::string::npos) << log;
  EXPECT_EQ(log.find("tools/fit-hair"), std::string::npos) << log;
  EXPECT_EQ(log.find("tools/make-dataset"), std::string::npos) << log;
  EXPECT_EQ(log.find("tools/build-pca"), std::string::npos) << log;
}

// An unknown profile stops make before any stage, in one line that names the profiles there are.
TEST(PipelineTest, UnknownProfileIsOneLineNamingTheProfiles) {
  if (gh::test::RunCommand("command -v make >/dev/null") != 0) GTEST_SKIP() << "make not found";
  std::string log;
  const int rc = gh::test::RunCommand(
      "env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL make --no-print-directory -C '" GH_SOURCE_DIR
      "' -f Makefile.pipeline PROFILE=nosuch SKIP_BUILD=1 -n 2>&1",
      &log);
  EXPECT_NE(rc, 0);
  EXPECT_EQ(std::count(log.begin(), log.end(), '\n'), 1) << log;
  EXPECT_NE(log.find("PROFILE=nosuch: no such profile"), std::string::npos) << log;
  EXPECT_NE(log.find("tiny, quick, cpu, paper"), std::string::npos) << log;
}

}  // namespace
