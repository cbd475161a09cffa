#pragma once
// Vertices from per-face Jacobians by a Poisson solve (Neural Jacobian Fields), as a differentiable
// LibTorch function. See ../shared/notes/geometry.md.
//
// For a template with V vertices and F faces: G (3F x V) maps a per-vertex function to its per-face
// gradient (row 3f + k = component k in face f), M = per-face area, L = G^T M G. Given Jacobians
// J[f](c, k) = d x_c / d u_k, the vertices X solve L X = G^T M P with P[3f + k, c] = J[f](c, k),
// one vertex pinned per connected component; each component is then placed so that identity
// Jacobians give back the template centred on its centroid, and the translation t is added. One
// sparse LDL^T factorisation (float64) per template serves every forward and backward solve.
#include <torch/torch.h>

#include <Eigen/Core>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <memory>
#include <vector>

#include "base/mesh.h"

namespace gh::geom {

class PoissonSolver {
 public:
  // Throws InputError-free gh::Error when the template has degenerate faces or unused vertices.
  explicit PoissonSolver(const TriMesh& tmpl);

  // jacobians [B,F,3,3], translation [B,3] (float or double, CPU) -> vertices [B,V,3] of the same
  // dtype; differentiable with respect to both.
  torch::Tensor Solve(const torch::Tensor& jacobians, const torch::Tensor& translation) const;

  // Plain float64 versions of the forward solve and its adjoint (used by the autograd function).
  // p: (3F) x (3B) stacked right-hand sides as above; returns V x 3B centred vertices.
  Eigen::MatrixXd SolveCentred(const Eigen::MatrixXd& p) const;
  // Adjoint of SolveCentred: gradient with respect to p for an incoming gradient on the vertices.
  Eigen::MatrixXd SolveCentredAdjoint(const Eigen::MatrixXd& grad_vertices) const;

  // Per-face Jacobians of the map template -> `deformed` (same topology), [F,3,3] float64: the
  // Jacobians that reproduce `deformed` up to translation.
  torch::Tensor JacobiansOf(const Eigen::MatrixX3d& deformed) const;

  int NumVertices() const { return num_vertices_; }
  int NumFaces() const { return num_faces_; }
  int NumComponents() const { return static_cast<int>(component_offset_.size()); }
  const Eigen::Vector3d& TemplateCentroid() const { return centroid_; }
  const Eigen::SparseMatrix<double>& Gradient() const { return gradient_; }
  const Eigen::VectorXd& FaceAreas() const { return face_area_; }

 private:
  // The Laplacian solved for the free vertices with the right-hand side `rhs` (V x C; rows of
  // pinned vertices ignored); pinned vertices get 0.
  Eigen::MatrixXd SolvePinned(const Eigen::MatrixXd& rhs) const;

  int num_vertices_ = 0;
  int num_faces_ = 0;
  Eigen::SparseMatrix<double> gradient_;  // 3F x V
  Eigen::VectorXd face_area_;             // F
  std::vector<int> component_of_vertex_;  // V
  std::vector<int> component_size_;
  std::vector<Eigen::Vector3d> component_offset_;  // template component mean - template centroid
  std::vector<int> free_index_;  // V: row in the reduced system, -1 for pinned vertices
  Eigen::Vector3d centroid_ = Eigen::Vector3d::Zero();
  std::shared_ptr<Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>>> factor_;
};

}  // namespace gh::geom
