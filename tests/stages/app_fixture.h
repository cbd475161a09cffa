#pragma once
// The fixture of render_swap_test.cpp and render_metrics_test.cpp: one tiny training run (a few
// steps: a real snapshot) shared by every test of a file, and render options on it.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "base/fileio.h"
#include "model/fixture.h"
#include "model/train.h"
#include "stages/render.h"
#include "stages/train.h"
#include "test_util.h"

namespace gh::test {

namespace fs = std::filesystem;

// The last line of a run folder's metric-<name>.jsonl, parsed.
inline Json LastMetricLine(const fs::path& jsonl) {
  const std::string text = ReadText(jsonl);
  return Json::parse(text.substr(text.rfind('\n', text.size() - 2) + 1));
}

// One tiny training run per test suite (a temporary folder named after the suite).
class AppFixture : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string suite = ::testing::UnitTest::GetInstance()->current_test_suite()->name();
    root_ = new fs::path(fs::temp_directory_path() /
                         ("gh_" + suite + "_" + std::to_string(::getpid())));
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
  static inline fs::path* root_ = nullptr;
  static inline std::string* snapshot_ = nullptr;
};

}  // namespace gh::test
