#include "geom/pca.h"

#include <gtest/gtest.h>

#include <random>

#include "base/error.h"
#include "base/fileio.h"
#include "base/npy.h"
#include "geom/shapes.h"
#include "test_util.h"

namespace gh {
namespace {

std::vector<TriMesh> RandomFits(const TriMesh& tmpl, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<TriMesh> fits;
  for (int i = 0; i < n; ++i) {
    TriMesh fit = tmpl;
    const double sx = 1.0 + 0.1 * normal(rng), sy = 1.0 + 0.1 * normal(rng);
    const Eigen::RowVector3d shift(0.02 * normal(rng), 0.02 * normal(rng), 0.02 * normal(rng));
    for (int v = 0; v < fit.NumVertices(); ++v) {
      fit.vertices(v, 0) *= sx;
      fit.vertices(v, 1) *= sy;
      fit.vertices.row(v) += shift;
      for (int c = 0; c < 3; ++c) fit.vertices(v, c) += 0.003 * normal(rng);
    }
    fits.push_back(fit);
  }
  return fits;
}

std::vector<std::string> Names(int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back("subject" + std::to_string(i));
  return names;
}

TEST(PcaTest, NMinusOneComponentsReconstructEveryFit) {
  const TriMesh tmpl = geom::MakeSphereCap(0.3, 1.5, 5, 12);
  const int n = 7;
  const std::vector<TriMesh> fits = RandomFits(tmpl, n, 1);
  const geom::HairPca pca = geom::ComputeHairPca(tmpl, fits, Names(n), n - 1);
  EXPECT_EQ(pca.num_valid_components, n - 1);
  // Orthonormal components, descending variances, ratios summing to one.
  const Eigen::MatrixXd gram = pca.components.transpose() * pca.components;
  EXPECT_LT((gram - Eigen::MatrixXd::Identity(n - 1, n - 1)).cwiseAbs().maxCoeff(), 1e-9);
  for (int k = 1; k < n - 1; ++k) EXPECT_GE(pca.variances[k - 1], pca.variances[k]);
  EXPECT_NEAR(pca.explained_variance_ratio.sum(), 1.0, 1e-9);
  for (int i = 0; i < n; ++i) {
    const TriMesh back = pca.MeshAt(pca.Project(fits[i].vertices));
    EXPECT_LT((back.vertices - fits[i].vertices).cwiseAbs().maxCoeff(), 1e-9) << "fit " << i;
  }
  // With fewer components the reconstruction is no longer exact.
  const geom::HairPca small = geom::ComputeHairPca(tmpl, fits, Names(n), 2);
  const TriMesh approx = small.MeshAt(small.Project(fits[0].vertices));
  EXPECT_GT((approx.vertices - fits[0].vertices).cwiseAbs().maxCoeff(), 1e-4);
}

TEST(PcaTest, MoreComponentsThanFitsArePaddedWithZeros) {
  const TriMesh tmpl = geom::MakeSphereCap(0.3, 1.5, 4, 10);
  const std::vector<TriMesh> fits = RandomFits(tmpl, 4, 2);
  const geom::HairPca pca = geom::ComputeHairPca(tmpl, fits, Names(4), 32);
  EXPECT_EQ(pca.NumComponents(), 32);
  EXPECT_EQ(pca.num_valid_components, 3);
  EXPECT_EQ(pca.components.rightCols(29).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(pca.variances.tail(29).cwiseAbs().maxCoeff(), 0.0);
}

TEST(PcaTest, FileRoundTripAndDifferentiableModel) {
  test::TempDir dir;
  const TriMesh tmpl = geom::MakeSphereCap(0.3, 1.5, 4, 10);
  const std::vector<TriMesh> fits = RandomFits(tmpl, 5, 3);
  const geom::HairPca pca = geom::ComputeHairPca(tmpl, fits, Names(5), 8);
  geom::WriteHairPca((dir / "pca").string(), pca);
  const geom::HairPca back = geom::ReadHairPca((dir / "pca").string());
  EXPECT_EQ(back.NumComponents(), 8);
  EXPECT_EQ(back.num_valid_components, 4);
  EXPECT_EQ(back.subjects, pca.subjects);
  EXPECT_EQ(back.topology_hash, pca.topology_hash);
  EXPECT_EQ(back.faces, pca.faces);
  EXPECT_EQ(back.uvs, pca.uvs);
  EXPECT_EQ(back.face_uvs, pca.face_uvs);
  EXPECT_DOUBLE_EQ(back.sigma, pca.sigma);
  EXPECT_EQ((back.components - pca.components).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((back.mean - pca.mean).cwiseAbs().maxCoeff(), 0.0);

  geom::HairPcaModel model(back);
  EXPECT_EQ(model.NumComponents(), 8);
  torch::Tensor theta = torch::zeros({2, 8});
  const Eigen::VectorXd theta_fit = back.Project(fits[1].vertices);
  for (int k = 0; k < 8; ++k) theta[1][k] = theta_fit[k];
  theta.requires_grad_(true);
  torch::Tensor vertices = model.Vertices(theta);
  ASSERT_EQ(vertices.sizes(), (torch::IntArrayRef{2, tmpl.NumVertices(), 3}));
  for (int v = 0; v < tmpl.NumVertices(); ++v) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(vertices[0][v][c].item<float>(), back.mean[3 * v + c], 1e-6);
      EXPECT_NEAR(vertices[1][v][c].item<float>(), fits[1].vertices(v, c), 1e-5);
    }
  }
  // d (sum of x of batch 0) / d theta_k = sigma * sum of the x entries of component k.
  vertices.select(0, 0).select(1, 0).sum().backward();
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(8);
  for (int k = 0; k < 8; ++k) {
    for (int v = 0; v < tmpl.NumVertices(); ++v)
      expected[k] += back.sigma * back.components(3 * v, k);
  }
  for (int k = 0; k < 8; ++k) EXPECT_NEAR(theta.grad()[0][k].item<float>(), expected[k], 1e-4);
  EXPECT_EQ(model.Faces().size(0), tmpl.NumFaces());
  EXPECT_THROW(model.Vertices(torch::zeros({1, 9})), Error);
}

TEST(PcaTest, TopologyMismatchAndCorruptFilesAreRefused) {
  const TriMesh tmpl = geom::MakeSphereCap(0.3, 1.5, 4, 10);
  std::vector<TriMesh> fits = RandomFits(tmpl, 3, 4);
  fits[1].faces.row(0).reverseInPlace();
  try {
    geom::ComputeHairPca(tmpl, fits, Names(3), 2);
    FAIL() << "mismatched topology accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), "subject1");
  }
  test::TempDir dir;
  const geom::HairPca pca = geom::ComputeHairPca(tmpl, RandomFits(tmpl, 3, 5), Names(3), 2);
  geom::WriteHairPca((dir / "pca").string(), pca);
  WriteNpy((dir / "pca" / "mean.npy").string(), MakeNpy(std::vector<double>(6, 0.0), {2, 3}));
  EXPECT_THROW(geom::ReadHairPca((dir / "pca").string()), InputError);
  EXPECT_THROW(geom::ReadHairPca((dir / "missing").string()), InputError);
}

}  // namespace
}  // namespace gh
