#pragma once
// Plain C++ z-buffer rasterization of triangle meshes: per pixel the nearest face id, its
// perspective-correct barycentrics and the camera depth. Used for previews and as the forward pass
// of the differentiable mesh rasterizer (geom/mesh_raster.h).
//
// Pixel (row i, column j) is sampled at its centre (j + 0.5, i + 0.5). The top-left fill rule gives
// a pixel centre on an edge shared by two triangles to exactly one of them. No back-face culling.
// Triangles with any vertex at camera depth z <= 1e-8, or with zero screen area, are skipped.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "base/camera.h"

namespace gh {

struct RasterBuffers {
  int width = 0;
  int height = 0;
  std::vector<int32_t> face_id;  // height * width, row-major; -1 = no face
  std::vector<float> bary;       // height * width * 3, perspective-correct, weights of the face's
                                 // vertices in the order of `faces`; 0 where face_id is -1
  std::vector<float> depth;      // height * width camera z (world units); +inf where face_id is -1

  int32_t FaceAt(int row, int col) const { return face_id[static_cast<size_t>(row) * width + col]; }
};

// Depth below which a vertex counts as behind the camera.
constexpr double kRasterMinDepth = 1e-8;

// Projects `vertices_in_world` with `camera` (intrinsics scaled to width x height) and rasterizes.
RasterBuffers RasterizeMesh(const Eigen::MatrixX3d& vertices_in_world,
                            const Eigen::MatrixX3i& faces, const Camera& camera, int width,
                            int height);

// Rasterizes vertices already in screen space: row v = (x pixel, y pixel, camera depth z), pixel
// centres at +0.5. Faces whose vertices have z <= kRasterMinDepth are skipped.
RasterBuffers RasterizeScreen(const Eigen::MatrixX3d& vertices_in_screen,
                              const Eigen::MatrixX3i& faces, int width, int height);

// (x pixel, y pixel, camera z) of every vertex for `camera` at width x height. Vertices behind the
// camera get their z (<= kRasterMinDepth) and x = y = 0.
Eigen::MatrixX3d ProjectToScreen(const Eigen::MatrixX3d& vertices_in_world, const Camera& camera,
                                 int width, int height);

}  // namespace gh
