#include "geom/plot.h"

#include <algorithm>
#include <cmath>

#include "base/raster.h"

namespace gh::geom {
namespace {

void SetPixel(Image& image, int x, int y, const Eigen::Vector3f& colour) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) return;
  for (int c = 0; c < std::min(3, image.channels); ++c) image.at(y, x, c) = colour[c];
}

}  // namespace

void DrawLine(Image& image, double x0, double y0, double x1, double y1,
              const Eigen::Vector3f& colour, int thickness) {
  const double length = std::max(std::abs(x1 - x0), std::abs(y1 - y0));
  const int steps = std::max(1, static_cast<int>(std::ceil(length * 2.0)));
  const int half = thickness / 2;
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0)));
    const int y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
    for (int dy = -half; dy <= thickness - 1 - half; ++dy) {
      for (int dx = -half; dx <= thickness - 1 - half; ++dx)
        SetPixel(image, x + dx, y + dy, colour);
    }
  }
}

Image LinePlot(const std::vector<PlotSeries>& series, int width, int height, double x_min,
               double x_max, double y_min, double y_max, int grid_lines) {
  Image image(width, height, 3, 1.0f);
  const int margin = std::max(6, width / 20);
  const double left = margin, right = width - margin, top = margin, bottom = height - margin;
  auto px = [&](double x) { return left + (x - x_min) / (x_max - x_min) * (right - left); };
  auto py = [&](double y) {
    const double clamped = std::clamp(y, y_min, y_max);
    return bottom - (clamped - y_min) / (y_max - y_min) * (bottom - top);
  };
  const Eigen::Vector3f grid(0.85f, 0.85f, 0.85f), axis(0.2f, 0.2f, 0.2f);
  for (int g = 1; g <= grid_lines; ++g) {
    const double fy = y_min + (y_max - y_min) * g / grid_lines;
    DrawLine(image, left, py(fy), right, py(fy), grid);
    const double fx = x_min + (x_max - x_min) * g / grid_lines;
    DrawLine(image, px(fx), top, px(fx), bottom, grid);
  }
  DrawLine(image, left, bottom, right, bottom, axis, 2);
  DrawLine(image, left, top, left, bottom, axis, 2);
  for (const PlotSeries& s : series) {
    for (size_t i = 0; i + 1 < s.x.size() && i + 1 < s.y.size(); ++i) {
      DrawLine(image, px(s.x[i]), py(s.y[i]), px(s.x[i + 1]), py(s.y[i + 1]), s.colour, 2);
    }
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      DrawLine(image, px(s.x[i]) - 2, py(s.y[i]), px(s.x[i]) + 2, py(s.y[i]), s.colour, 3);
    }
  }
  return image;
}

Image RenderShaded(const std::vector<const TriMesh*>& meshes,
                   const std::vector<Eigen::Vector3f>& colours, const Camera& camera, int width,
                   int height) {
  int num_vertices = 0, num_faces = 0;
  for (const TriMesh* m : meshes) {
    num_vertices += m->NumVertices();
    num_faces += m->NumFaces();
  }
  Eigen::MatrixX3d vertices(num_vertices, 3);
  Eigen::MatrixX3i faces(num_faces, 3);
  std::vector<int> mesh_of_face(num_faces);
  int v0 = 0, f0 = 0;
  for (size_t m = 0; m < meshes.size(); ++m) {
    vertices.middleRows(v0, meshes[m]->NumVertices()) = meshes[m]->vertices;
    faces.middleRows(f0, meshes[m]->NumFaces()) = meshes[m]->faces.array() + v0;
    std::fill(mesh_of_face.begin() + f0, mesh_of_face.begin() + f0 + meshes[m]->NumFaces(),
              static_cast<int>(m));
    v0 += meshes[m]->NumVertices();
    f0 += meshes[m]->NumFaces();
  }
  TriMesh all;
  all.vertices = vertices;
  all.faces = faces;
  const Eigen::MatrixX3d normals = FaceNormals(all);
  const RasterBuffers buffers = RasterizeMesh(vertices, faces, camera, width, height);
  const Eigen::Vector3d eye = camera.CentreInWorld();
  Image image(width, height, 3, 1.0f);
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const int32_t f = buffers.FaceAt(row, col);
      if (f < 0) continue;
      const Eigen::Vector3d centre =
          (vertices.row(faces(f, 0)) + vertices.row(faces(f, 1)) + vertices.row(faces(f, 2))) / 3.0;
      const double shade = 0.25 + 0.75 * std::abs(normals.row(f).dot((eye - centre).normalized()));
      const Eigen::Vector3f& colour = colours[mesh_of_face[f] % colours.size()];
      for (int c = 0; c < 3; ++c) image.at(row, col, c) = static_cast<float>(shade * colour[c]);
    }
  }
  return image;
}

Camera FramingCamera(const Eigen::Vector3d& centre, double radius, double yaw_deg,
                     double pitch_deg) {
  // Half field of view of the default intrinsics is atan(0.5 / f); leave 15% margin.
  const double distance =
      1.15 * radius * std::sqrt(1.0 + 4.0 * kDefaultFocalNorm * kDefaultFocalNorm);
  return OrbitCamera(yaw_deg, pitch_deg, distance, centre);
}

}  // namespace gh::geom
