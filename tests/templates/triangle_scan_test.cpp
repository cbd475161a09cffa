// The one triangle scan of the texel maps and the UV overlap count, and why each keeps its edge
// rule: a square split along its diagonal, whose diagonal passes through sample centres.
#include "templates/triangle_scan.h"

#include <gtest/gtest.h>

#include <vector>

namespace gh {
namespace {

// How many triangles of the n x n unit square's two halves (split along the diagonal x = y, which
// passes through the sample centres (i + 0.5, i + 0.5)) cover each sample under `edges`.
std::vector<int> HitsOnSplitSquare(int n, templates::TriangleEdges edges, double eps) {
  const Eigen::Vector2d a(0, 0), b(n, 0), c(n, n), d(0, n);
  const Eigen::Vector2d halves[2][3] = {{a, b, c}, {a, c, d}};
  std::vector<int> hits(n * n, 0);
  for (const auto& t : halves) {
    templates::ScanTriangle(t, n, edges, eps, 1e-18,
                            [&](int r, int col, double w0, double w1, double w2) {
                              EXPECT_NEAR(w0 + w1 + w2, 1.0, 1e-12);
                              ++hits[r * n + col];
                            });
  }
  return hits;
}

TEST(TriangleScan, InclusiveEdgesLeaveNoGapsExclusiveEdgesNoOverlaps) {
  const int n = 16;
  const std::vector<int> inclusive =
      HitsOnSplitSquare(n, templates::TriangleEdges::kInclusive, 1e-9);
  const std::vector<int> exclusive =
      HitsOnSplitSquare(n, templates::TriangleEdges::kExclusive, 1e-7);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const bool on_diagonal = r == c;
      // Inclusive (texel maps): every sample covered; those on the shared edge by both halves.
      EXPECT_EQ(inclusive[r * n + c], on_diagonal ? 2 : 1) << r << " " << c;
      // Exclusive (overlap count): no sample covered twice; those on the shared edge by neither.
      EXPECT_EQ(exclusive[r * n + c], on_diagonal ? 0 : 1) << r << " " << c;
    }
  }
}

TEST(TriangleScan, DegenerateTrianglesAreSkipped) {
  const Eigen::Vector2d line[3] = {{0.5, 0.5}, {3.5, 3.5}, {7.5, 7.5}};  // through sample centres
  int visits = 0;
  templates::ScanTriangle(line, 8, templates::TriangleEdges::kInclusive, 1e-9, 1e-18,
                          [&](int, int, double, double, double) { ++visits; });
  EXPECT_EQ(visits, 0);
}

}  // namespace
}  // namespace gh
