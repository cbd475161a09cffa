#pragma once
// The CUDA branch of RenderMeshLabels (mesh_raster.cpp): the same forward image and vertex
// gradients as the CPU code, computed by the launchers of geom/cuda on the vertices' device.
// Defined only in CUDA builds (GH_WITH_CUDA).
#include <torch/torch.h>

namespace gh::geom {

struct MeshCudaForward {
  torch::Tensor image;           // [B,H,W] float32 labels
  torch::Tensor face_ids;        // [B,H,W] int32, -1 where no face
  torch::Tensor screen;          // [B,V,3] float64 (x px, y px, camera z)
  torch::Tensor cam_from_world;  // [B,4,4] float64 on the device
  torch::Tensor k_pixels;        // [B,3,3] float64 on the device
};

// vertices [B,V,3] float64 on a CUDA device; faces [F,3] int64 and face_labels [F] float32 on
// that device; world_from_cam [B,4,4] and k_norm [B,3,3] on any device.
MeshCudaForward RenderLabelsForwardCuda(const torch::Tensor& vertices, const torch::Tensor& faces,
                                        const torch::Tensor& face_labels,
                                        const torch::Tensor& world_from_cam,
                                        const torch::Tensor& k_norm, int64_t width, int64_t height);

// -> dL/d(vertices) [B,V,3] float64 from grad_image [B,H,W] (any floating dtype).
torch::Tensor RenderLabelsBackwardCuda(const torch::Tensor& vertices, const torch::Tensor& faces,
                                       const MeshCudaForward& forward,
                                       const torch::Tensor& grad_image);

}  // namespace gh::geom
