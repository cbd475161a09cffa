#include "templates/texel_map.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "base/error.h"

namespace gh {
namespace {

constexpr int kSubsamples = 4;  // per texel side, for the coverage

double Cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
}

// Calls visit(row, col, w0, w1, w2) for each grid sample (col + 0.5, row + 0.5) of an n x n grid
// inside the triangle t (in grid units). Samples on an edge are inside (tolerance `eps` in
// barycentric units), so adjacent triangles leave no gaps.
template <typename Visit>
void ScanTriangle(const Eigen::Vector2d t[3], int n, double eps, const Visit& visit) {
  double area = Cross2(t[0], t[1], t[2]);
  if (std::abs(area) < 1e-18) return;
  double xmin = std::min({t[0].x(), t[1].x(), t[2].x()}),
         xmax = std::max({t[0].x(), t[1].x(), t[2].x()});
  double ymin = std::min({t[0].y(), t[1].y(), t[2].y()}),
         ymax = std::max({t[0].y(), t[1].y(), t[2].y()});
  int c0 = std::max(0, static_cast<int>(std::floor(xmin - 0.5)));
  int c1 = std::min(n - 1, static_cast<int>(std::ceil(xmax - 0.5)));
  int r0 = std::max(0, static_cast<int>(std::floor(ymin - 0.5)));
  int r1 = std::min(n - 1, static_cast<int>(std::ceil(ymax - 0.5)));
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) {
      Eigen::Vector2d s(c + 0.5, r + 0.5);
      double w0 = Cross2(s, t[1], t[2]) / area;
      double w1 = Cross2(t[0], s, t[2]) / area;
      double w2 = 1.0 - w0 - w1;
      if (w0 >= -eps && w1 >= -eps && w2 >= -eps) visit(r, c, w0, w1, w2);
    }
  }
}

}  // namespace

int TexelMap::NumCovered() const {
  return static_cast<int>(
      std::count_if(face.begin(), face.end(), [](int32_t f) { return f >= 0; }));
}

TexelMap BuildTexelMap(const TriMesh& mesh, int resolution) {
  if (!mesh.HasUvs()) throw Error("BuildTexelMap: the mesh has no UVs");
  if (resolution < 1 || resolution > 8192) {
    throw Error("BuildTexelMap: resolution " + std::to_string(resolution) + " outside [1, 8192]");
  }
  const int n = resolution;
  const size_t texels = static_cast<size_t>(n) * n;
  TexelMap map;
  map.resolution = n;
  map.face.assign(texels, -1);
  map.bary.assign(texels * 3, 0.0f);
  map.coverage.assign(texels, 0.0f);

  // Coverage: subsamples inside any triangle (each subsample counted once).
  const int ns = n * kSubsamples;
  std::vector<uint8_t> inside(static_cast<size_t>(ns) * ns, 0);
  // Texel centres: the first face (in face order) that contains the centre, with its barycentrics.
  std::vector<double> best_margin(texels, -1.0);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    Eigen::Vector2d uv[3], t[3];
    for (int k = 0; k < 3; ++k) uv[k] = mesh.uvs.row(mesh.face_uvs(f, k)).transpose();
    for (int k = 0; k < 3; ++k) t[k] = uv[k] * ns;
    ScanTriangle(t, ns, 1e-9, [&](int r, int c, double, double, double) {
      inside[static_cast<size_t>(r) * ns + c] = 1;
    });
    for (int k = 0; k < 3; ++k) t[k] = uv[k] * n;
    ScanTriangle(t, n, 1e-9, [&](int r, int c, double w0, double w1, double w2) {
      size_t i = static_cast<size_t>(r) * n + c;
      // A centre on a shared edge: keep the face it lies deepest inside (ties: the first face).
      double margin = std::min({w0, w1, w2});
      if (map.face[i] >= 0 && margin <= best_margin[i]) return;
      map.face[i] = f;
      best_margin[i] = margin;
      float* b = &map.bary[3 * i];
      b[0] = static_cast<float>(std::max(w0, 0.0));
      b[1] = static_cast<float>(std::max(w1, 0.0));
      b[2] = static_cast<float>(std::max(w2, 0.0));
      float sum = b[0] + b[1] + b[2];
      for (int k = 0; k < 3; ++k) b[k] /= sum;
    });
  }
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      int count = 0;
      for (int a = 0; a < kSubsamples; ++a) {
        for (int b = 0; b < kSubsamples; ++b) {
          count += inside[static_cast<size_t>(r * kSubsamples + a) * ns + (c * kSubsamples + b)];
        }
      }
      size_t i = static_cast<size_t>(r) * n + c;
      map.coverage[i] = static_cast<float>(count) / (kSubsamples * kSubsamples);
      if (map.coverage[i] <= kTexelMinCoverage || map.face[i] < 0) {
        map.face[i] = -1;
        std::fill(&map.bary[3 * i], &map.bary[3 * i] + 3, 0.0f);
      }
    }
  }
  return map;
}

Eigen::MatrixX3d TexelPoints(const TriMesh& mesh, const TexelMap& map) {
  Eigen::MatrixX3d points(map.NumCovered(), 3);
  int row = 0;
  for (size_t i = 0; i < map.face.size(); ++i) {
    int f = map.face[i];
    if (f < 0) continue;
    if (f >= mesh.NumFaces()) {
      throw Error("TexelPoints: the texel map refers to face " + std::to_string(f) +
                  " but the mesh has " + std::to_string(mesh.NumFaces()));
    }
    Eigen::RowVector3d p = Eigen::RowVector3d::Zero();
    for (int k = 0; k < 3; ++k) p += map.bary[3 * i + k] * mesh.vertices.row(mesh.faces(f, k));
    points.row(row++) = p;
  }
  return points;
}

}  // namespace gh
