#include "templates/texel_map.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "base/error.h"
#include "templates/triangle_scan.h"

namespace gh::templates {
namespace {

constexpr int kSubsamples = 4;  // per texel side, for the coverage
// Samples on a shared edge belong to both faces (no gaps between them), within this tolerance in
// barycentric units; faces with |Cross2| below kMinCross2 (grid units squared) are skipped.
constexpr double kEdgeEps = 1e-9;
constexpr double kMinCross2 = 1e-18;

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
    ScanTriangle(
        t, ns, TriangleEdges::kInclusive, kEdgeEps, kMinCross2,
        [&](int r, int c, double, double, double) { inside[static_cast<size_t>(r) * ns + c] = 1; });
    for (int k = 0; k < 3; ++k) t[k] = uv[k] * n;
    ScanTriangle(t, n, TriangleEdges::kInclusive, kEdgeEps, kMinCross2,
                 [&](int r, int c, double w0, double w1, double w2) {
                   size_t i = static_cast<size_t>(r) * n + c;
                   // A centre on a shared edge: keep the face it lies deepest inside (ties: the
                   // first face).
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

}  // namespace gh::templates
