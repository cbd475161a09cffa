#include "geom/poisson.h"

#include <gtest/gtest.h>

#include <cmath>

#include "base/camera.h"
#include "base/error.h"
#include "geom/shapes.h"

namespace gh {
namespace {

torch::Tensor IdentityJacobians(int batch, int num_faces) {
  return torch::eye(3, torch::kFloat64).expand({batch, num_faces, 3, 3}).clone();
}

torch::Tensor ToTensor(const Eigen::MatrixX3d& v) {
  torch::Tensor t = torch::empty({v.rows(), 3}, torch::kFloat64);
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    for (int c = 0; c < 3; ++c) t[i][c] = v(i, c);
  }
  return t;
}

// A smooth, non-rigid deformation: anisotropic scale, bend and twist.
Eigen::MatrixX3d Deform(const Eigen::MatrixX3d& v) {
  Eigen::MatrixX3d out = v;
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const double x = v(i, 0), y = v(i, 1), z = v(i, 2);
    out(i, 0) = 1.2 * x + 0.1 * y * y;
    out(i, 1) = 0.9 * y + 0.15 * std::sin(2.0 * x);
    out(i, 2) = z * (1.0 + 0.3 * y) + 0.05 * x;
  }
  return out;
}

TEST(PoissonTest, IdentityJacobiansGiveBackTheTemplate) {
  const TriMesh cap = geom::MakeSphereCap(0.4, 1.6, 6, 12, Eigen::Vector3d(0.1, 0.2, -0.05));
  geom::PoissonSolver solver(cap);
  EXPECT_EQ(solver.NumComponents(), 1);
  torch::Tensor t = torch::tensor({solver.TemplateCentroid().x(), solver.TemplateCentroid().y(),
                                   solver.TemplateCentroid().z()},
                                  torch::kFloat64)
                        .unsqueeze(0);
  torch::Tensor x = solver.Solve(IdentityJacobians(1, cap.NumFaces()), t);
  EXPECT_LT((x[0] - ToTensor(cap.vertices)).abs().max().item<double>(), 1e-9);
}

TEST(PoissonTest, TwoComponentsKeepTheirPlacement) {
  TriMesh a = geom::MakeSphereCap(0.3, 1.2, 4, 8, Eigen::Vector3d(-0.4, 0.0, 0.0));
  const TriMesh b = geom::MakeSphereCap(0.2, 1.0, 3, 7, Eigen::Vector3d(0.5, 0.1, 0.2));
  TriMesh both;
  both.vertices.resize(a.NumVertices() + b.NumVertices(), 3);
  both.vertices << a.vertices, b.vertices;
  both.faces.resize(a.NumFaces() + b.NumFaces(), 3);
  both.faces << a.faces, (b.faces.array() + a.NumVertices()).matrix();
  geom::PoissonSolver solver(both);
  EXPECT_EQ(solver.NumComponents(), 2);
  const Eigen::Vector3d c = solver.TemplateCentroid();
  torch::Tensor t = torch::tensor({c.x(), c.y(), c.z()}, torch::kFloat64).unsqueeze(0);
  torch::Tensor x = solver.Solve(IdentityJacobians(1, both.NumFaces()), t);
  EXPECT_LT((x[0] - ToTensor(both.vertices)).abs().max().item<double>(), 1e-9);
}

TEST(PoissonTest, JacobiansOfADeformedMeshReproduceIt) {
  const TriMesh cap = geom::MakeSphereCap(0.4, 1.4, 6, 14);
  geom::PoissonSolver solver(cap);
  const Eigen::MatrixX3d deformed = Deform(cap.vertices);
  torch::Tensor jac = solver.JacobiansOf(deformed).unsqueeze(0);
  const Eigen::Vector3d mean = deformed.colwise().mean().transpose();
  torch::Tensor t = torch::tensor({mean.x(), mean.y(), mean.z()}, torch::kFloat64).unsqueeze(0);
  torch::Tensor x = solver.Solve(jac, t);
  EXPECT_LT((x[0] - ToTensor(deformed)).abs().max().item<double>(), 1e-9);
  // The normal column is invisible: adding u n^T changes nothing.
  const Eigen::MatrixX3d normals = FaceNormals(cap);
  torch::Tensor shifted = jac.clone();
  for (int f = 0; f < cap.NumFaces(); ++f) {
    for (int c = 0; c < 3; ++c) {
      for (int k = 0; k < 3; ++k)
        shifted[0][f][c][k] += (0.3 * (c + 1) - 0.2 * (f % 3)) * normals(f, k);
    }
  }
  EXPECT_LT((solver.Solve(shifted, t) - x).abs().max().item<double>(), 1e-9);
}

TEST(PoissonTest, TranslationAddsAndBatchesAreIndependent) {
  const TriMesh cap = geom::MakeSphereCap(0.4, 1.4, 5, 10);
  geom::PoissonSolver solver(cap);
  torch::manual_seed(1);
  torch::Tensor jac = IdentityJacobians(2, cap.NumFaces()) +
                      0.1 * torch::randn({2, cap.NumFaces(), 3, 3}, torch::kFloat64);
  torch::Tensor t = torch::randn({2, 3}, torch::kFloat64);
  torch::Tensor both = solver.Solve(jac, t);
  for (int b = 0; b < 2; ++b) {
    torch::Tensor single = solver.Solve(jac.slice(0, b, b + 1), t.slice(0, b, b + 1));
    EXPECT_LT((single[0] - both[b]).abs().max().item<double>(), 1e-12);
  }
  torch::Tensor moved = solver.Solve(jac, t + torch::tensor({{0.5, -1.0, 2.0}}, torch::kFloat64));
  torch::Tensor diff = moved - both;
  EXPECT_LT((diff - torch::tensor({0.5, -1.0, 2.0}, torch::kFloat64)).abs().max().item<double>(),
            1e-12);
  // Float input gives float output of the same values.
  torch::Tensor as_float = solver.Solve(jac.to(torch::kFloat32), t.to(torch::kFloat32));
  EXPECT_EQ(as_float.scalar_type(), torch::kFloat32);
  EXPECT_LT((as_float.to(torch::kFloat64) - both).abs().max().item<double>(), 1e-5);
}

TEST(PoissonTest, GradientsMatchFiniteDifferences) {
  const TriMesh cap = geom::MakeSphereCap(0.4, 1.3, 3, 7);
  geom::PoissonSolver solver(cap);
  torch::manual_seed(2);
  const int batch = 2;
  torch::Tensor jac = (IdentityJacobians(batch, cap.NumFaces()) +
                       0.2 * torch::randn({batch, cap.NumFaces(), 3, 3}, torch::kFloat64))
                          .requires_grad_(true);
  torch::Tensor t = torch::randn({batch, 3}, torch::kFloat64).requires_grad_(true);
  torch::Tensor weights = torch::randn({batch, cap.NumVertices(), 3}, torch::kFloat64);
  auto loss_of = [&](const torch::Tensor& j, const torch::Tensor& tr) {
    torch::Tensor x = solver.Solve(j, tr);
    return (weights * x).sum() + 0.5 * (x * x).sum();
  };
  torch::Tensor loss = loss_of(jac, t);
  loss.backward();
  torch::NoGradGuard no_grad;
  const double eps = 1e-6;
  torch::Tensor flat_j = jac.detach().clone().view(-1);
  torch::Tensor grad_j = jac.grad().view(-1);
  for (int trial = 0; trial < 25; ++trial) {
    const int64_t i = (trial * 7919) % flat_j.numel();
    torch::Tensor plus = flat_j.clone(), minus = flat_j.clone();
    plus[i] += eps;
    minus[i] -= eps;
    const double fd = (loss_of(plus.view_as(jac), t.detach()).item<double>() -
                       loss_of(minus.view_as(jac), t.detach()).item<double>()) /
                      (2 * eps);
    EXPECT_NEAR(grad_j[i].item<double>(), fd, 1e-6 * (1.0 + std::abs(fd))) << "entry " << i;
  }
  for (int64_t i = 0; i < t.numel(); ++i) {
    torch::Tensor plus = t.detach().clone().view(-1), minus = t.detach().clone().view(-1);
    plus[i] += eps;
    minus[i] -= eps;
    const double fd = (loss_of(jac.detach(), plus.view_as(t)).item<double>() -
                       loss_of(jac.detach(), minus.view_as(t)).item<double>()) /
                      (2 * eps);
    EXPECT_NEAR(t.grad().view(-1)[i].item<double>(), fd, 1e-6 * (1.0 + std::abs(fd)));
  }
}

TEST(PoissonTest, RejectsBadShapesAndDegenerateTemplates) {
  const TriMesh cap = geom::MakeSphereCap(0.4, 1.3, 3, 7);
  geom::PoissonSolver solver(cap);
  EXPECT_THROW(solver.Solve(torch::zeros({1, cap.NumFaces() + 1, 3, 3}), torch::zeros({1, 3})),
               Error);
  EXPECT_THROW(solver.Solve(IdentityJacobians(2, cap.NumFaces()), torch::zeros({1, 3})), Error);
  TriMesh degenerate = cap;
  degenerate.faces(0, 2) = degenerate.faces(0, 1);
  EXPECT_THROW(geom::PoissonSolver{degenerate}, Error);
}

}  // namespace
}  // namespace gh
