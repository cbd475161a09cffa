// The tools on bad inputs, full disks and kills (issue 22): exit code, a message naming the file
// and the reason, and nothing partial left behind.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <functional>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "test_util.h"
#include "tools/capture_fixture.h"

namespace gh {
namespace {

const std::string kTools = GH_TOOLS_DIR;

// Runs a tool with a time limit (a hang is a failure, not a stuck suite).
int Tool(const std::string& args, std::string* output, int seconds = 120) {
  return test::RunCommand("timeout -s KILL " + std::to_string(seconds) + " " + kTools + "/" + args,
                          output);
}

bool Has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

std::string FitArgs(const fs::path& dir, const fs::path& out) {
  return "fit-hair --capture " + (dir / "capture").string() + " --template " +
         (dir / "hair.obj").string() + " --out " + out.string() +
         " --iterations 10 --render-size 48";
}

void WriteFitInputs(const fs::path& dir) {
  const TriMesh hair = Cap(0.25, 1.6, 5, 12, 0.0);
  WriteMesh((dir / "hair.obj").string(), hair);
  TriMesh target = hair;
  target.vertices *= 1.1;
  WriteCapture(dir / "capture", target, 48);
}

TEST(HardeningTool, FitHairRefusesUnusableCamerasAtOnce) {
  test::TempDir dir;
  WriteFitInputs(dir.path());
  const fs::path krt = dir / "capture" / "cameras.krt";
  const std::vector<KrtCamera> good = ReadKrt(krt.string());
  std::string out;
  // One [R|t] value of 2^64 used to spin in the rasteriser; all-zero K, distortion, duplicates.
  const std::vector<std::pair<std::string, std::function<void(std::vector<KrtCamera>*)>>> cases = {
      {"world units from the head",
       [](std::vector<KrtCamera>* c) { (*c)[1].cam_from_world(2, 3) = 18446744073709551616.0; }},
      {"focal lengths", [](std::vector<KrtCamera>* c) { (*c)[0].k_pixels.setZero(); }},
      {"focal lengths", [](std::vector<KrtCamera>* c) { (*c)[1].k_pixels(0, 0) *= -1; }},
      {"from the head centre",
       [](std::vector<KrtCamera>* c) { (*c)[2].cam_from_world.col(3).setZero(); }},
      {"distortion", [](std::vector<KrtCamera>* c) { (*c)[2].distortion[1] = -0.1; }},
      {"appears twice", [](std::vector<KrtCamera>* c) { (*c)[3].name = (*c)[0].name; }},
      {"not a rotation",
       [](std::vector<KrtCamera>* c) { (*c)[0].cam_from_world.block<3, 3>(0, 0) *= 1.5; }},
  };
  for (const auto& [reason, change] : cases) {
    std::vector<KrtCamera> cams = good;
    change(&cams);
    WriteKrt(krt.string(), cams);
    EXPECT_EQ(Tool(FitArgs(dir.path(), dir / "fit.ply"), &out, 60), 3) << out;
    EXPECT_TRUE(Has(out, krt.string()) && Has(out, reason)) << out;
    EXPECT_FALSE(fs::exists(dir / "fit.ply"));
  }
}

TEST(HardeningTool, FitHairChecksItsOutputAndOptionsBeforeTheFit) {
  test::TempDir dir;
  WriteFitInputs(dir.path());
  std::string out;
  fs::create_directories(dir / "a_folder.ply");
  EXPECT_EQ(Tool(FitArgs(dir.path(), dir / "a_folder.ply"), &out), 2) << out;
  EXPECT_TRUE(Has(out, "out")) << out;
  std::ofstream(dir / "file") << "x";
  EXPECT_EQ(Tool(FitArgs(dir.path(), dir / "file" / "fit.ply"), &out), 2) << out;
  EXPECT_TRUE(Has(out, (dir / "file").string())) << out;
  EXPECT_EQ(Tool(FitArgs(dir.path(), dir / "f.ply") + " --lr-jacobian 1e308", &out), 2) << out;
  EXPECT_TRUE(Has(out, "lr_jacobian")) << out;
}

// A full disk at the end of a fit: exit 1 saying so, the previous good fit untouched.
TEST(HardeningTool, FitHairOnAFullDiskKeepsThePreviousFit) {
  test::TempDir dir;
  WriteFitInputs(dir.path());
  test::SmallTmpfs disk(64);
  if (!disk.mounted()) GTEST_SKIP() << disk.why();
  const fs::path fit = disk / "fit.ply";
  WriteTextAtomic(fit, "previous good fit");
  test::RunCommand("dd if=/dev/zero of=" + (disk / "filler").string() + " bs=1024 count=128");
  std::string out;
  EXPECT_EQ(Tool(FitArgs(dir.path(), fit), &out), 1) << out;
  EXPECT_TRUE(Has(out, "no space left on device") && Has(out, fit.string())) << out;
  EXPECT_EQ(ReadText(fit), "previous good fit");
  EXPECT_EQ(test::CountTempFiles(disk.path()), 0);
}

// make-dataset teacher rerun onto a full disk (it left zero-byte PNGs): exit 1 saying "no space
// left on device" with a final path, the previous data set whole, no temporary or staging folder.
TEST(HardeningTool, TeacherOnAFullDiskKeepsThePreviousDataset) {
  test::SmallTmpfs disk(1024);
  if (!disk.mounted()) GTEST_SKIP() << disk.why();
  const fs::path data = disk / "data";
  const std::string common = " --subjects 1 --views 3 --res 32 --no-preview --out " + data.string();
  std::string out;
  ASSERT_EQ(Tool("make-dataset teacher --seed 1" + common, &out), 0) << out;
  std::string df;
  test::RunCommand("df -k --output=avail " + disk.path().string() + " | tail -1", &df);
  test::RunCommand("dd if=/dev/zero of=" + (disk / "filler").string() +
                   " bs=1024 count=" + std::to_string(std::max(0, std::stoi(df) - 12)));
  EXPECT_EQ(Tool("make-dataset teacher --seed 5" + common, &out), 1) << out;
  EXPECT_TRUE(Has(out, "no space left on device") && Has(out, data.string())) << out;
  EXPECT_FALSE(Has(out, ".tmp")) << "names the temporary: " << out;
  EXPECT_EQ(test::CountTempFiles(disk.path()), 0);
  EXPECT_FALSE(fs::exists(disk / "data.partial"));
  EXPECT_EQ(ReadJson(data / "manifest.json").at("subjects")[0].at("seed").get<int>(), 1);
  for (const auto& entry : ReadJson(data / "dataset.json").at("labels")) {
    const fs::path image = data / entry[0].get<std::string>();
    EXPECT_EQ(ReadImage(image.string()).width, 32) << image;
  }
}

void WriteFits(const fs::path& fits, int count) {
  const TriMesh hair = Cap(0.25, 1.6, 4, 10, 0.0);
  for (int i = 0; i < count; ++i) {
    TriMesh fit = hair;
    fit.vertices.col(1) *= 1.0 + 0.05 * i;
    fit.vertices.col(0) *= 1.0 - 0.03 * i * i;
    WriteMesh((fits / ("s" + std::to_string(i) + ".ply")).string(), fit);
  }
}

// An --out that cannot be a folder (an existing file, a folder under a file, a read-only mount):
// exit 2 naming it, before any work, for every stage here (fit-hair above; train, render and
// swap: tests/model/train_faults_test.cpp). It was exit 1 with a filesystem error, or a late one.
TEST(HardeningTool, ImpossibleOutputFoldersAreRefusedBeforeTheWork) {
  test::TempDir dir;
  WriteFits(dir / "fits", 3);
  WriteTextAtomic(dir / "a_file", "x");
  test::SmallTmpfs read_only(64, true);
  std::vector<fs::path> outs = {dir / "a_file", dir / "a_file" / "below"};
  if (read_only.mounted()) outs.push_back(read_only / "out");
  for (const fs::path& bad : outs) {
    for (const std::string& command : std::vector<std::string>{
             "make-dataset templates --texture-res 32 --preview-res 32",
             "make-dataset capture --subjects 1 --cameras 16 --res 16",
             "make-dataset teacher --subjects 1 --views 1 --res 16 --no-preview",
             "build-pca --fits " + (dir / "fits").string()}) {
      std::string out;
      EXPECT_EQ(Tool(command + " --out " + bad.string(), &out, 60), 2) << command << ": " << out;
      EXPECT_TRUE(Has(out, "out") && Has(out, bad.parent_path().string()))
          << command << ": " << out;
    }
  }
  EXPECT_EQ(test::FolderFiles(dir.path()).size(), 4u) << "only the fits and the file";
}

TEST(HardeningTool, BuildPcaIgnoresTemporariesAndRefusesBrokenFitsQuickly) {
  test::TempDir dir;
  WriteFits(dir / "fits", 3);
  fs::copy_file(dir / "fits" / "s1.ply", dir / "fits" / "s1.ply.tmp4194305_2.ply");
  std::string out;
  const std::string args =
      "build-pca --fits " + (dir / "fits").string() + " --out " + (dir / "pca").string();
  ASSERT_EQ(Tool(args, &out), 0) << out;
  EXPECT_EQ(ReadJson(dir / "pca" / "pca.json").at("num_subjects").get<int>(), 3);
  const std::string full = ReadText(dir / "fits" / "s2.ply");
  const std::string triangle =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::vector<std::pair<std::string, std::string>> broken = {
      {full.substr(0, full.find("end_header") / 2), "end_header"},  // cut inside the header
      {triangle + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n", "not a number"},
      // A vertex of 1e30 entered the PCA; an index past the vertices was dropped by OpenMesh.
      {triangle + "0 0 0\n1e30 0 0\n0 1 0\n3 0 1 2\n", "beyond"},
      {triangle + "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "out of range"},
      {"ply\nformat binary_little_endian 1.0\nelement vertex 999999999\nproperty float x\n"
       "property float y\nproperty float z\nend_header\n",
       "claims"},
  };
  for (const auto& [text, reason] : broken) {
    WriteTextAtomic(dir / "fits" / "s2.ply", text);
    EXPECT_EQ(Tool(args, &out, 60), 3) << out;
    EXPECT_TRUE(Has(out, "s2.ply") && Has(out, reason)) << out;
    EXPECT_LT(out.size(), 2000u) << "a flood of messages";
  }
}

// pca.json holds a digest of every array: a pca folder is whole, or it has no pca.json.
bool PcaFolderIsConsistent(const fs::path& pca) {
  if (!fs::exists(pca / "pca.json")) return true;
  const Json manifest = ReadJson(pca / "pca.json");
  for (const auto& [name, digest] : manifest.at("file_digests").items())
    if (FileDigest(pca / name) != digest.get<std::string>()) return false;
  return true;
}

// build-pca killed at each of its renames (rerun with other fits): never old arrays with a new
// manifest or the reverse; the next run completes.
TEST(HardeningTool, BuildPcaKilledAtEveryRenameLeavesNoMixedFolder) {
  if (test::KilledAtRename(1).empty()) GTEST_SKIP() << "strace is not installed";
  test::TempDir dir;
  WriteFits(dir / "fits_a", 3);
  WriteFits(dir / "fits_b", 4);
  std::string out;
  const std::string pca = (dir / "pca").string();
  ASSERT_EQ(Tool("build-pca --fits " + (dir / "fits_a").string() + " --out " + pca, &out), 0);
  int killed = 0;
  for (int n = 1; n < 40; ++n) {
    const int rc = test::RunCommand(test::KilledAtRename(n) + kTools + "/build-pca --fits " +
                                        (dir / "fits_b").string() + " --out " + pca,
                                    &out);
    if (rc == 0) break;
    ++killed;
    EXPECT_TRUE(PcaFolderIsConsistent(pca)) << "killed at rename " << n;
  }
  EXPECT_GT(killed, 5);
  ASSERT_EQ(Tool("build-pca --fits " + (dir / "fits_b").string() + " --out " + pca, &out), 0);
  EXPECT_EQ(ReadJson(dir / "pca" / "pca.json").at("num_subjects").get<int>(), 4);
  EXPECT_TRUE(PcaFolderIsConsistent(pca));
  EXPECT_EQ(test::CountTempFiles(pca), 0);
}

// make-dataset teacher rerun with other settings and killed at each rename: the folder holds
// the old dataset or the new one, whole; the next run completes.
TEST(HardeningTool, TeacherKilledAtEveryRenameLeavesOneWholeDataset) {
  if (test::KilledAtRename(1).empty()) GTEST_SKIP() << "strace is not installed";
  test::TempDir dir;
  const std::string data = (dir / "data").string();
  const std::string common = " --subjects 1 --views 2 --res 20 --no-preview --out " + data;
  std::string out;
  ASSERT_EQ(Tool("make-dataset teacher --seed 1" + common, &out), 0) << out;
  auto seed_of_folder = [&]() -> int {
    if (!fs::exists(dir / "data" / "manifest.json")) return -1;
    const Json m = ReadJson(dir / "data" / "manifest.json");
    const Json labels = ReadJson(dir / "data" / "dataset.json");
    for (const auto& entry : labels.at("labels")) {
      if (!fs::exists(dir / "data" / entry[0].get<std::string>())) return -2;
    }
    return m.at("subjects")[0].at("seed").get<int>();
  };
  int killed = 0;
  for (int n = 1; n < 40; ++n) {
    const int rc = test::RunCommand(
        test::KilledAtRename(n) + kTools + "/make-dataset teacher --seed 5" + common, &out);
    if (rc == 0) break;
    ++killed;
    const int seed = seed_of_folder();
    EXPECT_TRUE(seed == 1 || seed == -1) << "killed at rename " << n << ": seed " << seed;
  }
  EXPECT_GT(killed, 3);
  ASSERT_EQ(Tool("make-dataset teacher --seed 5" + common, &out), 0) << out;
  EXPECT_EQ(seed_of_folder(), 5);
}

// The other stages killed at each of their renames, from an empty folder, then rerun: the rerun
// ends with the unbroken run's files and no temporary (train, render and swap:
// tests/model/train_faults_test.cpp).
TEST(HardeningTool, TemplatesCaptureAndFitHairKilledAtEveryRenameRerunWhole) {
  if (test::KilledAtRename(1).empty()) GTEST_SKIP() << "strace is not installed";
  test::TempDir dir;
  const fs::path templates = dir / "templates", capture = dir / "capture_stage";
  EXPECT_GT(test::ExpectRerunAfterEveryKillIsWhole(
                kTools + "/make-dataset templates --texture-res 32 --preview-res 32 --out " +
                    templates.string(),
                templates),
            1);
  EXPECT_GT(test::ExpectRerunAfterEveryKillIsWhole(
                kTools + "/make-dataset capture --subjects 1 --cameras 16 --res 16 --out " +
                    capture.string(),
                capture),
            1);
  WriteFitInputs(dir.path());
  // The fit report holds the fit's time: it need only exist.
  EXPECT_GT(test::ExpectRerunAfterEveryKillIsWhole(
                kTools + "/" + FitArgs(dir.path(), dir / "fit" / "fit.ply"), dir / "fit",
                {".run.json", ".fit.json"}),
            1);
}

TEST(HardeningTool, MergeAndImportKilledAtEveryRenameRerunWhole) {
  if (test::KilledAtRename(1).empty()) GTEST_SKIP() << "strace is not installed";
  test::TempDir dir;
  std::string out;
  const std::string common = " --subjects 2 --views 2 --res 20 --seed 7 --no-preview";
  for (const char* shard : {"0/2", "1/2"}) {
    ASSERT_EQ(Tool("make-dataset teacher --out " + (dir / (std::string("s") + shard[0])).string() +
                       common + " --shard " + shard,
                   &out),
              0)
        << out;
  }
  const fs::path merged = dir / "merged", imported = dir / "imported";
  EXPECT_GT(test::ExpectRerunAfterEveryKillIsWhole(
                kTools + "/make-dataset merge --inputs " + (dir / "s0").string() + " " +
                    (dir / "s1").string() + " --out " + merged.string(),
                merged),
            1);
  const std::string m = merged.string();
  EXPECT_GT(test::ExpectRerunAfterEveryKillIsWhole(
                kTools + "/make-dataset import --images " + m + " --labels " + m +
                    "/dataset.json --masks " + m + "/masks --segs " + m +
                    "/segs --seeds 7-8 --out " + imported.string(),
                imported),
            1);
}

TEST(HardeningTool, ImportRefusesNamesOutsideTheImagesFolderAndDuplicates) {
  test::TempDir dir;
  fs::create_directories(dir / "imgs");
  WriteImage((dir / "imgs" / "a.png").string(), Image(16, 16, 3, 0.5f));
  WriteImage((dir / "x.png").string(), Image(16, 16, 3, 0.5f));
  const CameraLabel label = ToLabel(OrbitCamera(0.0, 0.0));
  std::string out;
  for (const auto& [names, reason] : std::vector<std::pair<std::vector<std::string>, std::string>>{
           {{"../x.png", "a.png"}, "not a relative path"},
           {{(dir / "x.png").string(), "a.png"}, "not a relative path"},
           {{"a.png", "./a.png"}, "appears twice"}}) {
    Json labels = Json::array();
    for (const auto& name : names)
      labels.push_back({name, std::vector<float>(label.begin(), label.end())});
    WriteJsonAtomic(dir / "dataset.json", Json{{"labels", labels}});
    EXPECT_EQ(Tool("make-dataset import --images " + (dir / "imgs").string() + " --labels " +
                       (dir / "dataset.json").string() + " --segs " + (dir / "imgs").string() +
                       " --seeds 0-1 --out " + (dir / "out").string(),
                   &out),
              3)
        << out;
    EXPECT_TRUE(Has(out, "dataset.json") && Has(out, reason)) << out;
    EXPECT_FALSE(fs::exists(dir / "out"));
  }
}

TEST(HardeningTool, OptionsMustBeFiniteAndConfigsObjects) {
  test::TempDir dir;
  std::string out;
  const std::string base = "train --data d --templates t --pca p --out " + (dir / "o").string();
  for (const auto& [flag, field] :
       std::vector<std::pair<std::string, std::string>>{{"--total-kimg inf", "total_kimg"},
                                                        {"--total-kimg 1e30", "total_kimg"},
                                                        {"--kimg-per-tick inf", "kimg_per_tick"},
                                                        {"--g-lr 1e30", "g_lr"}}) {
    EXPECT_EQ(Tool(base + " " + flag, &out), 2) << flag << ": " << out;
    EXPECT_TRUE(Has(out, field)) << out;
  }
  WriteTextAtomic(dir / "c.json", "[{\"total_kimg\": 1}]");
  EXPECT_EQ(Tool(base + " --config " + (dir / "c.json").string(), &out), 3) << out;
  EXPECT_TRUE(Has(out, "c.json") && Has(out, "JSON object")) << out;
}

// A zip whose records pass their CRC but that LibTorch cannot load: exit 3, one line naming the
// file (LibTorch's own message carries a 20-line C++ backtrace).
std::string StoredZip(const std::string& name, const std::string& data) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char c : data) {
    crc ^= c;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  crc ^= 0xffffffffu;
  std::string z;
  auto le = [&](uint64_t v, int n) {
    for (int i = 0; i < n; ++i) z += static_cast<char>((v >> (8 * i)) & 0xff);
  };
  le(0x04034b50, 4), le(20, 2), le(0, 2), le(0, 2), le(0, 4), le(crc, 4);
  le(data.size(), 4), le(data.size(), 4), le(name.size(), 2), le(0, 2);
  z += name + data;
  const size_t cd = z.size();
  le(0x02014b50, 4), le(20, 2), le(20, 2), le(0, 2), le(0, 2), le(0, 4), le(crc, 4);
  le(data.size(), 4), le(data.size(), 4), le(name.size(), 2), le(0, 2), le(0, 2), le(0, 2);
  le(0, 2), le(0, 4), le(0, 4);
  z += name;
  const size_t cd_size = z.size() - cd;
  le(0x06054b50, 4), le(0, 2), le(0, 2), le(1, 2), le(1, 2), le(cd_size, 4), le(cd, 4), le(0, 2);
  return z;
}

TEST(HardeningTool, UnreadableSnapshotsAreOneLineExit3) {
  test::TempDir dir;
  const std::string zip = StoredZip("archive/version", "3\n");
  std::string out;
  for (const auto& [name, bytes] : std::vector<std::pair<std::string, std::string>>{
           {"torch_error.pt", zip},
           {"bad_crc.pt", zip.substr(0, 30 + 15) + "4" + zip.substr(46)},
           {"garbage.pt", std::string(5000, 'x')}}) {
    WriteTextAtomic(dir / name, bytes);
    EXPECT_EQ(Tool("render --network " + (dir / name).string() + " --out " + (dir / "r").string() +
                       " --seeds 0 --res 32",
                   &out),
              3)
        << out;
    EXPECT_TRUE(Has(out, name)) << out;
    EXPECT_FALSE(Has(out, "frame #")) << out;
    EXPECT_LE(std::count(out.begin(), out.end(), '\n'), 3) << out;
  }
}

}  // namespace
}  // namespace gh
