#pragma once
// PCA blend shapes of fitted hair meshes (../shared/notes/geometry.md): D (N x 3V) rows are fits,
// mu = mean row, sigma = scalar std of D - mu, Z = (D - mu) / sigma, components X (3V x K) are the
// leading right singular vectors of Z, lambda_n = s_n^2 / (N - 1). A mesh is
// M(theta) = mu + sigma * X theta; theta of fit i = Z_i X.
//
// Folder format: pca.json (format "3dgh.hair_pca" v1) with mean.npy [V,3], components.npy [K,V,3],
// variances.npy [K], explained_variance_ratio.npy [K], faces.npy [F,3] (int32) and, when the
// template had them, uvs.npy [T,2] and face_uvs.npy [F,3].
#include <torch/torch.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "base/mesh.h"

namespace gh::geom {

struct HairPca {
  Eigen::VectorXd mean;                      // 3V, vertex-major (x0 y0 z0 x1 ...)
  double sigma = 1.0;                        // world units, std of the centred data
  Eigen::MatrixXd components;                // 3V x K, orthonormal columns (zero for padding)
  Eigen::VectorXd variances;                 // K, lambda_n (0 for padding)
  Eigen::VectorXd explained_variance_ratio;  // K
  int num_valid_components = 0;              // leading components with data; the rest are padding
  Eigen::MatrixX3i faces;                    // template topology
  Eigen::MatrixX2d uvs;                      // template UVs (may be empty)
  Eigen::MatrixX3i face_uvs;
  std::string topology_hash;          // TopologyHash of the template without UVs
  std::vector<std::string> subjects;  // one name per fit, in data-matrix order

  int NumVertices() const { return static_cast<int>(mean.size() / 3); }
  int NumComponents() const { return static_cast<int>(components.cols()); }
  // The mesh for coefficients theta (size <= K; missing entries are 0), with the template's UVs.
  TriMesh MeshAt(const Eigen::VectorXd& theta) const;
  // theta of a mesh of the template topology (least squares = projection).
  Eigen::VectorXd Project(const Eigen::MatrixX3d& vertices) const;
};

// The topology hash used by the PCA (UVs do not count: .ply fits carry none).
std::string GeometryTopologyHash(const TriMesh& mesh);

// PCA of meshes sharing `tmpl`'s topology (checked; an InputError names the offending subject).
// Keeps min(K, N - 1, rank) components with data and pads with zero components up to K.
HairPca ComputeHairPca(const TriMesh& tmpl, const std::vector<TriMesh>& fits,
                       const std::vector<std::string>& subjects, int num_components);

void WriteHairPca(const std::string& dir, const HairPca& pca);  // atomic files
HairPca ReadHairPca(const std::string& dir);  // validates shapes and values; InputError

// Differentiable M(theta) on any device.
class HairPcaModel {
 public:
  explicit HairPcaModel(const HairPca& pca, torch::Device device = torch::kCPU);
  int NumComponents() const { return static_cast<int>(basis_.size(0)); }
  int NumValidComponents() const { return num_valid_; }
  int NumVertices() const { return static_cast<int>(mean_.size(0) / 3); }
  // theta [B,k] with k <= K (the first k components) -> vertices [B,V,3] float32.
  torch::Tensor Vertices(const torch::Tensor& theta) const;
  torch::Tensor Faces() const { return faces_; }          // [F,3] int64
  torch::Tensor Variances() const { return variances_; }  // [K] float32
  torch::Tensor MeanVertices() const { return mean_.view({-1, 3}); }

 private:
  torch::Tensor mean_;   // [3V]
  torch::Tensor basis_;  // [K,3V], sigma * components^T
  torch::Tensor faces_;
  torch::Tensor variances_;
  int num_valid_ = 0;
};

}  // namespace gh::geom
