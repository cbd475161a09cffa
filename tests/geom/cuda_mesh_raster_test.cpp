// The CUDA mesh label rasterizer against the CPU one: label images and edge gradients on scenes
// of overlapping, mutually occluding meshes seen by several cameras, an occluder painted as
// background, batching, and the finite difference of the covered area on the GPU. Skipped, with
// the reason, without a CUDA build or device.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <Eigen/Geometry>
#include <cmath>

#include "base/error.h"
#include "cuda_skip.h"
#include "edge_gradient.h"
#include "geom/mesh_raster.h"

namespace gh {
namespace {

constexpr double kPiHere = 3.14159265358979323846;

// A disc fan of radius r around (cx, cy) at depth z, tilted by `tilt` about the x axis, as [1,V,3]
// vertices and [F,3] faces.
void MakeDisc(double cx, double cy, double z, double r, int segments, double tilt,
              torch::Tensor* vertices, torch::Tensor* faces) {
  *vertices = torch::empty({1, segments + 1, 3}, torch::kFloat64);
  *faces = torch::empty({segments, 3}, torch::kInt64);
  auto v = vertices->accessor<double, 3>();
  auto f = faces->accessor<int64_t, 2>();
  auto put = [&](int i, double dx, double dy) {
    v[0][i][0] = cx + dx;
    v[0][i][1] = cy + dy * std::cos(tilt);
    v[0][i][2] = z + dy * std::sin(tilt);
  };
  put(0, 0.0, 0.0);
  for (int s = 0; s < segments; ++s) {
    const double angle = 2.0 * kPiHere * s / segments;
    put(s + 1, r * std::cos(angle), r * std::sin(angle));
    f[s][0] = 0;
    f[s][1] = s + 1;
    f[s][2] = (s + 1) % segments + 1;
  }
}

std::vector<Camera> Cameras() {
  std::vector<Camera> cameras(3);
  for (size_t i = 0; i < cameras.size(); ++i) {
    cameras[i].k_norm << 1.1, 0.0, 0.5 + 0.02 * i, 0.0, 1.1, 0.48, 0.0, 0.0, 1.0;
    cameras[i].world_from_cam.block<3, 3>(0, 0) =
        Eigen::AngleAxisd(0.15 * i - 0.15, Eigen::Vector3d::UnitY()).toRotationMatrix();
    cameras[i].world_from_cam.block<3, 1>(0, 3) << 0.3 * i - 0.3, 0.05 * i, 0.1 * i;
  }
  return cameras;
}

// Three interpenetrating tilted discs with labels 1, 2, 3 and an occluder with label 0, each
// mesh's vertices repeated for the B views.
std::vector<geom::LabelMesh> Scene(int64_t views) {
  std::vector<geom::LabelMesh> meshes;
  const double params[3][5] = {
      {0.0, 0.0, 2.0, 0.5, 0.6}, {0.2, 0.1, 2.1, 0.4, -0.5}, {-0.2, 0.15, 1.9, 0.3, 0.2}};
  for (int m = 0; m < 3; ++m) {
    torch::Tensor v, f;
    MakeDisc(params[m][0], params[m][1], params[m][2], params[m][3], 48, params[m][4], &v, &f);
    meshes.push_back({v.expand({views, -1, -1}).contiguous(), f, float(m + 1)});
  }
  torch::Tensor v, f;
  MakeDisc(0.35, -0.3, 1.6, 0.15, 8, 0.0, &v, &f);
  meshes.push_back({v.expand({views, -1, -1}).contiguous(), f, 0.0f});
  return meshes;
}

struct Result {
  torch::Tensor image;               // [B,H,W] on the CPU
  std::vector<torch::Tensor> grads;  // per mesh [B,V,3] on the CPU
};

// Renders `meshes` seen by `cameras` on `device` with a fixed random loss of the image and
// back-propagates.
Result RenderAndBackward(std::vector<geom::LabelMesh> meshes, const std::vector<Camera>& cameras,
                         const torch::Device& device, int width, int height) {
  for (geom::LabelMesh& m : meshes) {
    m.vertices = m.vertices.to(device).requires_grad_(true);
    m.faces = m.faces.to(device);
  }
  // The same fixed pattern of loss weights in every view, so views can be compared one by one.
  const torch::Tensor xs = torch::arange(width, torch::kFloat64).view({1, 1, width});
  const torch::Tensor ys = torch::arange(height, torch::kFloat64).view({1, height, 1});
  const torch::Tensor weights = torch::cos(0.37 * xs + 0.91 * ys + 0.05 * xs * ys)
                                    .expand({int64_t(cameras.size()), height, width})
                                    .to(device);
  const torch::Tensor image =
      geom::RenderMeshLabels(meshes, geom::WorldFromCamTensor(cameras).to(device),
                             geom::KNormTensor(cameras).to(device), width, height);
  (image * weights).sum().backward();
  Result r{image.detach().cpu(), {}};
  for (const geom::LabelMesh& m : meshes) r.grads.push_back(m.vertices.grad().cpu());
  return r;
}

double MaxAbs(const torch::Tensor& t) { return t.abs().max().item<double>(); }

TEST(CudaMeshRaster, MatchesCpuOnOccludingMeshesInSeveralViews) {
  GH_REQUIRE_CUDA();
  const int width = 150, height = 120;
  const Result cpu = RenderAndBackward(Scene(3), Cameras(), torch::kCPU, width, height);
  const Result gpu = RenderAndBackward(Scene(3), Cameras(), torch::kCUDA, width, height);
  ASSERT_EQ(gpu.image.sizes(), cpu.image.sizes());
  // Same rules in the same float64 operations; only a contracted multiply-add may move a pixel
  // centre that lies on an edge to the other side: at most 0.05% of the pixels.
  const int64_t differ = (gpu.image != cpu.image).sum().item<int64_t>();
  EXPECT_LE(differ, cpu.image.numel() / 2000) << differ << " pixels differ";
  for (int l = 0; l <= 3; ++l) EXPECT_GT((cpu.image == float(l)).sum().item<int64_t>(), 100) << l;
  for (size_t m = 0; m < cpu.grads.size(); ++m) {
    const double scale = MaxAbs(cpu.grads[m]);
    if (m < 3) {
      EXPECT_GT(scale, 0.0) << "mesh " << m;
    }
    const double rel = (gpu.grads[m] - cpu.grads[m]).norm().item<double>() /
                       std::max(1e-30, cpu.grads[m].norm().item<double>());
    // Equal images give equal pair sets: the gradients then agree to summation order.
    EXPECT_LT(rel, differ == 0 ? 1e-9 : 2e-2) << "mesh " << m;
  }
}

TEST(CudaMeshRaster, BatchedEqualsOneByOne) {
  GH_REQUIRE_CUDA();
  const int width = 96, height = 80;
  const Result batched = RenderAndBackward(Scene(3), Cameras(), torch::kCUDA, width, height);
  for (int64_t b = 0; b < 3; ++b) {
    std::vector<geom::LabelMesh> one = Scene(3);
    for (geom::LabelMesh& m : one) m.vertices = m.vertices.slice(0, b, b + 1).contiguous();
    const Result single = RenderAndBackward(one, {Cameras()[b]}, torch::kCUDA, width, height);
    EXPECT_TRUE(torch::equal(single.image[0], batched.image[b])) << "view " << b;
    for (size_t m = 0; m < single.grads.size(); ++m) {
      EXPECT_LT(MaxAbs(single.grads[m][0] - batched.grads[m][b]),
                1e-10 * (1.0 + MaxAbs(batched.grads[m][b])))
          << "view " << b << " mesh " << m;
    }
  }
}

TEST(CudaMeshRaster, EdgeGradientMatchesFiniteDifferenceOfAreaOnTheGpu) {
  GH_REQUIRE_CUDA();
  // Scaling a disc about its centre by (1 + e) grows its area by 2 e area (the CPU test's check).
  const int size = 160;
  Camera front;
  front.k_norm << 1.0, 0.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0;
  const std::vector<Camera> cameras = {front};
  const torch::Tensor wfc = geom::WorldFromCamTensor(cameras).cuda(),
                      kn = geom::KNormTensor(cameras).cuda();
  torch::Tensor v, f;
  const double cx = 0.03, cy = -0.04;
  MakeDisc(cx, cy, 2.0, 0.45, 96, 0.0, &v, &f);
  v = v.cuda();
  f = f.cuda();
  const torch::Tensor direction = test::RadialDirections(v, cx, cy);
  const double estimate =
      (test::AreaGradient(v, f, {}, wfc, kn, size) * direction).sum().item<double>();
  auto area_at = [&](double scale) {
    return geom::RenderMeshLabels({{v + scale * direction, f, 1.0f}}, wfc, kn, size, size)
        .sum()
        .item<double>();
  };
  const double eps = 0.04;
  const double finite_difference = (area_at(eps) - area_at(-eps)) / (2 * eps);
  EXPECT_NEAR(estimate, finite_difference, 0.05 * finite_difference);
  EXPECT_NEAR(estimate, 2.0 * area_at(0.0), 0.05 * 2.0 * area_at(0.0));
}

TEST(CudaMeshRaster, MixedDevicesAreRefused) {
  GH_REQUIRE_CUDA();
  std::vector<geom::LabelMesh> meshes = Scene(1);
  meshes[0].vertices = meshes[0].vertices.cuda();
  const std::vector<Camera> cameras(1);
  EXPECT_THROW(geom::RenderMeshLabels(meshes, geom::WorldFromCamTensor(cameras),
                                      geom::KNormTensor(cameras), 32, 32),
               Error);
}

}  // namespace
}  // namespace gh
