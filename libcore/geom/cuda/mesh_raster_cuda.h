#pragma once
// CUDA launchers of the differentiable mesh label rasterizer (geom/mesh_raster.h): a z-buffer
// forward pass with the CPU rasterizer's rules (base/raster.cpp: pixel centres at +0.5, top-left
// fill rule on shared edges, nearest depth wins and the lowest face index on equal depths, faces
// with a vertex at z <= 1e-8 or zero area skipped) and DRTK's edge-gradient estimator backward.
//
// Plain C++ interface (no torch, no CUDA headers): device pointers, sizes, the cudaStream_t as
// void*. All geometry in float64, as on the CPU. Notation: B views, V vertices, F faces, H x W.
// Launchers queue work on `stream` and throw std::runtime_error on a CUDA error.
#include <cstdint>

#include "base/image_batch_shape.h"

namespace gh::geom::cuda {

struct MeshShape : gh::cuda::ImageBatchShape {  // B, W, H
  int64_t num_vertices = 0;                     // V
  int64_t num_faces = 0;                        // F
};

// --- mesh_raster_fwd.cu ------------------------------------------------------------------------
// vertices [B,V,3] world; cam_from_world [B,4,4] (inverse of world_from_cam); k_pixels [B,3,3]
// (k_norm with row 0 scaled by W and row 1 by H). -> screen [B,V,3]: (x px, y px, camera z), and
// x = y = 0 for a vertex at z <= 1e-8 (ProjectToScreen).
void ProjectVertices(const MeshShape& shape, const double* vertices, const double* cam_from_world,
                     const double* k_pixels, double* screen, void* stream);

// screen [B,V,3]; faces [F,3] int64 (indices checked by the caller); face_labels [F] float.
// zbuffer [B,H,W] uint64 scratch. -> face_ids [B,H,W] int32 (-1: no face), image [B,H,W] float
// (the face's label, 0 where no face).
void RasterizeLabels(const MeshShape& shape, const double* screen, const int64_t* faces,
                     const float* face_labels, uint64_t* zbuffer, int32_t* face_ids, float* image,
                     void* stream);

// --- mesh_raster_bwd.cu ------------------------------------------------------------------------
// Edge gradients: for each pair of neighbouring pixels with different faces and labels, the
// image gradient is moved onto the screen positions of the owning triangle's vertices.
// screen [B,V,3]; faces [F,3]; face_ids [B,H,W]; image [B,H,W]; grad_image [B,H,W] float64.
// Accumulates (atomically; zero it first) into grad_screen [B,V,2] (d/dx, d/dy in pixels).
void EdgeGradients(const MeshShape& shape, const double* screen, const int64_t* faces,
                   const int32_t* face_ids, const float* image, const double* grad_image,
                   double* grad_screen, void* stream);

// Chains grad_screen [B,V,2] through pixel = K (R p + t) / z to world positions: vertices
// [B,V,3], cam_from_world [B,4,4], k_pixels [B,3,3] -> grad_vertices [B,V,3] (every entry).
void ChainToWorld(const MeshShape& shape, const double* vertices, const double* cam_from_world,
                  const double* k_pixels, const double* grad_screen, double* grad_vertices,
                  void* stream);

}  // namespace gh::geom::cuda
