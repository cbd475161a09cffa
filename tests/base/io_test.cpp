// Round trips and failure modes of the base file formats: JSON manifests, config files, .npy,
// images and meshes.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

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

TEST(WriteAtomic, FailureLeavesNoFileBehind) {
  test::TempDir dir;
  EXPECT_THROW(WriteAtomic(dir / "out.bin",
                           [](const fs::path& temp) {
                             WriteRaw(temp, "half");
                             throw Error("killed");
                           }),
               Error);
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(Config, JsonAndIniMergeUnderDefaults) {
  test::TempDir dir;
  WriteRaw(dir / "a.ini", "# comment\n[train]\nres = 64\nname = quick\nrate = 0.5\nflag = true\n");
  WriteRaw(dir / "b.json", "{\"res\": 32}");
  Json options = {{"res", 128}, {"name", "x"}, {"rate", 1.0}, {"flag", false}};
  MergeConfig(options, ReadConfigFile(dir / "a.ini"), "a.ini");
  EXPECT_EQ(options["res"], 64);
  EXPECT_EQ(options["name"], "quick");
  EXPECT_EQ(options["rate"], 0.5);
  EXPECT_EQ(options["flag"], true);
  MergeConfig(options, ReadConfigFile(dir / "b.json"), "b.json");
  EXPECT_EQ(options["res"], 32);
}

TEST(Config, UnknownKeysAndBadTypesAreRefused) {
  Json options = {{"res", 128}, {"name", "x"}};
  EXPECT_THROW(MergeConfig(options, Json{{"resolution", 3}}, "c.json"), InputError);
  EXPECT_THROW(MergeConfig(options, Json{{"res", "big"}}, "c.json"), InputError);
  EXPECT_THROW(MergeConfig(options, Json{{"res", 1.5}}, "c.json"), InputError);
  test::TempDir dir;
  WriteRaw(dir / "bad.ini", "res 64\n");
  EXPECT_THROW(ReadConfigFile(dir / "bad.ini"), InputError);
}

TEST(Npy, RoundTripEveryDtype) {
  test::TempDir dir;
  const std::vector<float> f{1.5f, -2.25f, 3.0f, 1e-30f, 7.0f, 8.0f};
  WriteNpy((dir / "f.npy").string(), MakeNpy(f, {2, 3}));
  NpyArray a = ReadNpy((dir / "f.npy").string());
  EXPECT_EQ(a.dtype, "<f4");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{2, 3}));
  EXPECT_EQ(a.AsFloat(), f);
  const std::vector<double> d{0.1, 0.2, 1e300};
  WriteNpy((dir / "d.npy").string(), MakeNpy(d, {3}));
  EXPECT_EQ(ReadNpy((dir / "d.npy").string()).AsDouble(), d);
  const std::vector<int32_t> i32{1, -2, 2147483647};
  WriteNpy((dir / "i.npy").string(), MakeNpy(i32, {3, 1}));
  a = ReadNpy((dir / "i.npy").string());
  EXPECT_EQ(a.dtype, "<i4");
  EXPECT_EQ(a.AsDouble(), (std::vector<double>{1, -2, 2147483647}));
  const std::vector<int64_t> i64{5, -6};
  WriteNpy((dir / "l.npy").string(), MakeNpy(i64, {2}));
  EXPECT_EQ(ReadNpy((dir / "l.npy").string()).AsDouble(), (std::vector<double>{5, -6}));
}

TEST(Npy, HeaderIsWhatNumpyWrites) {
  test::TempDir dir;
  WriteNpy((dir / "z.npy").string(), MakeNpy(std::vector<float>(1024, 0.0f), {2, 512}));
  const std::string bytes = ReadText(dir / "z.npy");
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t header_len = static_cast<uint8_t>(bytes[8]) | (static_cast<uint8_t>(bytes[9]) << 8);
  EXPECT_EQ((10 + header_len) % 64, 0u);
  EXPECT_NE(bytes.find("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 512), }"),
            std::string::npos);
  EXPECT_EQ(bytes.size(), 10 + header_len + 4096);
}

TEST(Npy, RejectsCorruptFiles) {
  test::TempDir dir;
  WriteRaw(dir / "bad.npy", "not numpy at all");
  EXPECT_THROW(ReadNpy((dir / "bad.npy").string()), InputError);
  WriteNpy((dir / "ok.npy").string(), MakeNpy(std::vector<float>{1, 2, 3, 4}, {4}));
  std::string bytes = ReadText(dir / "ok.npy");
  WriteRaw(dir / "short.npy", bytes.substr(0, bytes.size() - 3));
  try {
    ReadNpy((dir / "short.npy").string());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("short.npy"), std::string::npos);
  }
}

TEST(Image, PngAndExrRoundTrip) {
  test::TempDir dir;
  Image img(7, 5, 3);
  for (size_t i = 0; i < img.data.size(); ++i) img.data[i] = static_cast<float>(i % 256) / 255.0f;
  WriteImage((dir / "a.png").string(), img);
  const Image back = ReadImage((dir / "a.png").string());
  ASSERT_EQ(back.width, 7);
  ASSERT_EQ(back.height, 5);
  ASSERT_EQ(back.channels, 3);
  for (size_t i = 0; i < img.data.size(); ++i) EXPECT_NEAR(back.data[i], img.data[i], 1e-6);
  img.at(1, 2, 0) = 3.75f;  // EXR keeps values outside [0, 1]
  WriteImage((dir / "a.exr").string(), img);
  EXPECT_EQ(ReadImage((dir / "a.exr").string()).at(1, 2, 0), 3.75f);
}

TEST(Image, LabelsRoundTripAndWrongKindsAreRefused) {
  test::TempDir dir;
  LabelImage seg(9, 4);
  for (size_t i = 0; i < seg.data.size(); ++i) seg.data[i] = static_cast<uint8_t>(i % 3);
  WriteLabelImage((dir / "s.png").string(), seg);
  EXPECT_EQ(ReadLabelImage((dir / "s.png").string()).data, seg.data);
  WriteImage((dir / "rgb.png").string(), Image(4, 4, 3, 0.5f));
  EXPECT_THROW(ReadLabelImage((dir / "rgb.png").string()), InputError);
  WriteRaw(dir / "corrupt.png", std::string("\x89PNG\r\n\x1a\n", 8) + "garbage");
  EXPECT_THROW(ReadImage((dir / "corrupt.png").string()), InputError);
  EXPECT_THROW(ReadImage((dir / "missing.png").string()), InputError);
}

TEST(Image, GridPlacesCells) {
  std::vector<Image> cells{Image(2, 2, 1, 0.0f), Image(2, 2, 1, 0.5f), Image(2, 2, 1, 1.0f)};
  const Image grid = MakeGrid(cells, 2, 1, 0.25f);
  EXPECT_EQ(grid.width, 2 * 2 + 3);
  EXPECT_EQ(grid.height, 2 * 2 + 3);
  EXPECT_EQ(grid.at(0, 0, 0), 0.25f);
  EXPECT_EQ(grid.at(1, 1, 0), 0.0f);
  EXPECT_EQ(grid.at(1, 4, 0), 0.5f);
  EXPECT_EQ(grid.at(4, 1, 0), 1.0f);
}

// A unit cube with a UV seam: 8 vertices, 12 faces, 14 UVs (per-corner).
TriMesh MakeCube() {
  TriMesh m;
  m.vertices.resize(8, 3);
  for (int i = 0; i < 8; ++i) m.vertices.row(i) << (i & 1), (i >> 1) & 1, (i >> 2) & 1;
  m.faces.resize(12, 3);
  m.faces << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4,
      6, 1, 3, 5, 3, 7, 5;
  m.uvs.resize(36, 2);
  m.face_uvs.resize(12, 3);
  for (int f = 0; f < 12; ++f)
    for (int c = 0; c < 3; ++c) {
      const int t = f * 3 + c;
      m.uvs.row(t) << (f % 4) * 0.25 + 0.05 * c, (f / 4) * 0.3 + 0.07 * c;
      m.face_uvs(f, c) = t;
    }
  return m;
}

TEST(Mesh, ObjAndPlyRoundTripKeepOrderAndUvs) {
  test::TempDir dir;
  const TriMesh cube = MakeCube();
  for (const char* name : {"cube.obj", "cube.ply"}) {
    const std::string path = (dir / name).string();
    WriteMesh(path, cube);
    const TriMesh back = ReadMesh(path);
    ASSERT_EQ(back.NumVertices(), 8) << name;
    ASSERT_EQ(back.NumFaces(), 12) << name;
    EXPECT_EQ(back.faces, cube.faces) << name;
    EXPECT_EQ(back.vertices, cube.vertices) << name;
    EXPECT_EQ(TopologyHash(back), TopologyHash(cube));
    if (std::string(name) == "cube.obj") {
      ASSERT_TRUE(back.HasUvs());
      for (int f = 0; f < 12; ++f)
        for (int c = 0; c < 3; ++c)
          EXPECT_NEAR(
              (back.uvs.row(back.face_uvs(f, c)) - cube.uvs.row(cube.face_uvs(f, c))).norm(), 0,
              1e-6);  // OpenMesh writes vt as float
    }
  }
}

TEST(Mesh, TopologyOfClosedAndOpenMeshes) {
  TriMesh cube = MakeCube();
  MeshTopology t = AnalyseTopology(cube);
  EXPECT_EQ(t.num_components, 1);
  EXPECT_EQ(t.num_boundary_loops, 0);
  EXPECT_TRUE(t.IsManifold());
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_EQ(t.num_degenerate_faces, 0);
  // Remove two faces of one side: a disc-like open box with one boundary loop.
  TriMesh open = cube;
  open.faces = cube.faces.topRows(10);
  t = AnalyseTopology(open);
  EXPECT_EQ(t.num_boundary_loops, 1);
  EXPECT_EQ(t.euler_characteristic, 1);
  // Flip one face: orientation becomes inconsistent.
  TriMesh flipped = cube;
  std::swap(flipped.faces(0, 1), flipped.faces(0, 2));
  EXPECT_FALSE(AnalyseTopology(flipped).IsManifold());
  // Normals of the cube point outward.
  const auto n = FaceNormals(cube);
  const Eigen::Vector3d centre(0.5, 0.5, 0.5);
  for (int f = 0; f < cube.NumFaces(); ++f) {
    const Eigen::Vector3d c =
        (cube.vertices.row(cube.faces(f, 0)) + cube.vertices.row(cube.faces(f, 1)) +
         cube.vertices.row(cube.faces(f, 2)))
            .transpose() /
        3.0;
    EXPECT_GT(n.row(f).dot((c - centre).transpose()), 0) << f;
  }
  EXPECT_NEAR(FaceAreas(cube).sum(), 6.0, 1e-12);
}

TEST(Mesh, ReadRejectsMissingAndCorruptFiles) {
  test::TempDir dir;
  EXPECT_THROW(ReadMesh((dir / "none.obj").string()), InputError);
  WriteRaw(dir / "empty.obj", "# nothing\n");
  EXPECT_THROW(ReadMesh((dir / "empty.obj").string()), InputError);
  WriteRaw(dir / "mesh.stl", "solid x\n");
  EXPECT_THROW(ReadMesh((dir / "mesh.stl").string()), InputError);
}

}  // namespace
}  // namespace gh
