#include "geom/mesh_raster.h"

#include <gtest/gtest.h>

#include <cmath>

#include "base/error.h"
#include "edge_gradient.h"

namespace gh {
namespace {

// Camera at the origin looking down +z with focal length = image width in pixels.
Camera FrontCamera() {
  Camera camera;
  camera.k_norm << 1.0, 0.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0;
  return camera;
}

// A disc fan of radius r at depth z around (cx, cy), as [1,V,3] vertices and [F,3] faces.
void MakeDisc(double cx, double cy, double z, double r, int segments, torch::Tensor* vertices,
              torch::Tensor* faces) {
  *vertices = torch::empty({1, segments + 1, 3}, torch::kFloat64);
  *faces = torch::empty({segments, 3}, torch::kInt64);
  auto v = vertices->accessor<double, 3>();
  auto f = faces->accessor<int64_t, 2>();
  v[0][0][0] = cx;
  v[0][0][1] = cy;
  v[0][0][2] = z;
  for (int s = 0; s < segments; ++s) {
    const double angle = 2.0 * kPi * s / segments;
    v[0][s + 1][0] = cx + r * std::cos(angle);
    v[0][s + 1][1] = cy + r * std::sin(angle);
    v[0][s + 1][2] = z;
    f[s][0] = 0;
    f[s][1] = s + 1;
    f[s][2] = (s + 1) % segments + 1;
  }
}

torch::Tensor Quad(double x0, double y0, double x1, double y1, double z) {
  return torch::tensor({{x0, y0, z}, {x1, y0, z}, {x1, y1, z}, {x0, y1, z}}, torch::kFloat64)
      .unsqueeze(0);
}
torch::Tensor QuadFaces() { return torch::tensor({{0, 1, 2}, {0, 2, 3}}, torch::kInt64); }

double Covered(const torch::Tensor& image, float label) {
  return (image == label).sum().item<double>();
}

TEST(MeshRasterTest, CoveredAreaMatchesAnalyticValue) {
  const int size = 128;
  const std::vector<Camera> cameras = {FrontCamera()};
  torch::Tensor v, f;
  MakeDisc(0.05, -0.02, 2.0, 0.5, 128, &v, &f);
  torch::Tensor image = geom::RenderMeshLabels({{v, f, 2.0f}}, geom::WorldFromCamTensor(cameras),
                                               geom::KNormTensor(cameras), size, size);
  ASSERT_EQ(image.sizes(), (torch::IntArrayRef{1, size, size}));
  // Radius in pixels: f * r / z.
  const double radius_px = size * 0.5 / 2.0;
  EXPECT_NEAR(Covered(image, 2.0f), kPi * radius_px * radius_px,
              0.01 * kPi * radius_px * radius_px);
  EXPECT_EQ(Covered(image, 2.0f) + Covered(image, 0.0f), size * size);
  // A square of side 0.6 at depth 1.5: (128 * 0.6 / 1.5)^2 pixels.
  image = geom::RenderMeshLabels({{Quad(-0.3, -0.3, 0.3, 0.3, 1.5), QuadFaces(), 1.0f}},
                                 geom::WorldFromCamTensor(cameras), geom::KNormTensor(cameras),
                                 size, size);
  const double side = size * 0.6 / 1.5;
  EXPECT_NEAR(Covered(image, 1.0f), side * side, 2.0 * side);
}

TEST(MeshRasterTest, NearerMeshWinsWhateverTheOrder) {
  const std::vector<Camera> cameras = {FrontCamera()};
  const torch::Tensor wfc = geom::WorldFromCamTensor(cameras), kn = geom::KNormTensor(cameras);
  geom::LabelMesh near_mesh{Quad(-0.2, -0.2, 0.4, 0.4, 1.0), QuadFaces(), 2.0f};
  geom::LabelMesh far_mesh{Quad(-0.8, -0.8, 0.2, 0.2, 2.0), QuadFaces(), 1.0f};
  for (const auto& order : {std::vector<geom::LabelMesh>{near_mesh, far_mesh},
                            std::vector<geom::LabelMesh>{far_mesh, near_mesh}}) {
    torch::Tensor image = geom::RenderMeshLabels(order, wfc, kn, 64, 64)[0];
    EXPECT_EQ(image[32][32].item<float>(), 2.0f);  // both cover the centre
    EXPECT_EQ(image[30][30].item<float>(), 2.0f);
    EXPECT_EQ(image[10][10].item<float>(), 1.0f);  // only the far one
    EXPECT_EQ(image[50][50].item<float>(), 2.0f);  // only the near one
    EXPECT_EQ(image[2][2].item<float>(), 0.0f);
  }
}

// Scaling a disc about its centre by (1 + e) changes its covered area by 2 e area: the edge
// estimator's directional derivative must match the finite difference of the pixel count.
TEST(MeshRasterTest, EdgeGradientMatchesFiniteDifferenceOfArea) {
  const int size = 160;
  const std::vector<Camera> cameras = {FrontCamera()};
  const torch::Tensor wfc = geom::WorldFromCamTensor(cameras), kn = geom::KNormTensor(cameras);
  torch::Tensor v, f;
  const double cx = 0.03, cy = -0.04, z = 2.0;
  MakeDisc(cx, cy, z, 0.45, 96, &v, &f);
  const torch::Tensor direction = test::RadialDirections(v, cx, cy);
  const torch::Tensor grad = test::AreaGradient(v, f, {}, wfc, kn, size);
  const double estimate = (grad * direction).sum().item<double>();
  const double eps = 0.04;
  auto area_at = [&](double scale) {
    return Covered(geom::RenderMeshLabels({{v + scale * direction, f, 1.0f}}, wfc, kn, size, size),
                   1.0f);
  };
  const double finite_difference = (area_at(eps) - area_at(-eps)) / (2 * eps);
  const double analytic =
      2.0 * Covered(geom::RenderMeshLabels({{v, f, 1.0f}}, wfc, kn, size, size), 1.0f);
  EXPECT_NEAR(estimate, finite_difference, 0.05 * finite_difference);
  EXPECT_NEAR(estimate, analytic, 0.05 * analytic);
  // Depth: moving the disc away shrinks it, d area / d z = -2 area / z.
  torch::Tensor along_z = torch::zeros_like(v);
  along_z.select(2, 2).fill_(1.0);
  const double estimate_z = (grad * along_z).sum().item<double>();
  EXPECT_NEAR(estimate_z, -analytic / z, 0.05 * analytic / z);
}

// Half of a disc hides behind an occluder painted as background: translating the disc under the
// occluder reduces the visible area, and only the visible silhouette may carry gradient.
TEST(MeshRasterTest, OccluderOwnsItsEdgeAndBlocksGradient) {
  const int size = 160;
  const std::vector<Camera> cameras = {FrontCamera()};
  const torch::Tensor wfc = geom::WorldFromCamTensor(cameras), kn = geom::KNormTensor(cameras);
  torch::Tensor v, f;
  MakeDisc(0.0, 0.0, 2.0, 0.4, 96, &v, &f);
  geom::LabelMesh occluder{Quad(0.0, -1.0, 1.0, 1.0, 1.0), QuadFaces(), 0.0f};
  for (int direction_axis = 0; direction_axis < 2; ++direction_axis) {
    torch::Tensor shift = torch::zeros_like(v);
    shift.select(2, direction_axis).fill_(1.0);
    const double estimate =
        (test::AreaGradient(v, f, {occluder}, wfc, kn, size) * shift).sum().item<double>();
    const double eps = 0.02;
    auto area_at = [&](double t) {
      return Covered(
          geom::RenderMeshLabels({{v + t * shift, f, 1.0f}, occluder}, wfc, kn, size, size), 1.0f);
    };
    const double finite_difference = (area_at(eps) - area_at(-eps)) / (2 * eps);
    if (direction_axis == 0) {
      // Visible half-disc width in pixels is the diameter: d area / dx = -diameter_px * f / z.
      const double diameter_px = 2.0 * 0.4 * size / 2.0;
      EXPECT_LT(finite_difference, 0.0);
      EXPECT_NEAR(estimate, finite_difference, 0.06 * std::abs(finite_difference));
      EXPECT_NEAR(estimate, -diameter_px * size / 2.0, 0.06 * diameter_px * size / 2.0);
    } else {
      EXPECT_NEAR(estimate, 0.0, 0.02 * size * size);  // symmetric: no net change
      EXPECT_NEAR(finite_difference, 0.0, 0.02 * size * size);
    }
  }
}

// A hair-like label in front of a face-like label: the boundary between two labels moves too.
TEST(MeshRasterTest, LabelBoundaryGradientMatchesFiniteDifference) {
  const int size = 128;
  const std::vector<Camera> cameras = {FrontCamera()};
  const torch::Tensor wfc = geom::WorldFromCamTensor(cameras), kn = geom::KNormTensor(cameras);
  torch::Tensor v, f;
  MakeDisc(0.0, 0.0, 1.5, 0.3, 64, &v, &f);
  geom::LabelMesh backdrop{Quad(-2.0, -2.0, 2.0, 2.0, 3.0), QuadFaces(), 1.0f};
  torch::manual_seed(4);
  torch::Tensor target = torch::randint(0, 3, {1, size, size}).to(torch::kFloat32);
  auto loss_of = [&](const torch::Tensor& vertices) {
    torch::Tensor image =
        geom::RenderMeshLabels({{vertices, f, 2.0f}, backdrop}, wfc, kn, size, size);
    return (image * target).sum();
  };
  torch::Tensor vg = v.clone().requires_grad_(true);
  loss_of(vg).backward();
  torch::Tensor direction = v.clone();
  direction.select(2, 2).zero_();
  const double estimate = (vg.grad() * direction).sum().item<double>();
  const double eps = 0.05;
  const double fd =
      (loss_of(v + eps * direction).item<double>() - loss_of(v - eps * direction).item<double>()) /
      (2 * eps);
  // With a random target the per-pixel gradients average out: compare against the expected rate
  // (mean target 1, label step 1, growth 2 x area) with the finite difference as a cross-check.
  const double area = Covered(geom::RenderMeshLabels({{v, f, 2.0f}}, wfc, kn, size, size), 2.0f);
  EXPECT_NEAR(estimate, 2.0 * area, 0.15 * 2.0 * area);
  EXPECT_NEAR(fd, 2.0 * area, 0.15 * 2.0 * area);
}

TEST(MeshRasterTest, ViewsAreIndependent) {
  Camera side = FrontCamera();
  side.world_from_cam.block<3, 3>(0, 0) =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()).toRotationMatrix();
  side.world_from_cam.block<3, 1>(0, 3) << -0.5, 0.1, 0.2;
  const std::vector<Camera> both = {FrontCamera(), side};
  torch::Tensor v, f;
  MakeDisc(0.0, 0.0, 2.0, 0.4, 32, &v, &f);
  torch::Tensor vg = v.expand({2, -1, -1}).clone().requires_grad_(true);
  torch::Tensor images = geom::RenderMeshLabels({{vg, f, 1.0f}}, geom::WorldFromCamTensor(both),
                                                geom::KNormTensor(both), 64, 48);
  (images * torch::linspace(0, 1, 64)).sum().backward();
  for (int b = 0; b < 2; ++b) {
    const std::vector<Camera> one = {both[b]};
    torch::Tensor vb = v.clone().requires_grad_(true);
    torch::Tensor image = geom::RenderMeshLabels({{vb, f, 1.0f}}, geom::WorldFromCamTensor(one),
                                                 geom::KNormTensor(one), 64, 48);
    EXPECT_TRUE(torch::equal(image[0], images[b]));
    (image * torch::linspace(0, 1, 64)).sum().backward();
    EXPECT_LT((vb.grad()[0] - vg.grad()[b]).abs().max().item<double>(), 1e-9);
  }
}

TEST(MeshRasterTest, RejectsInconsistentInputs) {
  const std::vector<Camera> cameras = {FrontCamera()};
  const torch::Tensor wfc = geom::WorldFromCamTensor(cameras), kn = geom::KNormTensor(cameras);
  torch::Tensor v, f;
  MakeDisc(0.0, 0.0, 2.0, 0.4, 8, &v, &f);
  EXPECT_THROW(geom::RenderMeshLabels({{v.expand({2, -1, -1}), f, 1.0f}}, wfc, kn, 32, 32), Error);
  EXPECT_THROW(geom::RenderMeshLabels({{v, f + 100, 1.0f}}, wfc, kn, 32, 32), Error);
  EXPECT_THROW(geom::RenderMeshLabels({}, wfc, kn, 32, 32), Error);
  EXPECT_THROW(geom::RenderMeshLabels({{v, f, 1.0f}}, wfc, kn, 0, 32), Error);
}

}  // namespace
}  // namespace gh
