// Bad inputs refused with the path and the reason, sizes checked before allocating, and writers
// that survive a full disk (issue 22).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <functional>
#include <random>

#include "base/config.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/npy.h"
#include "test_util.h"

namespace gh {
namespace {

void WriteRaw(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

std::string ReadRaw(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Expects `read` to throw an InputError for `path` whose message contains `reason`.
template <typename Fn>
void ExpectRefused(const fs::path& path, const std::string& reason, Fn read) {
  try {
    read();
    ADD_FAILURE() << path << " accepted, expected: " << reason;
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path.string());
    EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << e.what();
  }
}

const char* kTriangleObj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";

TEST(MeshReader, RefusesWhatOpenMeshWouldSilentlyDropOrChange) {
  test::TempDir dir;
  struct Case {
    const char* name;
    std::string text;
    const char* reason;
  };
  const std::string v = kTriangleObj;
  const std::vector<Case> cases = {
      {"nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "not finite"},
      {"huge.obj", "v 1e30 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "beyond"},
      {"index.obj", v + "f 1 2 9\n", "out of range"},
      {"zero.obj", v + "f 0 1 2\n", "out of range"},
      {"word.obj", "v 0 0 zero\n", "not a number"},
      {"repeat.obj", v + "f 1 2 2\n", "repeats a vertex"},
      // Three faces on edge (1, 2): OpenMesh drops the third with a warning.
      {"fan.obj", v + "v 0 -1 0\nf 1 2 3\nf 2 1 4\nf 1 2 5\n", "non-manifold"},
      {"flipped.obj", v + "f 1 2 3\nf 1 2 4\n", "non-manifold"},
      {"keyword.obj", v + "bogus 1 2 3\nf 1 2 3\n", "unknown OBJ keyword"},
      {"cut.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 3\nprop", "end_header"},
      {"huge.ply",
       "ply\nformat binary_little_endian 1.0\nelement vertex 999999999\nproperty float x\n"
       "property float y\nproperty float z\nend_header\n0123456789",
       "more than the file"},
      {"ascii.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
       "0 0 0\n1 0 0\n0 x 0\n3 0 1 2\n",
       "not a number"},
      {"index.ply",
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
       "0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
       "out of range"},
  };
  for (const Case& c : cases) {
    const fs::path path = dir / c.name;
    WriteRaw(path, c.text);
    ExpectRefused(path, c.reason, [&] { ReadMesh(path.string()); });
  }
  // A quad is split as a fan, keeping the file's corner order.
  WriteRaw(dir / "quad.obj", v + "f 1 2 3 4\n");
  const TriMesh quad = ReadMesh((dir / "quad.obj").string());
  ASSERT_EQ(quad.NumFaces(), 2);
  EXPECT_EQ(quad.faces.row(1), Eigen::RowVector3i(0, 2, 3));
}

TEST(MeshReader, ReadsAsciiAndBigEndianPly) {
  test::TempDir dir;
  const std::string header =
      "element vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  WriteRaw(dir / "a.ply", "ply\nformat ascii 1.0\n" + header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  std::string big = "ply\nformat binary_big_endian 1.0\n" + header;
  auto put_be = [&](const void* p, int n) {
    for (int i = n - 1; i >= 0; --i) big += static_cast<const char*>(p)[i];
  };
  const double coords[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  for (double x : coords) put_be(&x, 8);
  big += '\3';
  for (int32_t i : {0, 1, 2}) put_be(&i, 4);
  WriteRaw(dir / "b.ply", big);
  for (const char* name : {"a.ply", "b.ply"}) {
    const TriMesh mesh = ReadMesh((dir / name).string());
    ASSERT_EQ(mesh.NumVertices(), 3) << name;
    EXPECT_EQ(mesh.vertices(1, 0), 1.0) << name;
    EXPECT_EQ(mesh.faces.row(0), Eigen::RowVector3i(0, 1, 2)) << name;
  }
}

TEST(HeaderLimits, HugeImageNpyAndShapeDigitsAreInputErrors) {
  test::TempDir dir;
  WriteLabelImage((dir / "small.png").string(), LabelImage(8, 8, 1));
  const std::string png = ReadRaw(dir / "small.png");
  WriteRaw(dir / "huge.png", test::PatchPngSize(png, 100000, 100000));
  ExpectRefused(dir / "huge.png", "claims", [&] { ReadImage((dir / "huge.png").string()); });
  ExpectRefused(dir / "huge.png", "claims", [&] { CheckImageHeader((dir / "huge.png").string()); });
  // Large enough for the limits, not for a 150-byte file.
  WriteRaw(dir / "big.png", test::PatchPngSize(png, 8000, 8000));
  ExpectRefused(dir / "big.png", "too many", [&] { ReadLabelImage((dir / "big.png").string()); });
  CheckImageHeader((dir / "small.png").string());

  WriteNpy((dir / "a.npy").string(), MakeNpy(std::vector<float>{1, 2}, {2}));
  std::string npy = ReadRaw(dir / "a.npy");
  const size_t at = npy.find("(2,");
  ASSERT_NE(at, std::string::npos);
  for (const char* digits : {"99999999999999999999999", "4611686018427387904"}) {
    std::string bad = npy;
    bad.replace(at + 1, 1, digits);
    WriteRaw(dir / "b.npy", bad);
    ExpectRefused(dir / "b.npy", "bytes", [&] { ReadNpy((dir / "b.npy").string()); });
  }
}

// An EXR header attribute that claims more bytes than the file holds (fuzz_exr: OpenEXR allocated
// and cleared 1.8 GB for a 389-byte file, over a minute): refused before OpenEXR reads it.
TEST(HeaderLimits, ExrAttributeBeyondTheFileIsAnInputError) {
  test::TempDir dir;
  WriteImage((dir / "a.exr").string(), Image(4, 3, 3, 0.5f));
  EXPECT_EQ(ReadImage((dir / "a.exr").string()).width, 4);
  std::string exr = ReadRaw(dir / "a.exr");
  const std::string attribute = std::string("screenWindowWidth") + '\0' + "float" + '\0';
  const size_t at = exr.find(attribute);
  ASSERT_NE(at, std::string::npos);
  for (int k = 0; k < 4; ++k) exr[at + attribute.size() + k] = "\x04\x00\x00\x6e"[k];
  WriteRaw(dir / "b.exr", exr);
  ExpectRefused(dir / "b.exr", "screenWindowWidth' claims 1845493764 bytes",
                [&] { ReadImage((dir / "b.exr").string()); });
}

TEST(Config, JsonArrayIsRefused) {
  test::TempDir dir;
  WriteRaw(dir / "c.json", "[{\"seed\": 3}]");
  ExpectRefused(dir / "c.json", "JSON object", [&] { ReadConfigFile(dir / "c.json"); });
}

TEST(TempFiles, StaleOnesAreRecognisedAndRemoved) {
  test::TempDir dir;
  EXPECT_TRUE(IsTempName("subject_3.ply.tmp1234_56789.ply"));
  EXPECT_FALSE(IsTempName("subject_3.ply"));
  // pid_max is at most 2^22: no process has this id.
  WriteRaw(dir / "a.ply.tmp4194305_1.ply", "x");
  const std::string ours = "b.png.tmp" + std::to_string(getpid()) + "_1.png";
  WriteRaw(dir / ours, "x");
  WriteRaw(dir / "c.ply", "x");
  EXPECT_EQ(RemoveStaleTemps(dir.path()), 1);
  EXPECT_FALSE(fs::exists(dir / "a.ply.tmp4194305_1.ply"));
  EXPECT_TRUE(fs::exists(dir / ours));
  EXPECT_TRUE(fs::exists(dir / "c.ply"));
  WriteRaw(dir / "file", "x");
  EXPECT_THROW(RequireWritableDir(dir / "file", "out"), OptionError);
  // A folder that can be made passes, and is not left behind (a stage that then refuses its
  // inputs leaves nothing); one below a file is refused.
  RequireWritableDir(dir / "new" / "sub", "out");
  EXPECT_FALSE(fs::exists(dir / "new"));
  EXPECT_THROW(RequireWritableDir(dir / "file" / "sub", "out"), OptionError);
  fs::create_directories(dir / "old");
  RequireWritableDir(dir / "old", "out");
  EXPECT_TRUE(fs::is_directory(dir / "old"));
}

// Every writer on a full disk: an Error naming the final path and the reason, no temporary
// file, and the previous good file untouched.
TEST(FullDisk, EveryWriterFailsCleanlyAndKeepsThePreviousFile) {
  test::SmallTmpfs disk(128);
  if (!disk.mounted()) GTEST_SKIP() << disk.why();
  Image noise(400, 400, 3);
  std::mt19937 rng(5);  // incompressible, so each file is larger than the disk
  for (float& v : noise.data) v = (rng() % 256) / 255.0f;
  TriMesh mesh;
  mesh.vertices = Eigen::MatrixX3d::Random(30000, 3);
  mesh.faces.resize(10000, 3);
  for (int f = 0; f < 10000; ++f) mesh.faces.row(f) << 3 * f, 3 * f + 1, 3 * f + 2;
  struct Writer {
    const char* name;
    std::function<void(const std::string&)> write_big;
  };
  const std::vector<Writer> writers = {
      {"a.png", [&](const std::string& p) { WriteImage(p, noise); }},
      {"a.exr", [&](const std::string& p) { WriteImage(p, noise); }},
      {"a.ply", [&](const std::string& p) { WriteMesh(p, mesh); }},
      {"a.obj", [&](const std::string& p) { WriteMesh(p, mesh); }},
      {"a.json",
       [&](const std::string& p) { WriteTextAtomic(p, std::string(400000, ' ') + "{}"); }},
      {"a.npy",
       [&](const std::string& p) {
         WriteNpy(p, MakeNpy(std::vector<float>(100000, 1.f), {100000}));
       }},
  };
  for (const Writer& w : writers) {
    const fs::path path = disk / w.name;
    WriteTextAtomic(path, "good");
    try {
      w.write_big(path.string());
      ADD_FAILURE() << w.name << ": a full disk went unnoticed";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("no space left on device"), std::string::npos)
          << e.what();
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    }
    EXPECT_TRUE(ReadRaw(path) == "good") << w.name << ": the previous file was changed";
    EXPECT_EQ(test::CountTempFiles(disk.path()), 0) << w.name;
  }
}

}  // namespace
}  // namespace gh
