#pragma once
// The formulas of the mesh label rasterizer's backward pass, written once for the CPU
// (mesh_raster.cpp) and the CUDA kernels (cuda/mesh_raster_fwd.cu, cuda/mesh_raster_bwd.cu): edge
// functions, screen-space barycentrics, plane depths, and DRTK's edge-gradient estimator for one
// pair of neighbouring pixels. Torch-free, so that nvcc compiles it. screen [V,3]: (x px, y px,
// camera z) of each vertex; faces [F,3] vertex indices.
#include <cmath>
#include <cstdint>

#include "base/host_device.h"

namespace gh::geom {

// Twice the signed area of (a, b, p), p = (x, y): positive when p lies left of a -> b.
GH_HD inline double EdgeFn(double ax, double ay, double bx, double by, double x, double y) {
  return (bx - ax) * (y - ay) - (by - ay) * (x - ax);
}

// Screen-space (affine) barycentrics of face f at (x, y), extrapolated outside the triangle.
GH_HD inline void ScreenBary(const double* screen, const int64_t* faces, int64_t f, double x,
                             double y, double out[3]) {
  const double* p0 = screen + 3 * faces[3 * f];
  const double* p1 = screen + 3 * faces[3 * f + 1];
  const double* p2 = screen + 3 * faces[3 * f + 2];
  const double area2 = EdgeFn(p0[0], p0[1], p1[0], p1[1], p2[0], p2[1]);
  out[0] = EdgeFn(p1[0], p1[1], p2[0], p2[1], x, y) / area2;
  out[1] = EdgeFn(p2[0], p2[1], p0[0], p0[1], x, y) / area2;
  out[2] = EdgeFn(p0[0], p0[1], p1[0], p1[1], x, y) / area2;
}

// Depth of face f's plane seen through pixel centre (x, y); +inf where the extension of the plane
// does not lie in front of the camera there.
GH_HD inline double PlaneDepth(const double* screen, const int64_t* faces, int64_t f, double x,
                               double y) {
  double l[3];
  ScreenBary(screen, faces, f, x, y, l);
  double inv_z = 0.0;
  for (int i = 0; i < 3; ++i) inv_z += l[i] / screen[3 * faces[3 * f + i] + 2];
  return inv_z > 0.0 ? 1.0 / inv_z : INFINITY;
}

// One pair of neighbouring pixels a = (row_a, col_a) and b one step further along x or y, in an
// image of `width` columns with face_ids [H*W] (-1: no face), image [H*W] labels and grad [H*W]
// dL/d(image). Where their faces and labels differ, the image gradient moves the edge between
// them: returns the face that owns the edge, with s, the edge's share of the gradient, and l [3],
// the owner's barycentrics at its own pixel centre; its vertex v then gets -s * l[k] on the
// screen coordinate of the pair's axis. False when the pair moves nothing.
GH_HD inline bool PairEdgeGradient(const double* screen, const int64_t* faces,
                                   const int32_t* face_ids, const float* image, const double* grad,
                                   int64_t width, int64_t row_a, int64_t col_a, int64_t row_b,
                                   int64_t col_b, int32_t* owner, double* s, double l[3]) {
  const int64_t pa = row_a * width + col_a, pb = row_b * width + col_b;
  const int32_t fa = face_ids[pa], fb = face_ids[pb];
  if (fa == fb) return false;
  const double delta = static_cast<double>(image[pb]) - image[pa];
  if (delta == 0.0) return false;
  *s = delta * 0.5 * (grad[pa] + grad[pb]);
  if (*s == 0.0) return false;
  const double xa = col_a + 0.5, ya = row_a + 0.5, xb = col_b + 0.5, yb = row_b + 0.5;
  double x, y;
  if (fa < 0 || fb < 0) {  // silhouette: the foreground triangle owns the edge
    *owner = fa < 0 ? fb : fa;
    x = fa < 0 ? xb : xa;
    y = fa < 0 ? yb : ya;
  } else {  // occlusion boundary: the triangle whose plane lies in front at the other pixel
    const bool a_in_front =
        PlaneDepth(screen, faces, fa, xb, yb) < PlaneDepth(screen, faces, fb, xb, yb);
    const bool b_in_front =
        PlaneDepth(screen, faces, fb, xa, ya) < PlaneDepth(screen, faces, fa, xa, ya);
    if (a_in_front == b_in_front) return false;  // shared edge or intersection: no owner
    *owner = a_in_front ? fa : fb;
    x = a_in_front ? xa : xb;
    y = a_in_front ? ya : yb;
  }
  ScreenBary(screen, faces, *owner, x, y, l);
  return true;
}

}  // namespace gh::geom
