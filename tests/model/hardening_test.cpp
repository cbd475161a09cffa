// Training runs that survive faults (issue 22): resume edge cases, stats without repeated ticks,
// stale temporaries, corrupt snapshots refused with one line, a full disk, and divergence.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <functional>
#include <limits>
#include <set>

#include "base/error.h"
#include "fixture.h"
#include "model/snapshot_io.h"
#include "model/train.h"
#include "test_util.h"

namespace gh::model {
namespace {

std::vector<Json> ReadLines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<Json> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(Json::parse(line));
  return lines;
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class TrainHardening : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    test::WriteTestInputs(dir_->path() / "in", 2, 2, 32);
  }
  static void TearDownTestSuite() { delete dir_; }
  static TrainOptions Options(const std::string& run) {
    TrainOptions o = test::TinyTrainOptions(dir_->path() / "in", (dir_->path() / run).string());
    o.total_kimg = 0.006;  // 3 steps of 2
    o.kimg_per_tick = 0.002;
    o.snapshot_ticks = 3;
    return o;
  }
  static test::TempDir* dir_;
};
test::TempDir* TrainHardening::dir_ = nullptr;

// A killed run had written ticks past its last snapshot; --resume drops them, then continues:
// every tick appears once, in order. A stale snapshot temporary is removed.
TEST_F(TrainHardening, ResumeRepeatsNoTickAndRemovesStaleTemporaries) {
  TrainOptions o = Options("resume");
  Train(o);
  const fs::path stats = fs::path(o.out) / "stats.jsonl";
  ASSERT_EQ(ReadLines(stats).size(), 3u);
  {
    std::ofstream extra(stats, std::ios::app);
    extra << R"({"tick": 4, "step": 4, "kimg": 0.008})"
          << "\n";
    extra << R"({"tick": 5, "step": 5, "kimg": 0.01})"
          << "\n";
  }
  const fs::path stale = fs::path(o.out) / "network-snapshot-000000.pt.tmp4194305_7.pt";
  std::ofstream(stale) << "half a snapshot";
  o.total_kimg = 0.012;
  o.resume = true;
  Train(o);
  EXPECT_FALSE(fs::exists(stale));
  const auto lines = ReadLines(stats);
  ASSERT_EQ(lines.size(), 6u);
  for (size_t i = 0; i < lines.size(); ++i) {
    EXPECT_EQ(lines[i]["tick"].get<int>(), static_cast<int>(i) + 1);
    EXPECT_TRUE(lines[i].contains("G/rgb")) << "line " << i << " is not from a real tick";
  }
}

// --resume before the first snapshot starts a fresh run; a fresh run truncates old stats.
TEST_F(TrainHardening, ResumeWithoutSnapshotStartsFreshAndDoesNotAppend) {
  TrainOptions o = Options("fresh");
  fs::create_directories(o.out);
  std::ofstream(fs::path(o.out) / "stats.jsonl") << R"({"tick": 9, "kimg": 0.5})"
                                                 << "\n";
  o.resume = true;
  const TrainSummary s = Train(o);
  EXPECT_TRUE(fs::exists(s.last_snapshot));
  const auto lines = ReadLines(fs::path(o.out) / "stats.jsonl");
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines.front()["tick"].get<int>(), 1);
}

// A changed byte inside a record fails its CRC: an InputError naming the file, in one line.
TEST_F(TrainHardening, CorruptSnapshotIsOneLineInputError) {
  TrainOptions o = Options("crc");
  const TrainSummary s = Train(o);
  std::string bytes = ReadBytes(s.last_snapshot);
  ASSERT_GT(bytes.size(), 1000u);
  const fs::path bad = dir_->path() / "bad.pt";
  std::set<std::string> reasons;
  for (double where : {0.3, 0.5, 0.7}) {
    std::string changed = bytes;
    for (int k = 0; k < 12; ++k) changed[static_cast<size_t>(where * bytes.size()) + k] ^= 0x5a;
    std::ofstream(bad, std::ios::binary) << changed;
    try {
      LoadGenerator(bad.string());
      ADD_FAILURE() << "a snapshot changed at " << where << " loaded";
    } catch (const InputError& e) {
      EXPECT_EQ(e.path(), bad.string());
      const std::string what = e.what();
      EXPECT_EQ(what.find('\n'), std::string::npos) << what;
      reasons.insert(what);
    }
  }
  EXPECT_FALSE(reasons.empty());
  std::ofstream(bad, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  EXPECT_THROW(LoadGenerator(bad.string()), InputError);
  // Index buffers are checked against what they index, whatever the CRC says.
  Generator g = LoadGenerator(s.last_snapshot);
  g->face_faces[0][0] = g->config().face_vertices + 5;
  EXPECT_THROW(ValidateLoadedGenerator(*g, "x.pt"), InputError);
}

// A snapshot records its run's options (render reads the held-out set from them); a cut file is
// an InputError naming it.
TEST_F(TrainHardening, SnapshotRecordsTheRunsOptions) {
  TrainOptions o = Options("options");
  o.eval_seeds = "7-8";
  const TrainSummary s = Train(o);
  Json recorded;
  LoadGenerator(s.last_snapshot, torch::kCPU, &recorded);
  EXPECT_EQ(recorded.at("eval_seeds"), "7-8");
  EXPECT_EQ(recorded.at("batch"), o.batch);
  const fs::path cut = dir_->path() / "cut.pt";
  const std::string bytes = ReadBytes(s.last_snapshot);
  std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  try {
    LoadGenerator(cut.string(), torch::kCPU, &recorded);
    ADD_FAILURE() << "a cut snapshot gave options";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), cut.string());
  }
}

// A snapshot written elsewhere may record no options (no run options, no error); options that are
// there but not a JSON object are an InputError naming the file.
TEST_F(TrainHardening, SnapshotOptionsMissingOrBad) {
  const TrainSummary s = Train(Options("options_made"));
  Generator g = LoadGenerator(s.last_snapshot);
  const fs::path none = dir_->path() / "none.pt", bad = dir_->path() / "bad_options.pt";
  test::WriteBareSnapshot(none, g, nullptr);
  Json options = Json::array();
  LoadGenerator(none.string(), torch::kCPU, &options);
  EXPECT_EQ(options, Json::object());
  test::WriteBareSnapshot(bad, g, "{\"eval_seeds\": ");
  try {
    LoadGenerator(bad.string(), torch::kCPU, &options);
    ADD_FAILURE() << "options that are not JSON loaded";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), bad.string());
    EXPECT_NE(std::string(e.what()).find("options"), std::string::npos) << e.what();
  }
}

// Identical runs write byte-identical snapshot files (farms compare them by hash).
TEST_F(TrainHardening, IdenticalRunsWriteIdenticalSnapshotFiles) {
  // The same folder both times: the options (with --out) are part of the snapshot.
  const TrainSummary a = Train(Options("same"));
  const std::string first = ReadBytes(a.last_snapshot);
  fs::remove_all(dir_->path() / "same");
  const TrainSummary b = Train(Options("same"));
  EXPECT_TRUE(first == ReadBytes(b.last_snapshot));
  // Both runs of one process may get the same heap addresses, so also check that no memory
  // address (LibTorch keys its optimiser state by them, "0x55d1c3a4b2c0") and no temporary
  // file name is stored.
  for (size_t at = first.find("0x"); at != std::string::npos; at = first.find("0x", at + 2)) {
    size_t hex = 0;
    while (at + 2 + hex < first.size() &&
           std::isxdigit(static_cast<unsigned char>(first[at + 2 + hex])))
      ++hex;
    EXPECT_LT(hex, 8u) << "an address at byte " << at;
  }
  EXPECT_NE(first.find("archive/data.pkl"), std::string::npos);
  EXPECT_EQ(first.find(".tmp"), std::string::npos);
}

// A full disk at the snapshot: an Error saying so with the final path, no temporary left.
TEST_F(TrainHardening, FullDiskAtTheSnapshotIsAClearError) {
  const TrainSummary probe = Train(Options("probe"));
  const auto snapshot_kb = static_cast<int>(fs::file_size(probe.last_snapshot) / 1024);
  test::SmallTmpfs disk(std::max(64, snapshot_kb / 2));
  if (!disk.mounted()) GTEST_SKIP() << disk.why();
  TrainOptions o = Options("unused");
  o.out = (disk / "run").string();
  try {
    Train(o);
    ADD_FAILURE() << "a full disk went unnoticed";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no space left on device"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("network-snapshot-"), std::string::npos) << e.what();
  }
  EXPECT_EQ(test::CountTempFiles(disk.path()), 0);
  EXPECT_TRUE(FindLatestSnapshot(o.out).empty());
}

TEST(TrainOptionsRange, NonFiniteAndAbsurdValuesAreRefused) {
  TrainOptions o;
  o.data = o.templates = o.pca = o.out = "x";
  const double inf = std::numeric_limits<double>::infinity();
  for (auto [field, set] : std::vector<std::pair<std::string, std::function<void(TrainOptions*)>>>{
           {"total_kimg", [&](TrainOptions* t) { t->total_kimg = inf; }},
           {"total_kimg", [](TrainOptions* t) { t->total_kimg = 1e30; }},
           {"kimg_per_tick", [&](TrainOptions* t) { t->kimg_per_tick = inf; }},
           {"g_lr", [](TrainOptions* t) { t->g_lr = 1e30; }},
           {"face_offset_clamp_mm", [&](TrainOptions* t) { t->face_offset_clamp_mm = inf; }},
           {"balance_hair_colour", [](TrainOptions* t) { t->balance_hair_colour = -0.5; }},
           {"balance_hair_colour", [](TrainOptions* t) { t->balance_hair_colour = std::nan(""); }},
           {"balance_bandwidth", [](TrainOptions* t) { t->balance_bandwidth = 0.001; }},
           {"balance_until_kimg", [](TrainOptions* t) { t->balance_until_kimg = std::nan(""); }},
           {"balance_until_kimg", [](TrainOptions* t) { t->balance_until_kimg = 1e30; }},
       }) {
    TrainOptions bad = o;
    set(&bad);
    try {
      bad.Check();
      ADD_FAILURE() << "accepted bad " << field;
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), field);
    }
  }
}

}  // namespace
}  // namespace gh::model
