#pragma once
// Differentiable label rendering of triangle meshes (DRTK-style): z-buffer rasterization of every
// mesh together (base/raster.h), each mesh painted with its constant label, and DRTK's edge
// gradient estimator, which turns the image gradient at label boundaries (silhouettes, occlusion
// boundaries) into gradients on the screen positions of the owning triangle's vertices, chained
// through the perspective projection to world positions. See ../shared/notes/geometry.md.
//
// Hand-written kernels: on the CPU, views in parallel (OpenMP); for vertices on a CUDA device, the
// kernels of geom/cuda in a CUDA build (GH_WITH_CUDA; a CPU-only build refuses CUDA tensors with a
// clear gh::Error). Cameras may be on any device; faces are moved to the vertices' device.
#include <torch/torch.h>

#include <vector>

#include "base/camera.h"
#include "base/raster.h"

namespace gh::geom {

struct LabelMesh {
  torch::Tensor vertices;  // [B,V,3] world positions (float or double), may require grad
  torch::Tensor faces;     // [F,3] int64
  float label = 1.0f;      // painted value; 0 makes an occluder that looks like background
};

// -> [B,H,W] float32 labels (0 where no mesh), differentiable with respect to every mesh's
// vertices. world_from_cam [B,4,4] and k_norm [B,3,3] (intrinsics normalised by the image size) are
// constants.
torch::Tensor RenderMeshLabels(const std::vector<LabelMesh>& meshes,
                               const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                               int width, int height);

// Cameras as the [B,4,4] / [B,3,3] float64 tensors RenderMeshLabels takes.
torch::Tensor WorldFromCamTensor(const std::vector<Camera>& cameras);
torch::Tensor KNormTensor(const std::vector<Camera>& cameras);

}  // namespace gh::geom
