#pragma once
// What the CPU and the CUDA mesh rasterizer tests share: the edge estimator's gradient of a
// label mesh's covered area, and the radial directions that scale a disc.
#include <torch/torch.h>

#include <vector>

#include "geom/mesh_raster.h"

namespace gh::test {

// The directions that scale the flat disc of vertices v [B,V,3] about its centre (cx, cy) in its
// plane: d/de of (1 + e) (v - centre).
inline torch::Tensor RadialDirections(const torch::Tensor& v, double cx, double cy) {
  torch::Tensor direction = v.clone();
  direction.select(2, 0) -= cx;
  direction.select(2, 1) -= cy;
  direction.select(2, 2).zero_();
  return direction;
}

// d sum(image) / d v of the image RenderMeshLabels draws of the mesh (v, f, label 1) and `others`
// in size x size pixels (the edge estimator).
inline torch::Tensor AreaGradient(const torch::Tensor& v, const torch::Tensor& f,
                                  const std::vector<geom::LabelMesh>& others,
                                  const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                                  int size) {
  torch::Tensor vg = v.clone().requires_grad_(true);
  std::vector<geom::LabelMesh> meshes = {{vg, f, 1.0f}};
  meshes.insert(meshes.end(), others.begin(), others.end());
  geom::RenderMeshLabels(meshes, world_from_cam, k_norm, size, size).sum().backward();
  return vg.grad();
}

}  // namespace gh::test
