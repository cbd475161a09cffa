// fit-hair and build-pca as stages: a fit recovers a known deformation, bad captures name their
// file, the PCA over fits refuses a foreign topology.
#include "stages/fit_hair.h"

#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"
#include "base/fileio.h"
#include "base/raster.h"
#include "geom/poisson.h"
#include "geom/shapes.h"
#include "io/formats.h"
#include "stages/build_pca.h"
#include "test_util.h"

namespace gh {
namespace {

// A hair-like cap over a spherical head.
TriMesh HairCap() {
  return geom::MakeSphereCap(0.27, 1.75, 10, 28, Eigen::Vector3d(0.0, 0.02, -0.01));
}
TriMesh Head() { return geom::MakeSphere(0.24, 12, 24, Eigen::Vector3d(0.0, -0.03, 0.0)); }

// Writes a capture whose hair segmentation is `hair` rendered over `head` from 8 orbit cameras.
void WriteSyntheticCapture(const fs::path& dir, const TriMesh& hair, const TriMesh& head,
                           int size = 128) {
  fs::create_directories(dir / "seg");
  std::vector<KrtCamera> krt;
  Json names = Json::array();
  int index = 0;
  for (double yaw : {0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0}) {
    const double pitch = index % 2 == 0 ? 10.0 : -15.0;
    const Camera camera = OrbitCamera(yaw, pitch);
    const std::string name = "cam" + std::to_string(index++);
    krt.push_back(KrtFromCamera(camera, size, size, name));
    names.push_back(name);
    Eigen::MatrixX3d vertices(hair.NumVertices() + head.NumVertices(), 3);
    vertices << hair.vertices, head.vertices;
    Eigen::MatrixX3i faces(hair.NumFaces() + head.NumFaces(), 3);
    faces << hair.faces, (head.faces.array() + hair.NumVertices()).matrix();
    const RasterBuffers buffers = RasterizeMesh(vertices, faces, camera, size, size);
    LabelImage seg(size, size, 0);
    for (size_t p = 0; p < seg.data.size(); ++p) {
      const int32_t f = buffers.face_id[p];
      seg.data[p] = f < 0 ? 0 : (f < hair.NumFaces() ? 2 : 1);
    }
    WriteLabelImage((dir / "seg" / (name + ".png")).string(), seg);
  }
  WriteKrt((dir / "cameras.krt").string(), krt);
  WriteMesh((dir / "head.obj").string(), head);
  Json manifest = io::MakeManifest(io::kCaptureFormat);
  manifest["seed"] = 0;
  manifest["width"] = size;
  manifest["height"] = size;
  manifest["cameras"] = names;
  WriteJsonAtomic(dir / "manifest.json", manifest);
}

// The target: the template deformed by known Jacobians (longer at the back, wider, shifted).
TriMesh DeformedTarget(const TriMesh& tmpl) {
  TriMesh target = tmpl;
  for (int v = 0; v < tmpl.NumVertices(); ++v) {
    const double x = tmpl.vertices(v, 0), y = tmpl.vertices(v, 1), z = tmpl.vertices(v, 2);
    const double back = std::max(0.0, -z);
    target.vertices(v, 0) = 1.1 * x;
    target.vertices(v, 1) = y - 0.6 * back * (0.3 - y);
    target.vertices(v, 2) = z - 0.15 * back + 0.01;
  }
  geom::PoissonSolver solver(tmpl);
  // Round trip through the Jacobians so the target is exactly reachable.
  torch::Tensor jac = solver.JacobiansOf(target.vertices).unsqueeze(0);
  const Eigen::Vector3d mean = target.vertices.colwise().mean().transpose();
  torch::Tensor x = solver.Solve(
      jac, torch::tensor({mean.x(), mean.y(), mean.z()}, torch::kFloat64).view({1, 3}));
  for (int v = 0; v < tmpl.NumVertices(); ++v) {
    for (int c = 0; c < 3; ++c) target.vertices(v, c) = x[0][v][c].item<double>();
  }
  return target;
}

TEST(FitHairTest, RecoversAKnownDeformation) {
  test::TempDir dir;
  const TriMesh tmpl = HairCap();
  WriteMesh((dir / "hair.obj").string(), tmpl);
  WriteSyntheticCapture(dir / "subject", DeformedTarget(tmpl), Head());
  stages::FitHairOptions options;
  options.capture = (dir / "subject").string();
  options.template_mesh = (dir / "hair.obj").string();
  options.out = (dir / "fits" / "subject.ply").string();
  options.iterations = 100;
  options.render_size = 128;
  options.threads = 2;
  const geom::FitHairResult result = stages::FitHair::Run(options);
  EXPECT_LT(result.mean_iou_before, 0.9);
  EXPECT_GE(result.mean_iou_after, 0.97);
  for (double iou : result.iou_after) EXPECT_GE(iou, 0.93);
  EXPECT_EQ(result.flipped_faces, 0);
  EXPECT_LT(result.loss_curve.back(), 0.5 * result.loss_curve.front());
  // Outputs: mesh with the template topology, report, overlay, run record.
  const TriMesh fitted = ReadMesh(options.out);
  EXPECT_EQ(fitted.faces, tmpl.faces);
  const Json report = io::ReadManifest(dir / "fits" / "subject.fit.json", io::kHairFitReportFormat);
  EXPECT_EQ(report.at("iou_after").size(), 8u);
  EXPECT_EQ(report.at("loss_curve_l1").size(), 100u);
  EXPECT_TRUE(fs::exists(dir / "fits" / "subject.overlay.png"));
  EXPECT_TRUE(fs::exists(dir / "fits" / "fit-hair.subject.run.json"));
}

TEST(FitHairTest, BadCapturesAreReportedWithThePath) {
  test::TempDir dir;
  const TriMesh tmpl = HairCap();
  WriteMesh((dir / "hair.obj").string(), tmpl);
  WriteSyntheticCapture(dir / "subject", tmpl, Head(), 48);
  stages::FitHairOptions options;
  options.capture = (dir / "subject").string();
  options.template_mesh = (dir / "hair.obj").string();
  options.out = (dir / "fit.ply").string();
  options.iterations = 1;
  // A segmentation of the wrong size.
  WriteLabelImage((dir / "subject" / "seg" / "cam3.png").string(), LabelImage(20, 20, 0));
  try {
    stages::FitHair::Run(options);
    FAIL() << "wrong-size segmentation accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cam3.png"), std::string::npos) << e.what();
  }
  fs::remove(dir / "subject" / "seg" / "cam3.png");
  EXPECT_THROW(stages::FitHair::Run(options), InputError);
  options.capture = (dir / "nowhere").string();
  EXPECT_THROW(stages::FitHair::Run(options), InputError);
  options.out = (dir / "fit.txt").string();
  EXPECT_THROW(options.Check(), OptionError);
  options.out = (dir / "fit.ply").string();
  options.flip_margin = 1.5;
  try {
    options.Check();
    FAIL() << "flip_margin 1.5 accepted";
  } catch (const OptionError& e) {
    EXPECT_NE(std::string(e.what()).find("flip_margin"), std::string::npos) << e.what();
  }
}

TEST(FitHairTest, BuildPcaOverFitsAndRefusesForeignTopology) {
  test::TempDir dir;
  const TriMesh tmpl = HairCap();
  WriteMesh((dir / "hair.obj").string(), tmpl);
  fs::create_directories(dir / "fits");
  for (int i = 0; i < 4; ++i) {
    TriMesh fit = tmpl;
    fit.vertices.col(0) *= 1.0 + 0.05 * i;
    fit.vertices.col(2) *= 1.0 - 0.03 * i * i;
    fit.uvs.resize(0, 2);
    fit.face_uvs.resize(0, 3);
    WriteMesh((dir / "fits" / ("s" + std::to_string(i) + ".ply")).string(), fit);
  }
  stages::BuildPcaOptions options;
  options.fits = (dir / "fits").string();
  options.out = (dir / "pca").string();
  options.template_mesh = (dir / "hair.obj").string();
  options.components = 32;
  const geom::HairPca pca = stages::BuildPca::Run(options);
  EXPECT_EQ(pca.NumComponents(), 32);
  EXPECT_EQ(pca.num_valid_components, 2);  // the four fits span a plane around their mean
  const geom::HairPca back = geom::ReadHairPca(options.out);
  EXPECT_EQ(back.subjects, (std::vector<std::string>{"s0", "s1", "s2", "s3"}));
  EXPECT_TRUE(fs::exists(dir / "pca" / "explained_variance.png"));
  EXPECT_TRUE(fs::exists(dir / "pca" / "modes.png"));
  // A fit with another topology is refused, naming its file.
  WriteMesh((dir / "fits" / "odd.ply").string(), geom::MakeSphereCap(0.27, 1.75, 9, 28));
  try {
    stages::BuildPca::Run(options);
    FAIL() << "foreign topology accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("odd.ply"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace gh
