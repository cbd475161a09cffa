#include "base/raster.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "base/error.h"

namespace gh {
namespace {

// Rows per band: bands are rasterized in parallel, each with the faces that overlap it, in face
// order, so the result does not depend on the number of threads.
constexpr int kBandRows = 8;

struct FaceSetup {
  int32_t id;
  int corner[3];  // original corner of each (possibly reordered) vertex
  Eigen::Vector3d p[3];
  double area2;  // > 0 after reordering
  int col0, col1, row0, row1;
};

// Edge a->b of a positive-area triangle (x right, y down) owns pixel centres lying exactly on it
// when it is a top edge (horizontal, going right) or a left edge (going up).
inline bool OwnsEdge(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const double dx = b.x() - a.x();
  const double dy = b.y() - a.y();
  return dy < 0.0 || (dy == 0.0 && dx > 0.0);
}

inline double EdgeFn(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double x, double y) {
  return (b.x() - a.x()) * (y - a.y()) - (b.y() - a.y()) * (x - a.x());
}

// The edge function evaluated with the endpoints in a canonical (lexicographic) order and negated
// when reversed, so that two triangles sharing an edge get exactly opposite values at every pixel
// whatever the rounding (FMA contraction included): no pixel along a shared edge is lost.
inline double SharedEdgeFn(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double x, double y) {
  const bool ordered = a.x() < b.x() || (a.x() == b.x() && a.y() < b.y());
  return ordered ? EdgeFn(a, b, x, y) : -EdgeFn(b, a, x, y);
}

}  // namespace

Eigen::MatrixX3d ProjectToScreen(const Eigen::MatrixX3d& vertices_in_world, const Camera& camera,
                                 int width, int height) {
  const Eigen::Matrix4d cam_from_world = camera.world_from_cam.inverse();
  const Eigen::Matrix3d rotation = cam_from_world.block<3, 3>(0, 0);
  const Eigen::Vector3d translation = cam_from_world.block<3, 1>(0, 3);
  Eigen::Matrix3d k_pixels = camera.k_norm;
  k_pixels.row(0) *= width;
  k_pixels.row(1) *= height;
  Eigen::MatrixX3d screen(vertices_in_world.rows(), 3);
  for (Eigen::Index v = 0; v < vertices_in_world.rows(); ++v) {
    const Eigen::Vector3d point_in_cam =
        rotation * vertices_in_world.row(v).transpose() + translation;
    const double z = point_in_cam.z();
    if (z <= kRasterMinDepth) {
      screen.row(v) << 0.0, 0.0, z;
      continue;
    }
    const Eigen::Vector3d pixel = k_pixels * (point_in_cam / z);
    screen.row(v) << pixel.x(), pixel.y(), z;
  }
  return screen;
}

RasterBuffers RasterizeScreen(const Eigen::MatrixX3d& vertices_in_screen,
                              const Eigen::MatrixX3i& faces, int width, int height) {
  if (width <= 0 || height <= 0) {
    throw Error("RasterizeScreen: image size must be positive, got " + std::to_string(width) + "x" +
                std::to_string(height));
  }
  const Eigen::Index num_vertices = vertices_in_screen.rows();
  RasterBuffers out;
  out.width = width;
  out.height = height;
  const size_t num_pixels = static_cast<size_t>(width) * height;
  out.face_id.assign(num_pixels, -1);
  out.bary.assign(num_pixels * 3, 0.0f);
  out.depth.assign(num_pixels, std::numeric_limits<float>::infinity());

  // Set up every drawable face and bin it into the row bands its bounding box touches.
  const int num_bands = (height + kBandRows - 1) / kBandRows;
  std::vector<FaceSetup> setups;
  setups.reserve(faces.rows());
  std::vector<std::vector<int>> band_faces(num_bands);
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    FaceSetup s;
    s.id = static_cast<int32_t>(f);
    bool valid = true;
    for (int k = 0; k < 3; ++k) {
      const int v = faces(f, k);
      if (v < 0 || v >= num_vertices) {
        throw Error("RasterizeScreen: face " + std::to_string(f) + " has vertex index " +
                    std::to_string(v) + " outside [0, " + std::to_string(num_vertices) + ")");
      }
      s.corner[k] = k;
      s.p[k] = vertices_in_screen.row(v).transpose();
      if (!(s.p[k].z() > kRasterMinDepth) || !s.p[k].allFinite()) valid = false;
    }
    if (!valid) continue;
    s.area2 = EdgeFn(s.p[0], s.p[1], s.p[2].x(), s.p[2].y());
    if (s.area2 == 0.0 || !std::isfinite(s.area2)) continue;
    if (s.area2 < 0.0) {  // no culling: reorder so that the edge functions are positive inside
      std::swap(s.p[1], s.p[2]);
      std::swap(s.corner[1], s.corner[2]);
      s.area2 = -s.area2;
    }
    const double min_x = std::min({s.p[0].x(), s.p[1].x(), s.p[2].x()});
    const double max_x = std::max({s.p[0].x(), s.p[1].x(), s.p[2].x()});
    const double min_y = std::min({s.p[0].y(), s.p[1].y(), s.p[2].y()});
    const double max_y = std::max({s.p[0].y(), s.p[1].y(), s.p[2].y()});
    // Pixel j is sampled at j + 0.5. Clamped on both sides before the cast: a coordinate beyond
    // the int range (a camera 1e19 units away) would otherwise cast to INT_MIN and loop ~forever.
    s.col0 = static_cast<int>(std::clamp(std::ceil(min_x - 0.5), 0.0, double(width)));
    s.col1 = static_cast<int>(std::clamp(std::floor(max_x - 0.5), -1.0, width - 1.0));
    s.row0 = static_cast<int>(std::clamp(std::ceil(min_y - 0.5), 0.0, double(height)));
    s.row1 = static_cast<int>(std::clamp(std::floor(max_y - 0.5), -1.0, height - 1.0));
    if (s.col0 > s.col1 || s.row0 > s.row1) continue;
    const int index = static_cast<int>(setups.size());
    setups.push_back(s);
    for (int b = s.row0 / kBandRows; b <= s.row1 / kBandRows; ++b) band_faces[b].push_back(index);
  }

  std::vector<double> zbuf(num_pixels, std::numeric_limits<double>::infinity());
#pragma omp parallel for schedule(dynamic, 1)
  for (int band = 0; band < num_bands; ++band) {
    const int band_row0 = band * kBandRows;
    const int band_row1 = std::min(height, band_row0 + kBandRows) - 1;
    for (int index : band_faces[band]) {
      const FaceSetup& s = setups[index];
      const bool own12 = OwnsEdge(s.p[1], s.p[2]);
      const bool own20 = OwnsEdge(s.p[2], s.p[0]);
      const bool own01 = OwnsEdge(s.p[0], s.p[1]);
      const double inv_z[3] = {1.0 / s.p[0].z(), 1.0 / s.p[1].z(), 1.0 / s.p[2].z()};
      const int row0 = std::max(s.row0, band_row0);
      const int row1 = std::min(s.row1, band_row1);
      for (int row = row0; row <= row1; ++row) {
        const double y = row + 0.5;
        for (int col = s.col0; col <= s.col1; ++col) {
          const double x = col + 0.5;
          const double e12 = SharedEdgeFn(s.p[1], s.p[2], x, y);
          const double e20 = SharedEdgeFn(s.p[2], s.p[0], x, y);
          const double e01 = SharedEdgeFn(s.p[0], s.p[1], x, y);
          if (e12 < 0.0 || e20 < 0.0 || e01 < 0.0) continue;
          if ((e12 == 0.0 && !own12) || (e20 == 0.0 && !own20) || (e01 == 0.0 && !own01)) continue;
          // Screen-space weights, then perspective correction: attributes are linear in 1/z.
          const double q0 = e12 / s.area2 * inv_z[0];
          const double q1 = e20 / s.area2 * inv_z[1];
          const double q2 = e01 / s.area2 * inv_z[2];
          const double sum_q = q0 + q1 + q2;
          const double depth = 1.0 / sum_q;
          const size_t pixel = static_cast<size_t>(row) * width + col;
          if (!(depth < zbuf[pixel])) continue;
          zbuf[pixel] = depth;
          out.face_id[pixel] = s.id;
          out.depth[pixel] = static_cast<float>(depth);
          float* bary = &out.bary[pixel * 3];
          bary[s.corner[0]] = static_cast<float>(q0 * depth);
          bary[s.corner[1]] = static_cast<float>(q1 * depth);
          bary[s.corner[2]] = static_cast<float>(q2 * depth);
        }
      }
    }
  }
  return out;
}

RasterBuffers RasterizeMesh(const Eigen::MatrixX3d& vertices_in_world,
                            const Eigen::MatrixX3i& faces, const Camera& camera, int width,
                            int height) {
  return RasterizeScreen(ProjectToScreen(vertices_in_world, camera, width, height), faces, width,
                         height);
}

}  // namespace gh
