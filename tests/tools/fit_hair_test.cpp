// fit-hair and build-pca as users run them: exit codes for bad input, and a small end to end run.
#include <gtest/gtest.h>

#include <cmath>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/raster.h"
#include "test_util.h"

namespace gh {
namespace {

const std::string kTools = GH_TOOLS_DIR;

// A cap of a sphere around +y (pole plus rings), outward-facing.
TriMesh Cap(double radius, double max_polar, int rings, int segments, double y0) {
  TriMesh mesh;
  mesh.vertices.resize(1 + rings * segments, 3);
  mesh.vertices.row(0) << 0.0, y0 + radius, 0.0;
  for (int r = 0; r < rings; ++r) {
    const double polar = max_polar * (r + 1) / rings;
    for (int s = 0; s < segments; ++s) {
      const double az = 2.0 * kPi * s / segments;
      mesh.vertices.row(1 + r * segments + s) << radius * std::sin(polar) * std::cos(az),
          y0 + radius * std::cos(polar), radius * std::sin(polar) * std::sin(az);
    }
  }
  std::vector<Eigen::Vector3i> faces;
  for (int s = 0; s < segments; ++s) faces.emplace_back(0, 1 + (s + 1) % segments, 1 + s);
  for (int r = 0; r + 1 < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = 1 + r * segments + s, b = 1 + r * segments + (s + 1) % segments;
      faces.emplace_back(a, b, b + segments);
      faces.emplace_back(a, b + segments, a + segments);
    }
  }
  mesh.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.faces.row(f) = faces[f].transpose();
  return mesh;
}

void WriteCapture(const fs::path& dir, const TriMesh& hair, int size) {
  fs::create_directories(dir / "seg");
  std::vector<KrtCamera> krt;
  Json names = Json::array();
  for (int i = 0; i < 4; ++i) {
    const Camera camera = OrbitCamera(90.0 * i, 10.0);
    const std::string name = "c" + std::to_string(i);
    krt.push_back(KrtFromCamera(camera, size, size, name));
    names.push_back(name);
    const RasterBuffers buffers = RasterizeMesh(hair.vertices, hair.faces, camera, size, size);
    LabelImage seg(size, size, 0);
    for (size_t p = 0; p < seg.data.size(); ++p) seg.data[p] = buffers.face_id[p] >= 0 ? 2 : 0;
    WriteLabelImage((dir / "seg" / (name + ".png")).string(), seg);
  }
  WriteKrt((dir / "cameras.krt").string(), krt);
  Json manifest = MakeManifest("3dgh.capture", 1);
  manifest["width"] = size;
  manifest["height"] = size;
  manifest["cameras"] = names;
  WriteJsonAtomic(dir / "manifest.json", manifest);
}

TEST(FitHairToolTest, BadInputAndOptionsGiveTheirExitCodes) {
  test::TempDir dir;
  WriteMesh((dir / "hair.obj").string(), Cap(0.25, 1.6, 5, 12, 0.0));
  std::string output;
  EXPECT_EQ(
      test::RunCommand(kTools + "/fit-hair --capture " + (dir / "none").string() + " --template " +
                           (dir / "hair.obj").string() + " --out " + (dir / "f.ply").string(),
                       &output),
      3)
      << output;
  EXPECT_NE(output.find("none"), std::string::npos) << output;
  EXPECT_EQ(test::RunCommand(kTools + "/fit-hair --capture x --template y", &output), 2) << output;
  EXPECT_NE(output.find("out"), std::string::npos) << output;
  EXPECT_EQ(test::RunCommand(kTools + "/fit-hair --capture x --template y --out f.ply "
                                      "--iterations -3",
                             &output),
            2)
      << output;
  EXPECT_EQ(test::RunCommand(kTools + "/fit-hair --capture x --template y --out f.ply "
                                      "--device gpu",
                             &output),
            2)
      << output;
  EXPECT_NE(output.find("device"), std::string::npos) << output;
#if !defined(GH_WITH_CUDA)
  // A build without the CUDA kernels names the option before reading any input.
  EXPECT_EQ(test::RunCommand(kTools + "/fit-hair --capture x --template y --out f.ply "
                                      "--device cuda",
                             &output),
            2)
      << output;
  EXPECT_NE(output.find("no CUDA kernels"), std::string::npos) << output;
#endif
  EXPECT_EQ(test::RunCommand(kTools + "/build-pca --fits " + (dir / "none").string() + " --out " +
                                 (dir / "pca").string(),
                             &output),
            3)
      << output;
}

TEST(FitHairToolTest, FitTwoSubjectsThenBuildThePca) {
  test::TempDir dir;
  const TriMesh tmpl = Cap(0.25, 1.6, 6, 16, 0.0);
  WriteMesh((dir / "hair.obj").string(), tmpl);
  for (int i = 0; i < 2; ++i) {
    TriMesh target = tmpl;
    target.vertices *= 1.0 + 0.08 * (i + 1);
    WriteCapture(dir / ("s" + std::to_string(i)), target, 64);
    std::string output;
    ASSERT_EQ(test::RunCommand(kTools + "/fit-hair --capture " +
                                   (dir / ("s" + std::to_string(i))).string() + " --template " +
                                   (dir / "hair.obj").string() + " --out " +
                                   (dir / "fits" / ("s" + std::to_string(i) + ".ply")).string() +
                                   " --iterations 40 --render-size 64",
                               &output),
              0)
        << output;
    const Json report = ReadJson(dir / "fits" / ("s" + std::to_string(i) + ".fit.json"));
    EXPECT_GT(report.at("mean_iou_after").get<double>(),
              report.at("mean_iou_before").get<double>());
  }
  std::string output;
  ASSERT_EQ(test::RunCommand(kTools + "/build-pca --fits " + (dir / "fits").string() + " --out " +
                                 (dir / "pca").string() + " --template " +
                                 (dir / "hair.obj").string() + " --components 32",
                             &output),
            0)
      << output;
  const Json manifest = ReadJson(dir / "pca" / "pca.json");
  EXPECT_EQ(manifest.at("format").get<std::string>(), "3dgh.hair_pca");
  EXPECT_EQ(manifest.at("num_components").get<int>(), 32);
  EXPECT_EQ(manifest.at("num_valid_components").get<int>(), 1);
  // A corrupt fit is refused with its name and exit code 3.
  WriteTextAtomic(dir / "fits" / "broken.ply", "ply\nthis is not a mesh\n");
  EXPECT_EQ(test::RunCommand(kTools + "/build-pca --fits " + (dir / "fits").string() + " --out " +
                                 (dir / "pca2").string(),
                             &output),
            3)
      << output;
  EXPECT_NE(output.find("broken.ply"), std::string::npos) << output;
}

}  // namespace
}  // namespace gh
