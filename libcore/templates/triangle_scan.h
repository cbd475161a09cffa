#pragma once
// Scan conversion of one triangle over the sample centres of a square grid, for the texel maps
// (texel_map.cpp) and the UV overlap count (uv_layout.cpp).
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace gh::templates {

// Which samples on or near a triangle's edges count as inside.
enum class TriangleEdges {
  // Barycentrics >= -eps: a sample on an edge shared by two triangles is inside both, so
  // adjacent triangles leave no gaps (texel maps: every texel centre of the chart gets a face).
  kInclusive,
  // Barycentrics > eps: a sample on a shared edge is inside neither, so triangles that only touch
  // never overlap (the overlap count: it would otherwise count every shared edge).
  kExclusive,
};

// Twice the signed area of the triangle (a, b, c), positive when counter-clockwise.
inline double Cross2(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
}

// Calls visit(row, col, w0, w1, w2) for each sample (col + 0.5, row + 0.5) of an n x n grid inside
// the triangle t (in grid units), w the sample's barycentrics; eps in barycentric units decides
// the samples on the edges as `edges` says. Triangles with |Cross2| below min_cross2 (grid units
// squared) are skipped as degenerate.
template <typename Visit>
void ScanTriangle(const Eigen::Vector2d t[3], int n, TriangleEdges edges, double eps,
                  double min_cross2, const Visit& visit) {
  const double area = Cross2(t[0], t[1], t[2]);
  if (std::abs(area) < min_cross2) return;
  const double xmin = std::min({t[0].x(), t[1].x(), t[2].x()}),
               xmax = std::max({t[0].x(), t[1].x(), t[2].x()});
  const double ymin = std::min({t[0].y(), t[1].y(), t[2].y()}),
               ymax = std::max({t[0].y(), t[1].y(), t[2].y()});
  const int c0 = std::max(0, static_cast<int>(std::floor(xmin - 0.5)));
  const int c1 = std::min(n - 1, static_cast<int>(std::ceil(xmax - 0.5)));
  const int r0 = std::max(0, static_cast<int>(std::floor(ymin - 0.5)));
  const int r1 = std::min(n - 1, static_cast<int>(std::ceil(ymax - 0.5)));
  for (int r = r0; r <= r1; ++r) {
    for (int c = c0; c <= c1; ++c) {
      const Eigen::Vector2d s(c + 0.5, r + 0.5);
      const double w0 = Cross2(s, t[1], t[2]) / area;
      const double w1 = Cross2(t[0], s, t[2]) / area;
      const double w2 = 1.0 - w0 - w1;
      const bool inside = edges == TriangleEdges::kInclusive
                              ? w0 >= -eps && w1 >= -eps && w2 >= -eps
                              : w0 > eps && w1 > eps && w2 > eps;
      if (inside) visit(r, c, w0, w1, w2);
    }
  }
}

}  // namespace gh::templates
