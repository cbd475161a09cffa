// fit-hair and build-pca as users run them: exit codes for bad input, and a small end to end run.
#include <gtest/gtest.h>

#include <cmath>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/raster.h"
#include "test_util.h"
#include "tools/capture_fixture.h"

namespace gh {
namespace {

const std::string kTools = GH_TOOLS_DIR;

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
