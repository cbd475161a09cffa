// The train executable under faults (issue 22): a run whose loss turns NaN stops with a clear error
// and keeps its last good snapshot; a run killed at each of its renames resumes to the weights of
// an unbroken run, and nothing temporary is read or left behind.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <functional>
#include <regex>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "base/error.h"
#include "base/image.h"
#include "base/npy.h"
#include "base/test_fault.h"
#include "fixture.h"
#include "model/archive_check.h"
#include "model/snapshot_io.h"
#include "model/train.h"
#include "test_util.h"

namespace gh::model {
namespace {

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

int64_t SnapshotStep(const std::string& snapshot) {
  torch::serialize::InputArchive archive = OpenCheckedArchive(snapshot);
  c10::IValue step;
  if (!archive.try_read("step", step) || !step.isInt()) return -1;
  return step.toInt();
}

// The EMA generators of two snapshots have the same parameters, bit for bit.
void ExpectSameGenerator(const std::string& a, const std::string& b) {
  Generator ga = LoadGenerator(a), gb = LoadGenerator(b);
  auto pa = ga->named_parameters();
  for (auto& p : gb->named_parameters())
    EXPECT_TRUE(torch::equal(p.value(), pa[p.key()])) << p.key() << " differs";
}

std::string ReadBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void WriteBytes(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// `bytes` with the CRC-32 of every stored record recomputed, as a crafted file has them.
std::string WithFixedCrcs(std::string bytes) {
  for (const ZipRecord& r : ReadStoredZipRecords("crafted", bytes, /*check_crc=*/false)) {
    const std::string held = RecordBytes(bytes, r);
    const uint32_t crc = Crc32(reinterpret_cast<const unsigned char*>(held.data()), held.size());
    for (size_t at : {r.local_header + 14, r.directory_entry + 16})
      for (int i = 0; i < 4; ++i) bytes[at + i] = static_cast<char>((crc >> (8 * i)) & 0xff);
  }
  return bytes;
}

// `bytes` with the first `from` in the record whose name ends in `record` replaced by `to` (the
// same length) and the CRCs recomputed; "" when there is no such text.
std::string WithEdit(const std::string& bytes, const std::string& record, const std::string& from,
                     const std::string& to) {
  std::string changed = bytes;
  for (const ZipRecord& r : ReadStoredZipRecords("unbroken", bytes)) {
    if (r.name.size() < record.size() ||
        r.name.compare(r.name.size() - record.size(), record.size(), record) != 0)
      continue;
    const size_t at = bytes.substr(r.offset, r.size).find(from);
    if (at == std::string::npos) continue;
    changed.replace(r.offset + at, from.size(), to);
    return WithFixedCrcs(changed);
  }
  return "";
}

// Every tick of stats.jsonl once, in order, 1 to `ticks`.
void ExpectTicks(const fs::path& run, int ticks) {
  const auto lines = test::ReadStats(run / "stats.jsonl");
  ASSERT_EQ(lines.size(), static_cast<size_t>(ticks));
  for (int i = 0; i < ticks; ++i) EXPECT_EQ(lines[i]["tick"].get<int>(), i + 1);
}

class TrainToolFaults : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir();
    test::WriteTestInputs(dir_->path() / "in", 2, 2, 32);
    std::string out;
    unbroken_rc_ = test::RunCommand(TrainCommand("unbroken"), &out);
    unbroken_log_ = out;
  }
  static void TearDownTestSuite() { delete dir_; }
  void SetUp() override { ASSERT_EQ(unbroken_rc_, 0) << unbroken_log_; }

  static fs::path Run(const std::string& name) { return dir_->path() / name; }
  // The train tool on the tiny model in run folder `name` (its options as a --config file): 6
  // steps of 2 images, a tick per step, a snapshot every 2 ticks (after steps 2, 4 and 6).
  static std::string TrainCommand(const std::string& name, const fs::path& out = {}) {
    TrainOptions o = test::TinyTrainOptions(dir_->path() / "in",
                                            out.empty() ? Run(name).string() : out.string());
    o.total_kimg = 0.012;
    o.kimg_per_tick = 0.002;
    o.snapshot_ticks = 2;
    const fs::path config = dir_->path() / (name + ".json");
    WriteJsonAtomic(config, Json(o));
    return std::string(GH_BINARY_DIR) + "/tools/train --config " + config.string();
  }
  static std::string Unbroken() { return FindLatestSnapshot(Run("unbroken").string()); }

  static test::TempDir* dir_;
  static int unbroken_rc_;
  static std::string unbroken_log_;
};
test::TempDir* TrainToolFaults::dir_ = nullptr;
int TrainToolFaults::unbroken_rc_ = -1;
std::string TrainToolFaults::unbroken_log_;

// A NaN G loss at step 3 (by the test-only fault hook): exit 1 naming the step, the loss and the
// snapshot of step 2, which is still the newest, whole and loadable; no broken or temporary file.
// --resume from it ends with the unbroken run's weights.
TEST_F(TrainToolFaults, NanLossStopsNamingTheStepAndKeepsTheLastGoodSnapshot) {
  const std::string train = TrainCommand("nan");
  std::string out;
  const int rc = test::RunCommand(std::string(kTestFaultNanLossAtStep) + "=3 " + train, &out);
  EXPECT_EQ(rc, kExitFailure) << out;
  const std::string snapshot = FindLatestSnapshot(Run("nan").string());
  ASSERT_FALSE(snapshot.empty()) << out;
  EXPECT_TRUE(Has(out, "training diverged at step 3: the G loss is not finite")) << out;
  EXPECT_TRUE(Has(out, "the newest snapshot is " + snapshot)) << out;
  EXPECT_FALSE(Has(out, "frame #")) << out;
  EXPECT_EQ(SnapshotStep(snapshot), 2);
  Generator g = LoadGenerator(snapshot);
  EXPECT_TRUE(AllFinite(*g));
  EXPECT_EQ(test::CountTempFiles(Run("nan")), 0);
  ExpectTicks(Run("nan"), 3);  // ticks of steps 1 to 3; step 4 never ended
  ASSERT_EQ(test::RunCommand(train + " --resume", &out), 0) << out;
  EXPECT_TRUE(Has(out, "resumed from " + snapshot + " at step 2")) << out;
  EXPECT_EQ(SnapshotStep(FindLatestSnapshot(Run("nan").string())), 6);
  ExpectSameGenerator(Unbroken(), FindLatestSnapshot(Run("nan").string()));
  ExpectTicks(Run("nan"), 6);
}

// Killed (SIGKILL) at its n-th rename for every n: what is in the run folder is whole (a snapshot
// loads, the temporary of the killed rename is not taken for one), and `--resume` ends with the
// unbroken run's weights, every tick once and no temporary left.
TEST_F(TrainToolFaults, KilledAtEveryRenameResumesToTheUnbrokenWeights) {
  if (test::KilledAtRename(1).empty()) GTEST_SKIP() << "strace is not installed";
  const fs::path run = Run("kill");
  int killed = 0;
  for (int n = 1; n < 60; ++n) {
    fs::remove_all(run);
    const std::string train = TrainCommand("kill");
    std::string out;
    const int rc = test::RunCommand(test::KilledAtRename(n) + train, &out);
    if (rc == 0) break;
    ++killed;
    SCOPED_TRACE("killed at rename " + std::to_string(n));
    const std::string snapshot = FindLatestSnapshot(run.string());
    if (!snapshot.empty()) {
      EXPECT_NO_THROW(LoadGenerator(snapshot));
    }
    ASSERT_EQ(test::RunCommand(train + " --resume", &out), 0) << out;
    EXPECT_EQ(test::CountTempFiles(run), 0);
    ExpectTicks(run, 6);
    ExpectSameGenerator(Unbroken(), FindLatestSnapshot(run.string()));
  }
  EXPECT_GT(killed, 5) << "fewer renames than the run makes";
}

// render and swap on the run's snapshot, killed at each of their renames, then rerun: the rerun
// ends with the unbroken run's files (EXR depth maps hold their write time: they need only
// exist). Not checked: that the rerun removes the killed run's temporaries from the seed folders;
// render and swap do not yet (libcore/app/stages.cpp, RemoveStaleTemps per folder written).
TEST_F(TrainToolFaults, RenderAndSwapKilledAtEveryRenameRerunWhole) {
  if (test::KilledAtRename(1).empty()) GTEST_SKIP() << "strace is not installed";
  const std::string tools = std::string(GH_BINARY_DIR) + "/tools/";
  const std::vector<std::string> varying = {".run.json", ".exr"};
  const std::pair<std::string, std::string> runs[] = {{"render", " --seeds 0 --turntable 2"},
                                                      {"swap", " --face-seed 0 --hair-seed 1"}};
  for (const auto& [tool, args] : runs) {
    const std::string command = tools + tool + " --network " + Unbroken() + args +
                                " --res 32 --yaws 0,90 --threads 1 --out " + Run(tool).string();
    EXPECT_GT(test::ExpectRerunAfterEveryKillIsWhole(command, Run(tool), varying, true), 2) << tool;
  }
}

// A snapshot with 12 bytes changed (render segfaulted in FaceNormals on one), or whose CRCs
// match but whose face indices point past the vertices: exit 3, one line naming the file, no
// image written.
TEST_F(TrainToolFaults, RenderRefusesCorruptSnapshotsInOneLine) {
  const std::string bytes = ReadBytes(Unbroken());
  std::vector<std::pair<fs::path, std::string>> cases;
  for (double where : {0.3, 0.5, 0.7}) {
    std::string changed = bytes;
    for (int k = 0; k < 12; ++k) changed[static_cast<size_t>(where * bytes.size()) + k] ^= 0x5a;
    cases.push_back({Run("changed" + std::to_string(static_cast<int>(where * 10)) + ".pt"), ""});
    WriteBytes(cases.back().first, changed);
  }
  {
    Generator g = LoadGenerator(Unbroken());
    g->face_faces[0][0] = g->config().face_vertices + 5;
    cases.push_back({Run("bad_index.pt"), "face_faces"});
    test::WriteBareSnapshot(cases.back().first, g, nullptr);
  }
  for (const auto& [snapshot, reason] : cases) {
    std::string out;
    const fs::path render = Run("render_bad");
    EXPECT_EQ(
        test::RunCommand(std::string(GH_BINARY_DIR) + "/tools/render --network " +
                             snapshot.string() + " --seeds 0 --res 32 --out " + render.string(),
                         &out),
        kExitBadInput)
        << out;
    EXPECT_TRUE(Has(out, snapshot.string()) && Has(out, reason)) << out;
    EXPECT_LE(std::count(out.begin(), out.end(), '\n'), 3) << out;
    EXPECT_TRUE(!fs::exists(render) || test::FolderFiles(render).empty()) << snapshot;
  }
}

// Crafted files (CRCs recomputed after the change) that LibTorch's loader would read as something
// else or recurse on without end (the two fuzz_snapshot finds, exit 139 before the fix): refused
// before LibTorch reads them, exit 3 in one line naming the file and the reason.
TEST_F(TrainToolFaults, RenderRefusesCraftedSnapshotsBeforeLibTorchReadsThem) {
  const std::string bytes = ReadBytes(Unbroken());
  std::vector<std::tuple<std::string, std::string, std::string>> cases;  // name, bytes, reason
  cases.push_back({"global",
                   WithEdit(bytes, "data.pkl", "_rebuild_tensor_v2\n", "_rebuild_tensor_v3\n"),
                   "unknown class 'torch._utils _rebuild_tensor_v3'"});
  cases.push_back({"opcode", WithEdit(bytes, "data.pkl", "\nModule\nq", "\nModule\n,"),
                   "unexpected opcode 0x2c"});
  cases.push_back({"grammar", WithEdit(bytes, ".py", " : Tensor\n", " : Tensxr\n"),
                   "is not a module declaration"});
  cases.push_back({"undefined", WithEdit(bytes, ".py", "___torch_mangle_", "___torch_manglex"),
                   "references undefined class __torch__.___torch_manglex"});
  // A class that references itself: the first stored class file naming another class whose
  // number has as many digits as its own.
  std::string cycle;
  const std::regex file_number(R"(_mangle_(\d+)\.py$)"), reference(R"(_mangle_(\d+)\.Module)");
  for (const ZipRecord& r : ReadStoredZipRecords("unbroken", bytes)) {
    std::smatch own;
    if (r.deflated || !std::regex_search(r.name, own, file_number)) continue;
    const std::string number = own[1].str(), body = RecordBytes(bytes, r);
    for (auto it = std::sregex_iterator(body.begin(), body.end(), reference);
         it != std::sregex_iterator() && cycle.empty(); ++it) {
      const std::string target = (*it)[1].str();
      if (target.size() == number.size() && target != number)
        cycle = WithEdit(bytes, r.name, (*it)[0].str(), "_mangle_" + number + ".Module");
    }
    if (!cycle.empty()) break;
  }
  cases.push_back({"cycle", cycle, "reference each other in a cycle"});
  for (const std::string name : {"crash-6b8010c0c1791efce811308e144fc4b27b92e3ff",
                                 "crash-ca8b2a1f19b8df97de0cdb422a02af90dff6f83d"}) {
    // A fuzz_snapshot input: its first byte says whether the target recomputes the CRCs.
    const std::string input =
        ReadBytes(fs::path(GH_SOURCE_DIR) / "fuzz/regressions/snapshot" / name);
    ASSERT_GT(input.size(), 1u) << name;
    ASSERT_TRUE(input[0] & 1) << name;
    cases.push_back({name.substr(0, 12), WithFixedCrcs(input.substr(1)), "corrupt snapshot ("});
  }
  ASSERT_EQ(cases.size(), 7u);
  for (const auto& [name, crafted, reason] : cases) {
    ASSERT_FALSE(crafted.empty()) << name << ": the text to change is not in the snapshot";
    const fs::path snapshot = Run("crafted_" + name + ".pt"), render = Run("render_crafted");
    WriteBytes(snapshot, crafted);
    std::string out;
    EXPECT_EQ(
        test::RunCommand(std::string(GH_BINARY_DIR) + "/tools/render --network " +
                             snapshot.string() + " --seeds 0 --res 32 --out " + render.string(),
                         &out),
        kExitBadInput)
        << name << ": " << out;
    EXPECT_TRUE(Has(out, snapshot.string()) && Has(out, reason)) << name << ": " << out;
    EXPECT_LE(std::count(out.begin(), out.end(), '\n'), 3) << out;
  }
}

// An --out that cannot be a folder (an existing file, a folder under a file, a read-only mount):
// exit 2 naming it, before any work.
TEST_F(TrainToolFaults, ImpossibleOutputFoldersAreRefusedBeforeTheWork) {
  const std::string tools = std::string(GH_BINARY_DIR) + "/tools/";
  WriteBytes(Run("a_file"), "x");
  test::SmallTmpfs read_only(64, true);
  std::vector<fs::path> outs = {Run("a_file"), Run("a_file") / "below"};
  if (read_only.mounted()) outs.push_back(read_only / "out");
  for (const fs::path& bad : outs) {
    for (const std::string& command :
         {tools + "render --network " + Unbroken() + " --seeds 0 --res 32 --out ",
          tools + "swap --network " + Unbroken() + " --res 32 --out ", TrainCommand("x", bad)}) {
      std::string out;
      const std::string line = command.back() == ' ' ? command + bad.string() : command;
      EXPECT_EQ(test::RunCommand(line, &out), kExitUsage) << line << ": " << out;
      EXPECT_TRUE(Has(out, "out") && Has(out, bad.parent_path().string())) << line << ": " << out;
    }
  }
}

// swap on a full disk (it exited 0 with a truncated swap_grid.png): exit 1 saying so with the
// final path, the previous grid kept, no temporary.
TEST_F(TrainToolFaults, SwapOnAFullDiskKeepsThePreviousGrid) {
  test::SmallTmpfs disk(1024);
  if (!disk.mounted()) GTEST_SKIP() << disk.why();
  const std::string swap = std::string(GH_BINARY_DIR) + "/tools/swap --network " + Unbroken() +
                           " --face-seed 0 --hair-seed 1 --threads 1 --out " +
                           (disk / "swap").string();
  std::string out;
  ASSERT_EQ(test::RunCommand(swap + " --res 32", &out), 0) << out;
  const auto before = test::FolderFiles(disk / "swap");
  ASSERT_FALSE(before.empty());
  const auto free_kb = [&] {
    std::string df;
    test::RunCommand("df -k --output=avail " + disk.path().string() + " | tail -1", &df);
    return std::stoi(df);
  };
  test::RunCommand("dd if=/dev/zero of=" + (disk / "filler").string() +
                   " bs=1024 count=" + std::to_string(std::max(0, free_kb() - 8)));
  EXPECT_EQ(test::RunCommand(swap + " --res 48", &out), kExitFailure) << out;
  EXPECT_TRUE(Has(out, "no space left on device") && Has(out, (disk / "swap").string())) << out;
  EXPECT_FALSE(Has(out, ".tmp")) << "names the temporary: " << out;
  EXPECT_EQ(test::CountTempFiles(disk.path()), 0);
  // Each file is the previous one or a whole new one (the disk filled up between files).
  for (const auto& [name, bytes] : test::FolderFiles(disk / "swap")) {
    if (before.count(name) && before.at(name) == bytes) continue;
    EXPECT_GT(bytes.size(), 0u) << name;
    if (fs::path(name).extension() == ".png") {
      EXPECT_NO_THROW(ReadImage((disk / "swap" / name).string())) << name;
    }
  }
  EXPECT_TRUE(before.count("face0000_hair0001/swap_grid.png")) << "the grid's name changed";
}

// Bad files among the inputs, each found before the run starts: exit 3, one message naming the
// file and the reason, no run folder made. A copy of the inputs with one file changed each time.
TEST_F(TrainToolFaults, BadInputFilesAreExit3NamingTheFileBeforeTheRun) {
  const fs::path in = dir_->path() / "in", bad = dir_->path() / "bad_in";
  struct Case {
    fs::path file;
    std::string reason;
    std::function<void(const fs::path&)> change;
  };
  const std::string first_image =
      (*fs::directory_iterator(in / "data" / "images")).path().filename();
  const std::vector<Case> cases = {
      // A PNG that claims 100000 x 100000 pixels (it was std::bad_alloc, naming no file).
      {bad / "data" / "images" / first_image, "claims",
       [](const fs::path& f) { WriteBytes(f, test::PatchPngSize(ReadBytes(f), 100000, 100000)); }},
      // An .npy shape digit beyond int64 (it was std::stoll's exception); pca.json's digest of the
      // file is updated, so the array itself is read.
      {bad / "pca" / "mean.npy", "bytes",
       [&](const fs::path& f) {
         std::string npy = ReadBytes(f);
         npy.replace(npy.find("'shape': (") + 10, 1, "99999999999999999999999");
         WriteBytes(f, npy);
         Json manifest = ReadJson(bad / "pca" / "pca.json");
         manifest["file_digests"]["mean.npy"] = FileDigest(f);
         WriteJsonAtomic(bad / "pca" / "pca.json", manifest);
       }},
      // A template vertex that is not a number (OpenMesh dropped the line with a warning).
      {bad / "templates" / "hair.obj", "not finite",
       [](const fs::path& f) {
         std::string obj = ReadBytes(f);
         const size_t v = obj.find("\nv ") + 3;
         obj.replace(v, obj.find(' ', v) - v, "nan");
         WriteBytes(f, obj);
       }},
  };
  for (const Case& c : cases) {
    fs::remove_all(bad);
    fs::copy(in, bad, fs::copy_options::recursive);
    c.change(c.file);
    TrainOptions o = test::TinyTrainOptions(bad, Run("bad_run").string());
    WriteJsonAtomic(dir_->path() / "bad.json", Json(o));
    std::string out;
    EXPECT_EQ(test::RunCommand(std::string(GH_BINARY_DIR) + "/tools/train --config " +
                                   (dir_->path() / "bad.json").string(),
                               &out),
              kExitBadInput)
        << out;
    EXPECT_TRUE(Has(out, c.file.string()) && Has(out, c.reason)) << c.file << ": " << out;
    EXPECT_FALSE(Has(out, "frame #")) << out;
    EXPECT_FALSE(fs::exists(Run("bad_run"))) << c.file;
  }
}

// A full disk at the snapshot (it was exit 134, `terminate called ... c10::Error`, and a snapshot
// temporary left): exit 1 saying "no space left on device" with the snapshot's path, no temporary.
TEST_F(TrainToolFaults, FullDiskIsExit1AndLeavesNoTemporary) {
  const auto snapshot_kb = static_cast<int>(fs::file_size(Unbroken()) / 1024);
  test::SmallTmpfs disk(std::max(64, snapshot_kb / 2));
  if (!disk.mounted()) GTEST_SKIP() << disk.why();
  std::string out;
  EXPECT_EQ(test::RunCommand(TrainCommand("full", disk / "run"), &out), kExitFailure) << out;
  EXPECT_TRUE(Has(out, "no space left on device") && Has(out, "network-snapshot-")) << out;
  EXPECT_FALSE(Has(out, "terminate called")) << out;
  EXPECT_EQ(test::CountTempFiles(disk.path()), 0);
  EXPECT_TRUE(FindLatestSnapshot((disk / "run").string()).empty());
}

}  // namespace
}  // namespace gh::model
